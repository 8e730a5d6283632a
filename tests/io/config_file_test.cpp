// Servo and plant files in C++ (ddscara/io/servo_file.hpp, plant_file.hpp): the example files of
// data/ load to the paper defaults, every field survives a write and a read, and bad files are
// refused with a message naming the file, the key, the value and the limit.
#include <ddscara/core/presets.hpp>
#include <ddscara/core/scara_model.hpp>
#include <ddscara/io/plant_fields.hpp>
#include <ddscara/io/plant_file.hpp>
#include <ddscara/io/servo_fields.hpp>
#include <ddscara/io/servo_file.hpp>

#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <initializer_list>
#include <sstream>
#include <string>
#include <type_traits>

#include "io/config_toml.hpp"  // the reader without ServoConfig::validate, format_double

namespace {

using ddscara::ServoConfig;
using ddscara::sim::PlantConfig;

const std::string kData = std::string(DDSCARA_SOURCE_DIR) + "/data/";

std::string read_text(const std::string& path) {
  std::ifstream in(path);
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

// ---------------------------------------------------------------- generic walkers over the field lists
template <typename T>
struct IsArray : std::false_type {};
template <typename E, std::size_t N>
struct IsArray<std::array<E, N>> : std::true_type {};

//! Gives every field of `obj` (recursively) a new value distinct from its old one, from `counter`.
template <typename M>
void mutate(M& v, int& counter) {
  ++counter;
  if constexpr (std::is_same_v<M, bool>) {
    v = !v;
  } else if constexpr (std::is_integral_v<M>) {
    v = static_cast<M>(v + 3 + counter);
  } else if constexpr (std::is_floating_point_v<M>) {
    v = v * 1.5 + 0.1234567890123 * counter + 0.5;
  } else if constexpr (ddscara::NamedEnum<M>) {
    const auto& vals = ddscara::EnumNames<M>::values;
    std::size_t i = 0;
    while (vals[i].second != v) ++i;
    v = vals[(i + 1) % vals.size()].second;
  } else if constexpr (std::is_same_v<M, ddscara::PostureSchedule>) {
    if (counter % 2 == 0) {
      const double c = counter;
      const ddscara::ScheduleKnot k[3] = {{-1.0, {100.0 + c, 0.05, 120.0, 0.6}},
                                          {0.25, {150.0 + c, 0.04, 130.0, 0.65}},
                                          {1.5 + 1e-3 * c, {170.0, 0.03, 140.0 + c, 0.7}}};
      v = ddscara::PostureSchedule::pchip(k);
    } else {
      std::array<std::array<double, ddscara::kMaxScheduleDegree + 1>, 4> coeffs{};
      coeffs[0] = {300.0 + counter, 1.5, -0.25, 1e-3, 0.0, 0.0, 2.5e-7};
      coeffs[1] = {0.05, 0.0, 1e-4};
      coeffs[2] = {310.0, -2.0};
      coeffs[3] = {0.7, 1e-17};
      v = ddscara::PostureSchedule::polynomial(coeffs, -2.0, 2.0 + 1e-3 * counter);
    }
  } else if constexpr (ddscara::DescribedStruct<M>) {
    ddscara::for_each_field<M>([&](const auto& f) { mutate(v.*(f.member), counter); });
  } else if constexpr (IsArray<M>::value) {
    for (auto& e : v) mutate(e, counter);
  } else {  // Eigen vector
    for (Eigen::Index i = 0; i < v.size(); ++i) mutate(v(i), counter);
  }
}

//! Key paths of the fields where a and b differ ("" when equal).
template <typename M>
void differences(const M& a, const M& b, const std::string& path, std::vector<std::string>& out) {
  if constexpr (ddscara::DescribedStruct<M>) {
    ddscara::for_each_field<M>(
        [&](const auto& f) { differences(a.*(f.member), b.*(f.member), path + std::string(f.key) + ".", out); });
  } else if constexpr (std::is_same_v<M, ddscara::PostureSchedule>) {
    bool same = a.mode() == b.mode() && a.knot_count() == b.knot_count();
    for (int i = 0; same && i < a.knot_count(); ++i) {
      const auto& p = a.knots()[static_cast<std::size_t>(i)];
      const auto& q = b.knots()[static_cast<std::size_t>(i)];
      same = p.theta2 == q.theta2 && p.params.wz == q.params.wz && p.params.xz == q.params.xz &&
             p.params.wp == q.params.wp && p.params.xp == q.params.xp;
    }
    if (a.mode() == ddscara::ScheduleMode::Polynomial)
      same = same && a.polynomial_coefficients() == b.polynomial_coefficients() && a.theta_min() == b.theta_min() &&
             a.theta_max() == b.theta_max();
    if (!same) out.push_back(path);
  } else if constexpr (IsArray<M>::value) {
    for (std::size_t i = 0; i < a.size(); ++i) differences(a[i], b[i], path + "[" + std::to_string(i) + "].", out);
  } else if constexpr (std::is_class_v<M>) {  // Eigen vector
    if (!(a == b)) out.push_back(path);
  } else {
    if (!(a == b)) out.push_back(path);
  }
}

template <typename T>
std::vector<std::string> differences(const T& a, const T& b) {
  std::vector<std::string> out;
  differences(a, b, "", out);
  return out;
}

//! Number of leaf values (scalars, Eigen vectors, schedules) of T.
template <typename M>
int leaf_count(const M& v) {
  if constexpr (ddscara::DescribedStruct<M>) {
    int n = 0;
    ddscara::for_each_field<M>([&](const auto& f) { n += leaf_count(v.*(f.member)); });
    return n;
  } else if constexpr (IsArray<M>::value) {
    int n = 0;
    for (const auto& e : v) n += leaf_count(e);
    return n;
  } else {  // scalar, schedule, Eigen vector (one path each in differences())
    return 1;
  }
}

//! Expects f() to throw ConfigFileError whose message contains every needle.
template <typename F>
void expect_file_error(F&& f, std::initializer_list<const char*> needles) {
  try {
    f();
    ADD_FAILURE() << "no ConfigFileError";
  } catch (const ddscara::ConfigFileError& e) {
    for (const char* n : needles) EXPECT_NE(std::string(e.what()).find(n), std::string::npos) << e.what() << "\n  lacks: " << n;
  }
}

// ---------------------------------------------------------------- the field lists
struct TwoMembers {
  double a{0.0};
  int b{0};
};

}  // namespace

template <>
struct ddscara::ConfigFields<TwoMembers> {  // lists one of the two members: must be caught
  static constexpr std::string_view name = "TwoMembers";
  static constexpr auto fields = std::make_tuple(field("a", &TwoMembers::a));
};

namespace {

TEST(ConfigFields, MemberCountCatchesAFieldMissingFromItsList) {
  static_assert(ddscara::aggregate_member_count<TwoMembers>() == 2);
  static_assert(!ddscara::field_list_is_complete<TwoMembers>());
  // Counted by hand in servo/servo_config.hpp and sim/plant.hpp.
  static_assert(ddscara::aggregate_member_count<ServoConfig>() == 26);  // 18 + dff_model, dff_elastic, state_feedback_enabled, 5 payload_estimation*
  static_assert(ddscara::aggregate_member_count<ddscara::AxisServoConfig>() == 22);
  static_assert(ddscara::aggregate_member_count<PlantConfig>() == 19);
  SUCCEED();
}

TEST(ConfigFields, FormatDoubleIsPythonsRepr) {
  // Right-hand sides: repr(x) of CPython 3.11 (the spelling of the files written so far).
  const std::pair<double, const char*> cases[] = {
      {0.0, "0.0"}, {-0.0, "-0.0"}, {1.0, "1.0"}, {20000.0, "20000.0"}, {1e-07, "1e-07"}, {1e-10, "1e-10"},
      {0.0001, "0.0001"}, {1e-05, "1e-05"}, {1.5e-05, "1.5e-05"}, {1e16, "1e+16"}, {1e15, "1000000000000000.0"},
      {123456789012345678.0, "1.2345678901234568e+17"}, {0.1, "0.1"}, {-2.6179938779914944, "-2.6179938779914944"},
      {0.06999999999999999, "0.06999999999999999"}, {12566.370614359172, "12566.370614359172"},
      {5e-324, "5e-324"}, {1.7976931348623157e308, "1.7976931348623157e+308"}, {0.5773502691896257, "0.5773502691896257"},
      {123.0, "123.0"}, {-1e22, "-1e+22"}};
  for (const auto& [v, repr] : cases) EXPECT_EQ(ddscara::io_detail::format_double(v), repr) << repr;
}

// ---------------------------------------------------------------- servo files
TEST(ServoFile, PaperFileLoadsToThePaperDefault) {
  const ddscara::ScaraModel model(ddscara::paper_ddscara());
  const ServoConfig def = ServoConfig::paper_default(model);
  // Onto a default-constructed base: the file gives every field.
  const ServoConfig loaded = ddscara::load_servo_config(kData + "servo_paper.toml");
  EXPECT_EQ(differences(loaded, def), std::vector<std::string>{});
  EXPECT_EQ(loaded.axes[1].filters.slots[1].schedule.knot_count(), 9);
  EXPECT_DOUBLE_EQ(loaded.axes[0].filters.slots[1].schedule.knots()[0].params.wz, 488.13640876281164);
  // Written and read again: the same configuration, and the same text.
  const std::string text = ddscara::servo_to_toml(loaded);
  const ServoConfig again = ddscara::parse_servo_toml(text, "again.toml");
  EXPECT_EQ(differences(again, loaded), std::vector<std::string>{});
  EXPECT_EQ(ddscara::servo_to_toml(again), text);
}

TEST(ServoFile, WrittenTextIsTheFormerPythonWritersByteForByte) {
  // tests/python/config_py_reference/defaults_servo.toml: `ddscara defaults servo` of the Python
  // writer this replaces, with its header.
  const std::string header =
      "ddscara servo configuration: ServoConfig.paper_default for the seed's DDSCARA (`data/paper_ddscara.toml`).\n"
      "SI units (angles rad, rates rad/s, currents A, voltages V, frequencies Hz unless the comment says rad/s).\n"
      "Use with --servo FILE; a file may also give only the keys it changes. Field reference: docs/config.md.";
  const ddscara::ScaraModel model(ddscara::paper_ddscara());
  // The fields added after the recording (dff_model and the [dff_elastic] tables, issue 13) are not in it:
  // the text of every field the former writer knew is compared, and the new ones are checked to be there.
  std::string text = ddscara::servo_to_toml(ServoConfig::paper_default(model), header);
  const auto line = text.find("\ndff_model = \"Elastic\"");
  ASSERT_NE(line, std::string::npos);
  text.erase(line, text.find('\n', line + 1) - line);
  const auto sf = text.find("\nstate_feedback_enabled = false");  // added later still (issue 13, item 4)
  ASSERT_NE(sf, std::string::npos);
  text.erase(sf, text.find('\n', sf + 1) - sf);
  for (const char* key : {"payload_estimation", "payload_estimation_filter_cutoff", "payload_estimation_max_mass",
                          "payload_estimation_memory", "payload_estimation_prior_weight"}) {  // and later (issue 13, item 1)
    const auto at = text.find(std::string("\n") + key + " = ");
    ASSERT_NE(at, std::string::npos) << key;
    text.erase(at, text.find('\n', at + 1) - at);
  }
  const auto tables = text.find("\n[dff_elastic]");
  ASSERT_NE(tables, std::string::npos);
  EXPECT_NE(text.find("\n[[dff_elastic.joints]]", tables), std::string::npos);
  text.erase(tables);
  EXPECT_EQ(text, read_text(std::string(DDSCARA_SOURCE_DIR) + "/tests/python/config_py_reference/defaults_servo.toml"));
}

TEST(ServoFile, EveryFieldRoundTrips) {
  const ddscara::ScaraModel model(ddscara::paper_ddscara());
  const ServoConfig def = ServoConfig::paper_default(model);
  ServoConfig changed = def;
  int counter = 0;
  mutate(changed, counter);
  // Every leaf changed (so the comparison below sees every field).
  const auto changed_paths = differences(changed, def);
  EXPECT_EQ(static_cast<int>(changed_paths.size()), leaf_count(def));
  // Read back onto the paper default with the reader itself (parse_servo_toml would also run
  // ServoConfig::validate, which mutated values need not pass; the valid case is the next test).
  const std::string text = ddscara::servo_to_toml(changed);
  ServoConfig back = def;
  ddscara::io_detail::read_struct(toml::parse(text), back, "all.toml", "");
  EXPECT_EQ(differences(back, changed), std::vector<std::string>{});
  EXPECT_EQ(ddscara::servo_to_toml(back), text);
}

TEST(ServoFile, EveryValidFieldRoundTripsThroughAValidConfiguration) {
  // A valid servo with every field off its default, so parse_servo_toml's validation passes.
  const ddscara::ScaraModel model(ddscara::paper_ddscara());
  const ServoConfig def = ServoConfig::paper_default(model);
  ServoConfig c = def;
  c.current_loop_rate = 16000.0;
  c.outer_loop_divider = 2;
  c.bus_voltage_nominal = 300.0;
  c.bus_voltage_min = 40.5;
  c.bus_voltage_max = 410.25;
  c.voltage_limit_factor = 0.55;
  c.dff_enabled = false;
  c.velocity_ff_enabled = false;
  c.back_emf_decoupling = false;
  c.dq_decoupling = false;
  c.filters_enabled = false;
  c.filter_update = ddscara::FilterUpdate::EveryTick;
  c.filter_update_threshold = 2e-4;
  c.dff_coulomb_width = 0.02;
  c.current_input = ddscara::CurrentInput::PhaseCurrents;
  c.velocity_gain_scheduling = true;
  c.velocity_gain_reference_theta2 = 0.7;
  c.dff_model = ddscara::DffModel::Rigid;  // paper_default's is Elastic
  c.dff_elastic.reference_filter_cutoff = 350.0;  // < 0.05 x the 8 kHz outer rate
  c.dff_elastic.base.enabled = false;
  c.dff_elastic.base.inertia = 1.5;
  c.dff_elastic.base.stiffness = 2.0e4;
  c.dff_elastic.base.damping = 3.25;
  for (std::size_t i = 0; i < 2; ++i) {
    ddscara::AxisServoConfig& a = c.axes[i];
    const double k = 1.0 + 0.1 * static_cast<double>(i);
    c.dff_elastic.joints[i].stiffness *= 1.1 * k;
    c.dff_elastic.joints[i].damping *= 0.9 * k;
    c.dff_elastic.joints[i].transferred_inertia *= 1.2 * k;
    a.position_gain *= 1.1 * k;
    a.velocity_command_limit = 12.0 * k;
    a.velocity_gain *= 0.9;
    a.velocity_integral_gain *= 0.8;
    a.velocity_filter_cutoff = 500.0 * k;
    a.current_limit = 28.0 * k;
    a.current_gain *= 1.2;
    a.current_integral_gain *= 0.7;
    a.back_emf_constant *= 1.05;
    a.inductance *= 1.5;
    a.pole_pairs = 4 + static_cast<int>(i);
    a.electrical_offset = 0.3 * k;
    a.encoder_counts_per_rev = 1 << 20;
    a.encoder_max_jump = 5000 + static_cast<std::int64_t>(i);
    a.encoder_count_modulus = std::int64_t{1} << 32;
    a.following_error_limit = 0.15 * k;
    a.velocity_limit = 18.0 * k;
    a.overcurrent_limit = 36.0 * k;
    a.continuous_current = 14.0 * k;
    a.i2t_time = 2.0 * k;
    a.i2t_reset_level = 0.4 * k;
    a.filters.slots[2].enabled = true;
    a.filters.slots[2].type = ddscara::FilterType::Notch;
    const ddscara::ScheduleKnot knots[2] = {{-1.0, {900.0 * k, 0.02, 900.0 * k, 0.5}},
                                            {1.0, {950.0 * k, 0.03, 950.0 * k, 0.55}}};
    a.filters.slots[2].schedule = ddscara::PostureSchedule::pchip(knots);
  }
  std::array<std::array<double, ddscara::kMaxScheduleDegree + 1>, 4> coeffs{};
  coeffs[0] = {600.0, 20.0, -5.0};
  coeffs[1] = {0.05};
  coeffs[2] = {610.0, 10.0};
  coeffs[3] = {0.6, 0.01};
  c.axes[0].filters.slots[3] = {true, ddscara::FilterType::Biquad, ddscara::PostureSchedule::polynomial(coeffs, -2.0, 2.5)};
  c.validate<true>();
  const std::vector<std::string> unchanged_expected = {};
  const auto changed = differences(c, def);
  EXPECT_GE(changed.size(), 18u + 2u * 21u);
  const ServoConfig back = ddscara::parse_servo_toml(ddscara::servo_to_toml(c), "valid.toml", def);
  EXPECT_EQ(differences(back, c), unchanged_expected);
}

TEST(ServoFile, APartialFileChangesOnlyWhatItNames) {
  const ddscara::ScaraModel model(ddscara::paper_ddscara());
  const ServoConfig def = ServoConfig::paper_default(model);
  const ServoConfig c = ddscara::parse_servo_toml(
      "dff_enabled = false\n[[axes]]\n[[axes]]\nposition_gain = 12.5\n"
      "[[axes.filters.slots]]\n[[axes.filters.slots]]\n[[axes.filters.slots]]\nenabled = true\ntype = \"Notch\"\n"
      "[axes.filters.slots.schedule]\nmode = \"Constant\"\nknots = [[0.0, 900.0, 0.02, 900.0, 0.5]]\n",
      "part.toml", def);
  EXPECT_EQ(differences(c, def), (std::vector<std::string>{"axes.[1].position_gain.", "axes.[1].filters.slots.[2].enabled.",
                                                          "axes.[1].filters.slots.[2].type.",
                                                          "axes.[1].filters.slots.[2].schedule.", "dff_enabled."}));
  EXPECT_EQ(c.axes[1].filters.slots[2].schedule.evaluate(1.0).wz, 900.0);
}

TEST(ServoFile, BadFilesNameTheFileTheKeyTheValueAndTheLimit) {
  const auto parse = [](const std::string& text) { return [text] { ddscara::parse_servo_toml(text, "servo.toml"); }; };
  expect_file_error(parse("dff_enabeld = false\n"), {"servo.toml: dff_enabeld: unknown key (expected one of ", "dff_enabled"});
  expect_file_error(parse("[[axes]]\nposition_gian = 1.0\n"), {"servo.toml: axes[0].position_gian: unknown key"});
  expect_file_error(parse("dff_enabled = 1\n"), {"servo.toml: dff_enabled = 1 is invalid: expected true or false"});
  expect_file_error(parse("[[axes]]\nposition_gain = \"60 1/s\"\n"),
                    {"axes[0].position_gain = \"60 1/s\" is invalid: expected a number"});
  expect_file_error(parse("outer_loop_divider = 1.5\n"), {"outer_loop_divider = 1.5 is invalid: expected an integer"});
  expect_file_error(parse("outer_loop_divider = 3000000000\n"),
                    {"outer_loop_divider = 3000000000 is invalid: must be in [-2147483648, 2147483647]"});
  expect_file_error(parse("current_loop_rate = inf\n"), {"current_loop_rate = inf is invalid: must be finite"});
  expect_file_error(parse("current_input = \"DAxis\"\n"),
                    {"current_input = \"DAxis\" is invalid: expected one of QAxis, PhaseCurrents"});
  expect_file_error(parse("[[axes]]\n[[axes]]\n[[axes]]\n"), {"servo.toml: axes: at most 2 entries, got 3"});
  expect_file_error(parse("axes = 3\n"), {"axes: expected an array"});
  expect_file_error(parse("[[axes]]\nfilters = 2\n"), {"axes[0].filters: expected a table [axes[0].filters]"});
  expect_file_error(parse("current_loop_rate = \n"), {"servo.toml: line 1"});
  // Out of range: ServoConfig::validate's field, value and limit, named by the file's key path.
  expect_file_error(parse("[[axes]]\n[[axes]]\nvelocity_gain = -2.0\n"),
                    {"servo.toml: axes[1].velocity_gain = -2 is invalid: must be >= 0 A/(rad/s)"});
  expect_file_error(parse("outer_loop_divider = 0\n"), {"servo.toml: outer_loop_divider = 0 is invalid: must be in [1, 1000]"});
  // Schedules.
  const std::string slot = "[[axes]]\n[axes.filters]\n[[axes.filters.slots]]\nenabled = true\n[axes.filters.slots.schedule]\n";
  expect_file_error(parse(slot + "mode = \"Spline\"\nknots = [[0.0, 1.0, 0.0, 1.0, 0.5]]\n"),
                    {"axes[0].filters.slots[0].schedule.mode = \"Spline\" is invalid"});
  expect_file_error(parse(slot + "knots = [[0.0, 1.0, 0.0]]\n"),
                    {"axes[0].filters.slots[0].schedule.knots: expected rows [theta2, wz, xz, wp, xp]"});
  expect_file_error(parse(slot + "knots = [[1.0, 100.0, 0.0, 100.0, 0.5], [0.0, 100.0, 0.0, 100.0, 0.5]]\n"),
                    {"axes[0].filters.slots[0].schedule: PostureSchedule.knots[1].theta2 = 0", "strictly increasing"});
  expect_file_error(parse(slot + "knots = [[0.0, 1.0, 0.0, 1.0, 0.5]]\ncolour = 1\n"),
                    {"axes[0].filters.slots[0].schedule.colour: unknown key"});
  expect_file_error(parse(slot + "knots = [[0.0, 100.0, 0.0, 100.0, 0.5]]\nmode = \"Constant\"\ntheta_min = 1.0\n"),
                    {"schedule.theta_min: only with mode = \"Polynomial\""});
}

TEST(ServoFile, LoadChecksTheFileAndSaveIsAtomic) {
  const std::filesystem::path dir = std::filesystem::temp_directory_path() / ("ddscara_io_test_" + std::to_string(::getpid()));
  std::filesystem::create_directories(dir);
  expect_file_error([&] { ddscara::load_servo_config((dir / "missing.toml").string()); }, {"missing.toml", "file not found"});
  expect_file_error([&] { ddscara::load_servo_config(dir.string()); }, {"is a directory"});
  expect_file_error([&] { ddscara::load_servo_config("/dev/null"); }, {"/dev/null", "not a regular file"});
  const ddscara::ScaraModel model(ddscara::paper_ddscara());
  const ServoConfig def = ServoConfig::paper_default(model);
  const std::string target = (dir / "servo.toml").string();
  ddscara::save_servo_config(def, target, "header line");
  EXPECT_EQ(read_text(target).rfind("# header line\n", 0), 0u);
  EXPECT_EQ(differences(ddscara::load_servo_config(target), def), std::vector<std::string>{});
  for (const auto& e : std::filesystem::directory_iterator(dir))
    EXPECT_EQ(e.path().filename(), "servo.toml") << "temporary left behind";
  // A failed write leaves the target untouched.
  expect_file_error([&] { ddscara::save_servo_config(def, (dir / "no" / "such" / "dir.toml").string()); },
                    {"dir.toml", "cannot open temporary file"});
  std::filesystem::remove_all(dir);
}

// ---------------------------------------------------------------- plant files
TEST(PlantFile, PaperFileLoadsAndRoundTrips) {
  const PlantConfig loaded = ddscara::load_plant_config(kData + "plant_paper.toml");
  EXPECT_DOUBLE_EQ(loaded.joints[0].stiffness, 7926.96);
  EXPECT_DOUBLE_EQ(loaded.base.damping, 7.5398223686155035);
  EXPECT_EQ(loaded.integrator, ddscara::sim::Integrator::Auto);
  EXPECT_EQ(loaded.encoder_counts_per_rev[1], 8388608);
#ifdef DDSCARA_TEST_HAVE_SIM
  const PlantConfig def = PlantConfig::paper_default(ddscara::ScaraModel(ddscara::paper_ddscara()));
  EXPECT_EQ(differences(loaded, def), std::vector<std::string>{});
  const std::string header =
      "ddscara plant configuration: PlantConfig.paper_default for the seed's DDSCARA (`data/paper_ddscara.toml`).\n"
      "SI units. Use with --plant FILE; a file may also give only the keys it changes. Field reference: docs/config.md.";
  EXPECT_EQ(ddscara::plant_to_toml(def, header),
            read_text(std::string(DDSCARA_SOURCE_DIR) + "/tests/python/config_py_reference/defaults_plant.toml"));
#endif
  const std::string text = ddscara::plant_to_toml(loaded);
  EXPECT_EQ(differences(ddscara::parse_plant_toml(text, "again.toml"), loaded), std::vector<std::string>{});
}

TEST(PlantFile, EveryFieldRoundTrips) {
  const PlantConfig def{};
  PlantConfig changed = def;
  int counter = 0;
  mutate(changed, counter);
  EXPECT_EQ(static_cast<int>(differences(changed, def).size()), leaf_count(def));
  const PlantConfig back = ddscara::parse_plant_toml(ddscara::plant_to_toml(changed), "all.toml", def);
  EXPECT_EQ(differences(back, changed), std::vector<std::string>{});
}

TEST(PlantFile, BadFilesNameTheFileAndTheKey) {
  const auto parse = [](const std::string& text) { return [text] { ddscara::parse_plant_toml(text, "plant.toml"); }; };
  expect_file_error(parse("stifness = 1.0\n"), {"plant.toml: stifness: unknown key"});
  expect_file_error(parse("[[joints]]\nstiffness = 5000.0\n[[joints]]\n[[joints]]\n"), {"plant.toml: joints: at most 2 entries, got 3"});
  expect_file_error(parse("current_offset = [0.0]\n"), {"current_offset: expected 2 numbers, got 1"});
  expect_file_error(parse("current_offset = [\"a\", 0.0]\n"), {"current_offset = [\"a\", 0.0] is invalid: expected 2 numbers"});
  expect_file_error(parse("current_offset = [nan, 0.0]\n"), {"current_offset = [nan, 0.0] is invalid: values must be finite"});
  expect_file_error(parse("encoder_counts_per_rev = [1, 2, 3]\n"), {"encoder_counts_per_rev: expected exactly 2 values"});
  expect_file_error(parse("encoder_counts_per_rev = [1, 2.5]\n"), {"encoder_counts_per_rev[1] = 2.5 is invalid: expected an integer"});
  // Integers: the member type's range (found by the random comparison with the old loader: a
  // negative long was refused).
  EXPECT_EQ(ddscara::parse_plant_toml("max_steps_per_tick = -1099511627776\n").max_steps_per_tick, -1099511627776L);
  EXPECT_EQ(ddscara::parse_plant_toml("noise_seed = 9223372036854775807\n").noise_seed, 9223372036854775807ULL);
  expect_file_error(parse("fixed_substeps = -3000000000\n"), {"fixed_substeps = -3000000000 is invalid: must be in ["});
  expect_file_error(parse("noise_seed = -1\n"), {"noise_seed = -1 is invalid: must be in [0, 18446744073709551615]"});
  expect_file_error(parse("integrator = \"Euler\"\n"), {"integrator = \"Euler\" is invalid: expected one of ArkodeDirk, "});
  expect_file_error(parse("base = 1\n"), {"base: expected a table [base]"});
  expect_file_error(parse("[base]\nmass = 1.0\n"), {"base.mass: unknown key (expected one of damping, enabled, inertia, stiffness)"});
}

#ifdef DDSCARA_TEST_HAVE_SIM
TEST(PlantFile, RangesAreCheckedByValidateAsBefore) {
  // The reader checks keys and types; PlantConfig::validate (ddscara::sim) the value ranges.
  const PlantConfig c = ddscara::parse_plant_toml("[[joints]]\nstiffness = -5.0\n", "plant.toml");
  std::string why;
  EXPECT_FALSE(c.validate<false>(&why));
  EXPECT_NE(why.find("stiffness = -5 is invalid"), std::string::npos) << why;
}
#endif

}  // namespace

// The member spellings of the issue (ServoConfig::load / from_toml / to_toml / save, the same for
// PlantConfig) are the free functions: same configuration, same text, and a round trip through a file.
TEST(ConfigFiles, MemberFunctionsAreTheFileFunctions) {
  const ServoConfig s = ServoConfig::load(kData + "servo_paper.toml");
  EXPECT_EQ(s.to_toml(), ddscara::servo_to_toml(ddscara::load_servo_config(kData + "servo_paper.toml")));
  EXPECT_EQ(ServoConfig::from_toml(s.to_toml()).to_toml(), s.to_toml());
  const PlantConfig p = PlantConfig::load(kData + "plant_paper.toml");
  EXPECT_EQ(p.to_toml(), ddscara::plant_to_toml(ddscara::load_plant_config(kData + "plant_paper.toml")));
  EXPECT_EQ(PlantConfig::from_toml(p.to_toml()).to_toml(), p.to_toml());
  const std::string path =
      (std::filesystem::temp_directory_path() / ("ddscara_member_" + std::to_string(::getpid()) + ".toml")).string();
  s.save(path, "written by the member function");
  EXPECT_EQ(ServoConfig::load(path).to_toml(), s.to_toml());
  p.save(path);
  EXPECT_EQ(PlantConfig::load(path).to_toml(), p.to_toml());
  std::filesystem::remove(path);
}
