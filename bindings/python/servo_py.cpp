// Python bindings of the servo core: Bi-Quad filters (eq. 24), posture schedules, filter banks,
// ServoConfig (readable/writable gains, switches, schedules) and the two-axis Servo for scripting.
#include "fields_py.hpp"
#include "pickle_py.hpp"
#include "py_common.hpp"

#include <ddscara/core/biquad.hpp>
#include <ddscara/core/filter_bank.hpp>
#include <ddscara/core/posture_schedule.hpp>
#include <ddscara/servo/servo.hpp>
#include <ddscara/io/servo_fields.hpp>
#include <ddscara/io/servo_file.hpp>

#include <pybind11/complex.h>
#include <pybind11/eigen.h>
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <array>
#include <complex>
#include <optional>
#include <sstream>
#include <string>
#include <vector>

namespace ddscara::python {

namespace {

using CArray = py::array_t<std::complex<double>>;

//! Applies f(ω) to a scalar or an array of ω; returns a complex scalar or array of the same shape.
template <typename F>
py::object map_complex(const py::object& w, F&& f) {
  if (py::isinstance<py::float_>(w) || py::isinstance<py::int_>(w)) return py::cast(f(w.cast<double>()));
  const Array a = w.cast<Array>();
  std::vector<py::ssize_t> shape(a.shape(), a.shape() + a.ndim());
  CArray out(shape);
  const double* in = a.data();
  std::complex<double>* o = out.mutable_data();
  for (py::ssize_t i = 0; i < a.size(); ++i) o[i] = f(in[i]);
  return out;
}

std::string params_repr(const BiquadParams& p) {
  std::ostringstream s;
  s.precision(6);
  s << "BiquadParams(wz=" << p.wz << ", xz=" << p.xz << ", wp=" << p.wp << ", xp=" << p.xp << ")";
  return s.str();
}

//! Python-side filter: the TPT SVF realization (default) or a direct form, chosen by name.
class PyBiquad {
 public:
  PyBiquad(double wz, double xz, double wp, double xp, double fs, FilterType type, const std::string& structure)
      : svf_(type, BiquadParams{wz, xz, wp, xp}, fs),
        df1_(type, BiquadParams{wz, xz, wp, xp}, fs),
        df2t_(type, BiquadParams{wz, xz, wp, xp}, fs) {
    if (structure == "svf") {
      which_ = 0;
    } else if (structure == "df1") {
      which_ = 1;
    } else if (structure == "df2t") {
      which_ = 2;
    } else {
      throw ConfigError("Biquad.structure = '" + structure + "' is invalid: must be 'svf', 'df1' or 'df2t'");
    }
  }
  const detail::BiquadBase& base() const { return svf_; }
  double step(double x) {
    switch (which_) {
      case 1: return df1_.step(x);
      case 2: return df2t_.step(x);
      default: return svf_.step(x);
    }
  }
  void set_params(const BiquadParams& p) {
    svf_.set_params(p);
    df1_.set_params(p);
    df2t_.set_params(p);
  }
  void reset(double x) {
    svf_.reset(x);
    df1_.reset(x);
    df2t_.reset(x);
  }
  std::string structure() const { return which_ == 0 ? "svf" : which_ == 1 ? "df1" : "df2t"; }

 private:
  Biquad<double> svf_;
  BiquadDf1<double> df1_;
  BiquadDf2t<double> df2t_;
  int which_{0};
};

Array knots_array(const PostureSchedule& s) {
  const auto k = s.knots();
  Array out({static_cast<py::ssize_t>(k.size()), py::ssize_t{5}});
  double* o = out.mutable_data();
  for (std::size_t i = 0; i < k.size(); ++i) {
    o[5 * i + 0] = k[i].theta2;
    o[5 * i + 1] = k[i].params.wz;
    o[5 * i + 2] = k[i].params.xz;
    o[5 * i + 3] = k[i].params.wp;
    o[5 * i + 4] = k[i].params.xp;
  }
  return out;
}

PostureSchedule schedule_from_knots(const Array& a) {
  if (a.ndim() != 2 || a.shape(1) != 5)
    throw py::value_error("knots must have shape (n, 5): columns theta2 [rad], wz [rad/s], xz, wp [rad/s], xp");
  std::vector<ScheduleKnot> k(static_cast<std::size_t>(a.shape(0)));
  const double* d = a.data();
  for (std::size_t i = 0; i < k.size(); ++i)
    k[i] = ScheduleKnot{d[5 * i], BiquadParams{d[5 * i + 1], d[5 * i + 2], d[5 * i + 3], d[5 * i + 4]}};
  return PostureSchedule::pchip(k);
}

template <typename T, std::size_t N>
py::tuple refs_tuple(std::array<T, N>& arr, py::handle parent) {
  py::tuple t(N);
  for (std::size_t i = 0; i < N; ++i) t[i] = py::cast(&arr[i], py::return_value_policy::reference_internal, parent);
  return t;
}

py::list fault_names(std::uint32_t bits) {
  py::list out;
  for (ServoFault f : {ServoFault::FollowingError, ServoFault::OverCurrent, ServoFault::I2t, ServoFault::OverVelocity,
                       ServoFault::NonFiniteInput, ServoFault::EncoderFault, ServoFault::BusVoltage})
    if (has_fault(bits, f)) out.append(to_string(f));
  return out;
}

JointVec<> pair(const Array& a, const char* name) {
  if (a.size() != 2) throw py::value_error(std::string(name) + " must have 2 entries");
  return JointVec<>(a.data()[0], a.data()[1]);
}

// State of a schedule: (version, mode, knots (n, 5), polynomial coefficients (4, d+1), theta_min,
// theta_max). Table schedules are rebuilt by pchip() from their knots (the slopes are a function of
// the knots), polynomial ones by polynomial().
py::tuple schedule_state(const PostureSchedule& s) {
  Array coeffs({py::ssize_t{4}, py::ssize_t{kMaxScheduleDegree + 1}});
  for (std::size_t j = 0; j < 4; ++j)
    for (std::size_t i = 0; i <= static_cast<std::size_t>(kMaxScheduleDegree); ++i)
      coeffs.mutable_at(static_cast<py::ssize_t>(j), static_cast<py::ssize_t>(i)) = s.polynomial_coefficients()[j][i];
  return py::make_tuple(kPickleVersion, s.mode(), knots_array(s), coeffs, s.theta_min(), s.theta_max());
}

PostureSchedule schedule_from_state(const py::tuple& t) {
  check_state(t, 5, "PostureSchedule");
  if (t[1].cast<ScheduleMode>() == ScheduleMode::Polynomial) {
    const Array c = t[3].cast<Array>();
    std::array<std::array<double, kMaxScheduleDegree + 1>, 4> k{};
    for (py::ssize_t j = 0; j < 4; ++j)
      for (py::ssize_t i = 0; i <= kMaxScheduleDegree; ++i)
        k[static_cast<std::size_t>(j)][static_cast<std::size_t>(i)] = c.at(j, i);
    return PostureSchedule::polynomial(k, t[4].cast<double>(), t[5].cast<double>());
  }
  return schedule_from_knots(t[2].cast<Array>());
}

}  // namespace

void define_servo(py::module_& m) {
  py::enum_<FilterType>(m, "FilterType", "Analog prototype of a filter slot (eq. 24 and special cases).")
      .value("LowPass", FilterType::LowPass)
      .value("Notch", FilterType::Notch)
      .value("Biquad", FilterType::Biquad);

  py::enum_<ScheduleMode>(m, "ScheduleMode")
      .value("Constant", ScheduleMode::Constant)
      .value("Pchip", ScheduleMode::Pchip)
      .value("Polynomial", ScheduleMode::Polynomial);

  py::enum_<CurrentInput>(m, "CurrentInput", "Current measurement used by the servo's current loop.")
      .value("QAxis", CurrentInput::QAxis)
      .value("PhaseCurrents", CurrentInput::PhaseCurrents);
  py::enum_<FilterUpdate>(m, "FilterUpdate", "How the servo's filter banks follow the posture (docs/servo.md).")
      .value("Incremental", FilterUpdate::Incremental)
      .value("EveryTick", FilterUpdate::EveryTick);

  py::enum_<DffModel>(m, "DffModel", "Which dynamics feedforward the servo adds (ServoConfig.dff_model).")
      .value("Rigid", DffModel::Rigid, "eq. (25) on the link reference")
      .value("Elastic", DffModel::Elastic, "inverse compliant model: motor-side references + current");
  py::class_<ElasticJointModel>(m, "ElasticJointModel", "One joint's transmission as the elastic feedforward assumes it.")
      .def(py::init<>())
      .def_readwrite("stiffness", &ElasticJointModel::stiffness, "K_S [N·m/rad], > 0")
      .def_readwrite("damping", &ElasticJointModel::damping, "K_CV [N·m·s/rad], >= 0")
      .def_readwrite("transferred_inertia", &ElasticJointModel::transferred_inertia,
                     "ΔJ, motor side of the compliance [kg·m²], >= 0")
      .def(described_pickle<ElasticJointModel>());
  py::class_<ElasticBaseModel>(m, "ElasticBaseModel", "The flexible mounting as the elastic feedforward assumes it.")
      .def(py::init<>())
      .def_readwrite("enabled", &ElasticBaseModel::enabled, "False: rigid ground")
      .def_readwrite("inertia", &ElasticBaseModel::inertia, "J_B [kg·m²]")
      .def_readwrite("stiffness", &ElasticBaseModel::stiffness, "K_B [N·m/rad]")
      .def_readwrite("damping", &ElasticBaseModel::damping, "D_B [N·m·s/rad]")
      .def(described_pickle<ElasticBaseModel>());
  py::class_<ElasticFeedforwardConfig>(m, "ElasticFeedforwardConfig",
                                       R"doc(Parameters of DffModel.Elastic (ServoConfig.dff_elastic).

joints[i]: ElasticJointModel (live references); base: ElasticBaseModel; reference_filter_cutoff [Hz]:
0 = use the setpoint's jerk and snap (needs a C4 reference, e.g. scurve(..., jerk_smoothing=0.25)),
> 0 = derive them from the acceleration by a critically damped 2nd-order filter.
paper_default(robot) copies PlantConfig.paper_default's documented values.)doc")
      .def(py::init<>())
      .def_static("paper_default", [](const Robot& r) { return ElasticFeedforwardConfig::paper_default(r.model()); },
                  py::arg("robot"))
      .def_property_readonly(
          "joints", [](py::object self) { return refs_tuple(self.cast<ElasticFeedforwardConfig&>().joints, self); },
          "(joint 0, joint 1) ElasticJointModel, live references")
      .def_readwrite("base", &ElasticFeedforwardConfig::base, "ElasticBaseModel")
      .def_readwrite("reference_filter_cutoff", &ElasticFeedforwardConfig::reference_filter_cutoff, "[Hz], 0 = off")
      .def(described_pickle<ElasticFeedforwardConfig>());

  py::enum_<ServoFault>(m, "ServoFault", py::arithmetic(), "Fault bits of ServoOutput.faults (latched).")
      .value("None_", ServoFault::None)
      .value("FollowingError", ServoFault::FollowingError)
      .value("OverCurrent", ServoFault::OverCurrent)
      .value("I2t", ServoFault::I2t)
      .value("OverVelocity", ServoFault::OverVelocity)
      .value("NonFiniteInput", ServoFault::NonFiniteInput)
      .value("EncoderFault", ServoFault::EncoderFault)
      .value("BusVoltage", ServoFault::BusVoltage);
  m.def("fault_names", &fault_names, py::arg("bits"), "Names of the ServoFault bits set in `bits`.");

  py::class_<BiquadParams>(m, "BiquadParams", "Physical parameters of eq. (24): wz, wp [rad/s], xz, xp [-].")
      .def(py::init([](double wz, double xz, double wp, double xp) { return BiquadParams{wz, xz, wp, xp}; }),
           py::arg("wz") = 100.0, py::arg("xz") = 0.0, py::arg("wp") = 100.0, py::arg("xp") = 0.5)
      .def_readwrite("wz", &BiquadParams::wz, "ωz [rad/s]")
      .def_readwrite("xz", &BiquadParams::xz, "ξz [-]")
      .def_readwrite("wp", &BiquadParams::wp, "ωp [rad/s]")
      .def_readwrite("xp", &BiquadParams::xp, "ξp [-]")
      .def(described_pickle<BiquadParams>())
      .def("__repr__", &params_repr);

  m.def(
      "discretize_biquad",
      [](FilterType type, const BiquadParams& p, double fs) {
        validate_biquad<true>(type, p, fs, "discretize_biquad");
        const DigitalBiquad d = discretize(type, p, fs);
        return py::make_tuple(std::vector<double>{d.b0, d.b1, d.b2}, std::vector<double>{1.0, d.a1, d.a2});
      },
      py::arg("type"), py::arg("params"), py::arg("fs"),
      "Prewarped bilinear transform: (b, a) of H(z) with a[0] = 1.");

  py::class_<PyBiquad>(m, "Biquad", R"doc(Bi-Quad filter of eq. (24), discretized by the prewarped bilinear transform.

Biquad(wz, xz, wp, xp, fs, type=FilterType.Biquad, structure="svf"): frequencies in rad/s, fs in Hz.
Notch: type=FilterType.Notch (wp is forced to wz). Low-pass: type=FilterType.LowPass (wz, xz unused).
structure: "svf" (TPT state-variable filter, used by the servo), "df1" or "df2t" (same H(z)).)doc")
      .def(py::init<double, double, double, double, double, FilterType, const std::string&>(), py::arg("wz"),
           py::arg("xz"), py::arg("wp"), py::arg("xp"), py::arg("fs"), py::arg("type") = FilterType::Biquad,
           py::arg("structure") = "svf")
      .def_static(
          "notch", [](double w0, double xz, double xp, double fs) {
            return PyBiquad(w0, xz, w0, xp, fs, FilterType::Notch, "svf");
          },
          py::arg("w0"), py::arg("xz"), py::arg("xp"), py::arg("fs"), "Notch at w0 [rad/s], depth xz/xp.")
      .def_static(
          "lowpass", [](double wp, double xp, double fs) {
            return PyBiquad(wp, 0.0, wp, xp, fs, FilterType::LowPass, "svf");
          },
          py::arg("wp"), py::arg("xp"), py::arg("fs"), "2nd-order low-pass wp² / (s² + 2 xp wp s + wp²).")
      .def_property_readonly("type", [](const PyBiquad& b) { return b.base().type(); })
      .def_property_readonly("fs", [](const PyBiquad& b) { return b.base().sample_rate(); }, "[Hz]")
      .def_property_readonly("params", [](const PyBiquad& b) { return b.base().params(); })
      .def_property_readonly("structure", &PyBiquad::structure)
      .def_property_readonly(
          "prewarp_frequency", [](const PyBiquad& b) { return prewarp_frequency(b.base().type(), b.base().params()); },
          "ω0 [rad/s] where the discrete response equals the analog one")
      .def_property_readonly(
          "coefficients",
          [](const PyBiquad& b) {
            const DigitalBiquad d = b.base().coefficients();
            return py::make_tuple(std::vector<double>{d.b0, d.b1, d.b2}, std::vector<double>{1.0, d.a1, d.a2});
          },
          "(b, a) of H(z) = (b0 + b1 z⁻¹ + b2 z⁻²) / (1 + a1 z⁻¹ + a2 z⁻²)")
      .def(
          "response", [](const PyBiquad& b, const py::object& w) { return map_complex(w, [&](double x) { return b.base().response(x); }); },
          py::arg("omega"), "Discrete response H(exp(j ω / fs)) at ω [rad/s] (scalar or array).")
      .def(
          "analog_response",
          [](const PyBiquad& b, const py::object& w) {
            return map_complex(w, [&](double x) { return analog_response(b.base().type(), b.base().params(), x); });
          },
          py::arg("omega"), "Analog T(jω) of eq. (24) at ω [rad/s].")
      .def(
          "filter",
          [](PyBiquad& b, const Array& x) {
            Array y(std::vector<py::ssize_t>(x.shape(), x.shape() + x.ndim()));
            const double* in = x.data();
            double* out = y.mutable_data();
            for (py::ssize_t i = 0; i < x.size(); ++i) out[i] = b.step(in[i]);
            return y;
          },
          py::arg("x"), "Filters the samples x (state carries over between calls).")
      .def("step", &PyBiquad::step, py::arg("x"), "Filters one sample.")
      .def("set_params", &PyBiquad::set_params, py::arg("params"), "Loads new parameters (clamped, never throws).")
      .def("reset", &PyBiquad::reset, py::arg("x") = 0.0, "Steady state for a constant input x.")
      .def("__repr__", [](const PyBiquad& b) {
        return std::string("Biquad(") + to_string(b.base().type()) + ", " + params_repr(b.base().params()) +
               ", fs=" + std::to_string(b.base().sample_rate()) + ", structure='" + b.structure() + "')";
      });

  py::class_<PostureSchedule>(m, "PostureSchedule", R"doc(Filter parameters over the elbow angle θ2.

PostureSchedule.constant(params), PostureSchedule.pchip(knots) with knots of shape (n, 5):
theta2 [rad], wz [rad/s], xz, wp [rad/s], xp (monotone cubic, Fritsch-Carlson), or
PostureSchedule.polynomial(coeffs (4, d+1) for wz, xz, wp, xp in ascending powers, theta_min, theta_max).)doc")
      .def(py::init<>())
      .def_static("constant", &PostureSchedule::constant, py::arg("params"))
      .def_static("pchip", &schedule_from_knots, py::arg("knots"))
      .def_static(
          "polynomial",
          [](const Array& c, double lo, double hi) {
            if (c.ndim() != 2 || c.shape(0) != 4 || c.shape(1) < 1 || c.shape(1) > kMaxScheduleDegree + 1)
              throw py::value_error("coeffs must have shape (4, d+1) with d <= " + std::to_string(kMaxScheduleDegree));
            std::array<std::array<double, kMaxScheduleDegree + 1>, 4> k{};
            for (py::ssize_t j = 0; j < 4; ++j)
              for (py::ssize_t i = 0; i < c.shape(1); ++i)
                k[static_cast<std::size_t>(j)][static_cast<std::size_t>(i)] = c.at(j, i);
            return PostureSchedule::polynomial(k, lo, hi);
          },
          py::arg("coeffs"), py::arg("theta_min"), py::arg("theta_max"))
      .def_static(
          "fit_polynomial",
          [](const Array& pts, int degree) {
            if (pts.ndim() != 2 || pts.shape(1) != 5)
              throw py::value_error("points must have shape (n, 5): theta2 [rad], wz [rad/s], xz, wp [rad/s], xp");
            std::vector<ScheduleKnot> k(static_cast<std::size_t>(pts.shape(0)));
            const double* d = pts.data();
            for (std::size_t i = 0; i < k.size(); ++i)
              k[i] = ScheduleKnot{d[5 * i], BiquadParams{d[5 * i + 1], d[5 * i + 2], d[5 * i + 3], d[5 * i + 4]}};
            return PostureSchedule::fit_polynomial(k, degree);
          },
          py::arg("points"), py::arg("degree"), "Least-squares polynomial per parameter through measured points.")
      .def_property_readonly(
          "coefficients",
          [](const PostureSchedule& s) {
            Array out({py::ssize_t{4}, py::ssize_t{kMaxScheduleDegree + 1}});
            for (std::size_t j = 0; j < 4; ++j)
              for (std::size_t i = 0; i <= static_cast<std::size_t>(kMaxScheduleDegree); ++i)
                out.mutable_at(static_cast<py::ssize_t>(j), static_cast<py::ssize_t>(i)) = s.polynomial_coefficients()[j][i];
            return out;
          },
          "(4, 7) polynomial coefficients (ascending powers of θ2) of wz, xz, wp, xp (Polynomial mode)")
      .def_property_readonly("mode", &PostureSchedule::mode)
      .def(py::pickle(&schedule_state, &schedule_from_state))
      .def_property_readonly("knots", &knots_array, "(n, 5) array theta2, wz, xz, wp, xp")
      .def_property_readonly("theta_min", &PostureSchedule::theta_min, "[rad]")
      .def_property_readonly("theta_max", &PostureSchedule::theta_max, "[rad]")
      .def("evaluate", &PostureSchedule::evaluate, py::arg("theta2"), "Parameters at θ2 [rad].")
      .def("__repr__", [](const PostureSchedule& s) {
        const char* mode = s.mode() == ScheduleMode::Constant ? "Constant" : s.mode() == ScheduleMode::Pchip ? "Pchip" : "Polynomial";
        return std::string("PostureSchedule(mode=") + mode + ", knots=" + std::to_string(s.knot_count()) + ")";
      })
      .def(
          "evaluate_array",
          [](const PostureSchedule& s, const Array& th) {
            Array out({th.size(), py::ssize_t{4}});
            double* o = out.mutable_data();
            for (py::ssize_t i = 0; i < th.size(); ++i) {
              const BiquadParams p = s.evaluate(th.data()[i]);
              o[4 * i] = p.wz, o[4 * i + 1] = p.xz, o[4 * i + 2] = p.wp, o[4 * i + 3] = p.xp;
            }
            return out;
          },
          py::arg("theta2"), "(n, 4) array of wz, xz, wp, xp at each θ2.")
      .def(
          "validate",
          [](const PostureSchedule& s, FilterType t, double fs) { s.validate<true>(t, fs, "PostureSchedule"); },
          py::arg("type"), py::arg("fs"), "Raises ConfigError if some posture gives invalid parameters.");

  py::class_<FilterSlotConfig>(m, "FilterSlotConfig", "One slot of a filter bank.")
      .def(py::init<>())
      .def_readwrite("enabled", &FilterSlotConfig::enabled)
      .def_readwrite("type", &FilterSlotConfig::type)
      .def_readwrite("schedule", &FilterSlotConfig::schedule, "PostureSchedule (assign a new one to change it)")
      .def(described_pickle<FilterSlotConfig>())
      .def("__repr__", [](const FilterSlotConfig& s) {
        return std::string("FilterSlotConfig(enabled=") + (s.enabled ? "True" : "False") + ", type=" +
               to_string(s.type) + ", knots=" + std::to_string(s.schedule.knot_count()) + ")";
      });

  py::class_<FilterBankConfig>(m, "FilterBankConfig", "Up to MAX_FILTERS posture-scheduled filters in series.")
      .def(py::init<>())
      .def_property_readonly(
          "slots", [](py::object self) { return refs_tuple(self.cast<FilterBankConfig&>().slots, self); },
          "Tuple of the slots (live references: slot fields can be assigned).")
      .def(
          "__getitem__",
          [](FilterBankConfig& c, int i) -> FilterSlotConfig& {
            if (i < 0 || i >= kMaxFilters) throw py::index_error("slot index out of range");
            return c.slots[static_cast<std::size_t>(i)];
          },
          py::return_value_policy::reference_internal)
      .def("__len__", [](const FilterBankConfig&) { return kMaxFilters; })
      .def(described_pickle<FilterBankConfig>())
      .def("active_count", &FilterBankConfig::active_count)
      .def(
          "response",
          [](const FilterBankConfig& c, const py::object& w, double theta2, double fs) {
            return map_complex(w, [&](double x) { return c.response(x, theta2, fs); });
          },
          py::arg("omega"), py::arg("theta2"), py::arg("fs"),
          "Discrete response of the enabled slots at posture θ2 [rad], ω [rad/s], sample rate fs [Hz].")
      .def(
          "analog_response",
          [](const FilterBankConfig& c, const py::object& w, double theta2) {
            return map_complex(w, [&](double x) { return c.analog_response(x, theta2); });
          },
          py::arg("omega"), py::arg("theta2"));
  m.attr("MAX_FILTERS") = kMaxFilters;

  py::class_<AxisServoConfig>(m, "AxisServoConfig", "Gains, limits, filters and encoder of one axis (SI units).")
      .def(py::init<>())
      .def_readwrite("filters", &AxisServoConfig::filters, "FilterBankConfig (live reference)")
      .def(described_pickle<AxisServoConfig>())
      .def("__repr__", [](const AxisServoConfig& a) {
        std::ostringstream o;
        o.precision(6);
        o << "AxisServoConfig(position_gain=" << a.position_gain << ", velocity_gain=" << a.velocity_gain
          << ", velocity_integral_gain=" << a.velocity_integral_gain << ", current_gain=" << a.current_gain
          << ", current_integral_gain=" << a.current_integral_gain << ", current_limit=" << a.current_limit
          << ", filters=" << a.filters.active_count() << " active)";
        return o.str();
      });

  py::class_<ServoConfig>(m, "ServoConfig", R"doc(Configuration of the two-axis servo (validated by Servo()).

ServoConfig.paper_default(robot): the design rule of docs/servo.md (current loop 1 kHz, velocity loop
40 Hz, position loop 10 Hz; per axis a 2 kHz low-pass and the θ2-scheduled Bi-Quad tune_filters placed
on the paper plant). cfg.axes[i] are live
references: cfg.axes[0].velocity_gain = 20 changes the configuration.)doc")
      .def(py::init<>())
      .def_static("paper_default", [](const Robot& r) { return ServoConfig::paper_default(r.model()); },
                  py::arg("robot"))
      .def_property_readonly(
          "axes", [](py::object self) { return refs_tuple(self.cast<ServoConfig&>().axes, self); },
          "(axis 0, axis 1) AxisServoConfig, live references")
      .def(
          "axis",
          [](ServoConfig& c, int i) -> AxisServoConfig& {
            if (i < 0 || i >= kNumJoints) throw py::index_error("axis must be 0 or 1");
            return c.axes[static_cast<std::size_t>(i)];
          },
          py::arg("i"), py::return_value_policy::reference_internal)
      .def_readwrite("current_input", &ServoConfig::current_input, "CurrentInput.QAxis or PhaseCurrents")
      .def("validate", [](const ServoConfig& c) { c.validate<true>(); }, "Raises ConfigError naming the bad field.")
      .def(described_pickle<ServoConfig>())
      .def_static(
          "load", [](const std::string& path, const ServoConfig& base) { return load_servo_config(path, base); },
          py::arg("path"), py::arg("base") = ServoConfig{},
          "Reads a servo file (TOML, docs/config.md) onto `base` (usually ServoConfig.paper_default(robot)): keys "
          "not in the file keep base's value. Raises ConfigFileError naming the file, the key, the value and the "
          "limit (unknown keys, wrong types, ServoConfig.validate).")
      .def_static(
          "from_toml",
          [](const std::string& text, const ServoConfig& base, const std::string& source) {
            return parse_servo_toml(text, source, base);
          },
          py::arg("text"), py::arg("base") = ServoConfig{}, py::arg("source") = "<string>",
          "Like load() for TOML text; `source` names it in messages.")
      .def("to_toml", [](const ServoConfig& c, const std::string& header) { return servo_to_toml(c, header); },
           py::arg("header") = "",
           "Every field as TOML text (keys sorted, units in comments), `header` lines first as comments; "
           "ServoConfig.from_toml of it gives this configuration back exactly.")
      .def("save",
           [](const ServoConfig& c, const std::string& path, const std::string& header) {
             save_servo_config(c, path, header);
           },
           py::arg("path"), py::arg("header") = "", "Writes to_toml(header) to `path` atomically (temporary + rename).")
      .def("copy", [](const ServoConfig& c) { return ServoConfig(c); })
      .def("__copy__", [](const ServoConfig& c) { return ServoConfig(c); })
      .def("__deepcopy__", [](const ServoConfig& c, py::dict) { return ServoConfig(c); }, py::arg("memo"))
      .def("__repr__", [](const ServoConfig& c) {
        std::ostringstream o;
        o << "ServoConfig(current_loop_rate=" << c.current_loop_rate << ", outer_loop_divider=" << c.outer_loop_divider
          << ", dff_enabled=" << (c.dff_enabled ? "True" : "False")
          << ", velocity_ff_enabled=" << (c.velocity_ff_enabled ? "True" : "False")
          << ", filters_enabled=" << (c.filters_enabled ? "True" : "False") << ")";
        return o.str();
      });

  // Fields of the lists (servo_fields.hpp) not bound above: a new field needs no binding line.
  bind_missing_fields<BiquadParams>(m);
  bind_missing_fields<FilterSlotConfig>(m);
  bind_missing_fields<FilterBankConfig>(m);
  bind_missing_fields<AxisServoConfig>(m);
  bind_missing_fields<ServoConfig>(m);
  bind_missing_fields<ElasticJointModel>(m);
  bind_missing_fields<ElasticBaseModel>(m);
  bind_missing_fields<ElasticFeedforwardConfig>(m);

  py::class_<ServoOutput>(m, "ServoOutput", "Outputs of one servo tick.")
      .def_readonly("voltage_q", &ServoOutput::voltage_q, "[V]")
      .def_readonly("current_ref", &ServoOutput::current_ref, "[A]")
      .def_readonly("current_ff", &ServoOutput::current_ff, "DFF part, eq. (25) [A]")
      .def_readonly("position", &ServoOutput::position, "link, from the encoder [rad]")
      .def_readonly("velocity_estimate", &ServoOutput::velocity_estimate, "[rad/s]")
      .def_readonly("following_error", &ServoOutput::following_error, "position_reference - position [rad]")
      .def_readonly("position_reference", &ServoOutput::position_reference,
                    "what the position loop tracks: the link reference, or θL + δ with DffModel.Elastic [rad]")
      .def_readonly("velocity_command", &ServoOutput::velocity_command, "[rad/s]")
      .def_readonly("i2t_level", &ServoOutput::i2t_level, "trips at 1")
      .def_readonly("voltage_d", &ServoOutput::voltage_d, "[V] (PhaseCurrents only)")
      .def_readonly("current_q_measured", &ServoOutput::current_q_measured, "[A]")
      .def_readonly("current_d_measured", &ServoOutput::current_d_measured, "[A]")
      .def_readonly("electrical_angle", &ServoOutput::electrical_angle, "[rad]")
      .def_readonly("velocity_gain_scale", &ServoOutput::velocity_gain_scale, "J(θ2)/J_ref applied to Kvp, Kvi")
      .def_readonly("velocity_integral", &ServoOutput::velocity_integral, "velocity-PI integrator [A]")
      .def_readonly("payload_mass", &ServoOutput::payload_mass,
                    "payload mass the DFF uses [kg]: the online estimate with payload_estimation, else the model's")
      .def_readonly("faults", &ServoOutput::faults, "OR of ServoFault bits")
      .def_property_readonly("fault_names", [](const ServoOutput& o) { return fault_names(o.faults); })
      .def_readonly("axis_faults", &ServoOutput::axis_faults)
      .def_readonly("saturated", &ServoOutput::saturated, "a clamp was active (False in the safe state)")
      .def_readonly("pwm_enabled", &ServoOutput::pwm_enabled,
                    "gate enable: False (any latched fault) = all gates off, open-circuit windings; zero voltage "
                    "with the gates on would short a spinning motor")
      .def_readonly("posture", &ServoOutput::posture, "θ2 [rad]")
      .def("__repr__", [](const ServoOutput& o) {
        std::ostringstream s2;
        s2.precision(6);
        s2 << "ServoOutput(voltage_q=[" << o.voltage_q(0) << ", " << o.voltage_q(1) << "], current_ref=["
           << o.current_ref(0) << ", " << o.current_ref(1) << "], pwm_enabled=" << (o.pwm_enabled ? "True" : "False")
           << ", faults=0x" << std::hex << o.faults << ")";
        return s2.str();
      });

  py::class_<Servo>(m, "Servo", R"doc(The two-axis real-time servo (Fig. 5): one step() per current-loop tick.)doc")
      .def(py::init([](const Robot& r, const ServoConfig& c) { return Servo(r.model(), c); }), py::arg("robot"),
           py::arg("config"))
      .def(
          "step",
          [](Servo& s, const Array& q_ref, const Array& v_ref, const Array& a_ref, const std::vector<std::int64_t>& counts,
             const Array& current_q, double bus_voltage, const std::vector<bool>& encoder_ok,
             const std::optional<Array>& phase_currents) {
            if (counts.size() != 2 || encoder_ok.size() != 2)
              throw py::value_error("encoder_counts and encoder_ok must have 2 entries");
            ServoInput in;
            in.setpoint.q = pair(q_ref, "q_ref");
            in.setpoint.v = pair(v_ref, "v_ref");
            in.setpoint.a = pair(a_ref, "a_ref");
            in.encoder_counts = {counts[0], counts[1]};
            in.current_q = pair(current_q, "current_q");
            in.bus_voltage = bus_voltage;
            in.encoder_ok = {encoder_ok[0], encoder_ok[1]};
            if (phase_currents) {
              const Array& pc = *phase_currents;
              if (pc.ndim() != 2 || pc.shape(0) != 2 || pc.shape(1) != 2)
                throw py::value_error("phase_currents must have shape (2, 2): (ia, ib) per axis");
              for (std::size_t a = 0; a < 2; ++a)
                in.phase_currents[a] = {pc.at(static_cast<py::ssize_t>(a), 0), pc.at(static_cast<py::ssize_t>(a), 1)};
            }
            return s.step(in);
          },
          py::arg("q_ref"), py::arg("v_ref"), py::arg("a_ref"), py::arg("encoder_counts"), py::arg("current_q"),
          py::arg("bus_voltage") = 310.0, py::arg("encoder_ok") = std::vector<bool>{true, true},
          py::arg("phase_currents") = py::none(),
          "One tick: setpoint (rad, rad/s, rad/s²), motor encoder counts, q-axis currents [A], bus [V].")
      .def("reset", [](Servo& s, const Array& q) { s.reset(pair(q, "q_link")); }, py::arg("q_link"),
           "Clears integrators, filters and latched faults (a latched I2t fault only once the i²t level is below "
           "i2t_reset_level; the i²t estimate itself is kept). q_link [rad]: the expected position, checked "
           "against the next encoder reading (EncoderFault if further than the jump limit); NaN = unknown.")
      .def_property_readonly("i2t_level", &Servo::i2t_level, "i²t energy / trip level per axis [-]")
      .def_property_readonly("payload_mass", &Servo::payload_mass,
                             "payload mass the DFF uses [kg]: the estimate with payload_estimation, else the model's")
      .def("reset_payload_estimate", &Servo::reset_payload_estimate,
           "The payload estimate back to the model's payload mass, without data (reset() keeps it).")
      .def("encoder_jump_limit", &Servo::encoder_jump_limit, py::arg("axis"), "per-tick jump limit in use [counts]")
      .def_property_readonly("dt", &Servo::dt, "[s]")
      .def_property_readonly("outer_dt", &Servo::outer_dt, "[s]")
      .def_property_readonly("config", &Servo::config)
      .def_property_readonly("faults", &Servo::faults)
      .def("counts_to_link", &Servo::counts_to_link, py::arg("axis"), py::arg("counts"), "[rad]")
      .def("link_to_counts", &Servo::link_to_counts, py::arg("axis"), py::arg("q_link"))
      .def(
          "filter_response",
          [](const Servo& s, int axis, const py::object& w) {
            if (axis < 0 || axis >= kNumJoints) throw py::index_error("axis must be 0 or 1");
            return map_complex(w, [&](double x) { return s.filter_bank(axis).response(x); });
          },
          py::arg("axis"), py::arg("omega"), "Response of the axis's filter bank as currently loaded, ω [rad/s].");
}

}  // namespace ddscara::python
