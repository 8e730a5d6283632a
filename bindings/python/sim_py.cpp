// Bindings of the simulator (ddscara::sim): plant configuration, closed-loop runner, square task,
// frequency response, sampled-data stability and filter placement.
#include "fields_py.hpp"
#include "pickle_py.hpp"
#include "py_cancel.hpp"
#include "py_common.hpp"

#include <functional>

#include <ddscara/core/scurve.hpp>
#include <ddscara/servo/servo.hpp>
#include <ddscara/core/trajectory.hpp>
#include <ddscara/io/plant_fields.hpp>
#include <ddscara/io/plant_file.hpp>
#include <ddscara/sim/closed_loop.hpp>
#include <ddscara/sim/frequency_response.hpp>
#include <ddscara/sim/plant.hpp>

#include <pybind11/complex.h>
#include <pybind11/eigen.h>
#include <pybind11/stl.h>

#include <optional>
#include <sstream>
#include <string>

namespace ddscara::python {
namespace {

using namespace ddscara::sim;  // NOLINT: binding TU only

//! (n, 2) array from a vector of JointVec.
Array rows(const std::vector<JointVec<>>& v) {
  Array a({static_cast<py::ssize_t>(v.size()), py::ssize_t{2}});
  double* p = a.mutable_data();
  for (std::size_t k = 0; k < v.size(); ++k) {
    p[2 * k] = v[k](0);
    p[2 * k + 1] = v[k](1);
  }
  return a;
}
Array vec(const std::vector<double>& v) {
  Array a({static_cast<py::ssize_t>(v.size())});
  std::copy(v.begin(), v.end(), a.mutable_data());
  return a;
}
py::array_t<std::complex<double>> cvec(const std::vector<std::complex<double>>& v) {
  py::array_t<std::complex<double>> a({static_cast<py::ssize_t>(v.size())});
  std::copy(v.begin(), v.end(), a.mutable_data());
  return a;
}
Array db(const std::vector<std::complex<double>>& v) {
  Array a({static_cast<py::ssize_t>(v.size())});
  for (std::size_t k = 0; k < v.size(); ++k) a.mutable_data()[k] = 20.0 * std::log10(std::abs(v[k]));
  return a;
}
//! Unwrapped phase [deg], shifted so that it starts in (-180, 180].
Array phase_deg(const std::vector<std::complex<double>>& v) {
  Array a({static_cast<py::ssize_t>(v.size())});
  double prev = 0.0, offset = 0.0;
  for (std::size_t k = 0; k < v.size(); ++k) {
    double p = std::arg(v[k]) * 180.0 / M_PI;
    if (k > 0) {
      while (p + offset - prev > 180.0) offset -= 360.0;
      while (p + offset - prev < -180.0) offset += 360.0;
    }
    prev = p + offset;
    a.mutable_data()[k] = prev;
  }
  return a;
}

std::vector<std::string> fault_names(std::uint32_t bits) {
  std::vector<std::string> out;
  for (int b = 0; b < 32; ++b)
    if (bits & (1u << b)) out.emplace_back(to_string(static_cast<ServoFault>(1u << b)));
  return out;
}

//! A Trajectory, or a list of moves (Trajectory) and rests (float seconds) -> AnyTrajectory.
AnyTrajectory as_task(const py::object& obj) {
  if (py::isinstance<py::list>(obj) || py::isinstance<py::tuple>(obj)) {
    TrajectorySequence seq;
    std::size_t i = 0;
    for (const py::handle h : obj) {
      if (py::isinstance<py::float_>(h) || py::isinstance<py::int_>(h)) {
        seq.add_rest(h.cast<double>());
      } else {
        try {
          seq.add_move(h.cast<AnyTrajectory>());
        } catch (const py::cast_error&) {
          throw py::type_error("trajectory list item " + std::to_string(i) +
                               " is neither a Trajectory (move) nor a number (rest duration [s])");
        }
      }
      ++i;
    }
    return AnyTrajectory(std::move(seq));
  }
  return obj.cast<AnyTrajectory>();
}

std::string repr_log(const SimLog& l) {
  std::ostringstream o;
  o.precision(4);
  o << "SimLog(ticks=" << l.ticks << ", status=" << to_string(l.status) << ", faults=0x" << std::hex << l.final_faults
    << std::dec << ", mae_deg=(" << l.metrics.mae_deg(0) << ", " << l.metrics.mae_deg(1) << "), copper_loss=("
    << l.metrics.copper_loss(0) << ", " << l.metrics.copper_loss(1) << ") J)";
  return o.str();
}


constexpr auto kFaultInjectionFields = std::make_tuple(
    &FaultInjection::encoder_dropout_time, &FaultInjection::encoder_dropout_axis,
    &FaultInjection::encoder_dropout_mode, &FaultInjection::nonfinite_current_time,
    &FaultInjection::nonfinite_current_axis, &FaultInjection::external_torque_time,
    &FaultInjection::external_torque);

constexpr auto kMetricsFields = std::make_tuple(
    &SimMetrics::mae_deg, &SimMetrics::max_error_deg, &SimMetrics::mae_link_deg, &SimMetrics::copper_loss,
    &SimMetrics::rms_current, &SimMetrics::peak_current, &SimMetrics::peak_voltage, &SimMetrics::settling_time,
    &SimMetrics::final_error_deg, &SimMetrics::trajectory_duration, &SimMetrics::wall_time,
    &SimMetrics::real_time_factor, &SimMetrics::payload_mass);

constexpr auto kPlantStatsFields = std::make_tuple(&PlantStats::steps, &PlantStats::rhs_evals, &PlantStats::jac_evals,
                                                   &PlantStats::ticks, &PlantStats::failures);

// The per-tick series of a log, as (n, 2) arrays in the state (compact, fast to pickle).
constexpr std::vector<JointVec<>> SimLog::* kLogSeries[] = {
    &SimLog::q_ref,   &SimLog::v_ref,       &SimLog::q,          &SimLog::q_link,
    &SimLog::following_error, &SimLog::velocity, &SimLog::velocity_estimate, &SimLog::current,
    &SimLog::current_ref, &SimLog::current_ff, &SimLog::voltage, &SimLog::position_reference};
constexpr std::size_t kLogSeriesCount = sizeof(kLogSeries) / sizeof(kLogSeries[0]);

std::vector<JointVec<>> unrows(const Array& a, const char* what) {
  if (a.ndim() != 2 || a.shape(1) != 2) throw py::value_error(std::string("cannot unpickle SimLog: ") + what + " is not (n, 2)");
  std::vector<JointVec<>> v(static_cast<std::size_t>(a.shape(0)));
  for (std::size_t k = 0; k < v.size(); ++k) v[k] = JointVec<>(a.data()[2 * k], a.data()[2 * k + 1]);
  return v;
}

py::tuple log_state(const SimLog& l) {
  py::tuple series(kLogSeriesCount);
  for (std::size_t i = 0; i < kLogSeriesCount; ++i) series[i] = rows(l.*kLogSeries[i]);
  return py::make_tuple(kPickleVersion, vec(l.t), series, vec(l.posture), l.faults, state_of(l.metrics, kMetricsFields),
                        l.status, l.final_faults, l.first_fault_time, state_of(l.plant_stats, kPlantStatsFields), l.ticks);
}

SimLog log_from_state(const py::tuple& t) {
  check_state(t, 10, "SimLog");
  SimLog l;
  l.t = t[1].cast<std::vector<double>>();
  const auto series = t[2].cast<py::tuple>();
  if (series.size() != kLogSeriesCount) throw py::value_error("cannot unpickle SimLog: wrong number of series");
  for (std::size_t i = 0; i < kLogSeriesCount; ++i) l.*kLogSeries[i] = unrows(series[i].cast<Array>(), "a series");
  l.posture = t[3].cast<std::vector<double>>();
  l.faults = t[4].cast<std::vector<std::uint32_t>>();
  l.metrics = from_state<SimMetrics>(t[5].cast<py::tuple>(), kMetricsFields, "SimLog.metrics");
  l.status = t[6].cast<SimStatus>();
  l.final_faults = t[7].cast<std::uint32_t>();
  l.first_fault_time = t[8].cast<double>();
  l.plant_stats = from_state<PlantStats>(t[9].cast<py::tuple>(), kPlantStatsFields, "SimLog.plant_stats");
  l.ticks = t[10].cast<long>();
  return l;
}

//! The same callable returning only the tuned servo (tune_filters beside tune_filters_detailed).
template <class... A>
std::function<ServoConfig(A...)> servo_of(std::function<TunedFilters(A...)> f) {
  return [f](A... a) { return f(std::forward<A>(a)...).servo; };
}

}  // namespace

void define_sim(py::module_& m) {
  py::enum_<SimStatus>(m, "SimStatus", "Outcome of a simulation (SUNDIALS flags mapped to names).")
      .value("Ok", SimStatus::Ok)
      .value("TooMuchWork", SimStatus::TooMuchWork)
      .value("TooMuchAccuracy", SimStatus::TooMuchAccuracy)
      .value("ErrorTestFailure", SimStatus::ErrorTestFailure)
      .value("ConvergenceFailure", SimStatus::ConvergenceFailure)
      .value("RhsFailure", SimStatus::RhsFailure)
      .value("NonFiniteInput", SimStatus::NonFiniteInput)
      .value("SolverError", SimStatus::SolverError);
  py::enum_<Integrator>(m, "Integrator",
                        "ODE integrator of the plant: SUNDIALS 6.4 (adaptive references), fixed-step RK4, or Auto "
                        "(FixedRk4 when the plant is non-stiff at the tick, else ArkodeDirk; the default).")
      .value("ArkodeDirk", Integrator::ArkodeDirk)
      .value("ArkodeErk", Integrator::ArkodeErk)
      .value("CvodeBdf", Integrator::CvodeBdf)
      .value("FixedRk4", Integrator::FixedRk4)
      .value("ArkodeRk4Fixed", Integrator::ArkodeRk4Fixed)
      .value("Auto", Integrator::Auto);
  py::enum_<EncoderDropout>(m, "EncoderDropout", "How an injected encoder dropout looks to the servo.")
      .value("Flagged", EncoderDropout::Flagged)
      .value("Zero", EncoderDropout::Zero)
      .value("Stuck", EncoderDropout::Stuck);

  py::class_<JointCompliance>(m, "JointCompliance", "Compliance of one joint (Fig. 6), link side.")
      .def(py::init<>())
      .def_readwrite("compliant", &JointCompliance::compliant, "False: rigid joint")
      .def(described_pickle<JointCompliance>());
  py::class_<BaseFlexibility>(m, "BaseFlexibility", "Flexible mounting under the shoulder motor.")
      .def(py::init<>())
      .def(described_pickle<BaseFlexibility>());

  py::class_<PlantConfig>(m, "PlantConfig", R"doc(Configuration of the simulated plant (docs/sim.md).

PlantConfig.paper_default(robot): compliant joints + flexible base with modes 20 / 74 / 272 Hz at
θ2 = 47° (Fig. 13, documented assumptions). PlantConfig.rigid(): the core model plus electrics.
`joints` returns live references: plant.joints[0].stiffness = 1e4 changes the configuration.)doc")
      .def(py::init<>())
      .def_static("paper_default", [](const Robot& r) { return PlantConfig::paper_default(r.model()); }, py::arg("robot"))
      .def_static("rigid", &PlantConfig::rigid)
      .def_property_readonly(
          "joints",
          [](py::object self) {
            auto& c = self.cast<PlantConfig&>();
            py::list l;
            for (auto& j : c.joints) l.append(py::cast(&j, py::return_value_policy::reference_internal, self));
            return l;
          },
          "[JointCompliance, JointCompliance] (live references)")
      .def_readwrite("base", &PlantConfig::base)
      .def_readwrite("current_offset", &PlantConfig::current_offset, "[A], (2,)")
      .def("validate", [](const PlantConfig& c) { c.validate<true>(); }, "Raises ConfigError naming the bad field.")
      .def(described_pickle<PlantConfig>())
      .def_static(
          "load", [](const std::string& path, const PlantConfig& base) { return load_plant_config(path, base); },
          py::arg("path"), py::arg("base") = PlantConfig{},
          "Reads a plant file (TOML, docs/config.md) onto `base` (usually PlantConfig.paper_default(robot)): keys "
          "not in the file keep base's value. Raises ConfigFileError naming the file and the key (unknown keys, "
          "wrong types); value ranges are checked by validate() / when the plant is built.")
      .def_static(
          "from_toml",
          [](const std::string& text, const PlantConfig& base, const std::string& source) {
            return parse_plant_toml(text, source, base);
          },
          py::arg("text"), py::arg("base") = PlantConfig{}, py::arg("source") = "<string>",
          "Like load() for TOML text; `source` names it in messages.")
      .def("to_toml", [](const PlantConfig& c, const std::string& header) { return plant_to_toml(c, header); },
           py::arg("header") = "",
           "Every field as TOML text (keys sorted, units in comments), `header` lines first as comments; "
           "PlantConfig.from_toml of it gives this configuration back exactly.")
      .def("save",
           [](const PlantConfig& c, const std::string& path, const std::string& header) {
             save_plant_config(c, path, header);
           },
           py::arg("path"), py::arg("header") = "", "Writes to_toml(header) to `path` atomically (temporary + rename).")
      .def("__repr__", [](const PlantConfig& c) {
        std::ostringstream o;
        o << "PlantConfig(K_S=(" << c.joints[0].stiffness << ", " << c.joints[1].stiffness << ") N·m/rad, base="
          << (c.base.enabled ? "on" : "off") << ", payload_mass_scale=" << c.payload_mass_scale << ")";
        return o.str();
      });

  // Fields of the lists (plant_fields.hpp) not bound above: a new field needs no binding line.
  bind_missing_fields<JointCompliance>(m);
  bind_missing_fields<BaseFlexibility>(m);
  bind_missing_fields<PlantConfig>(m);

  m.def(
      "plant_integrator",
      [](const Robot& r, const PlantConfig& p, double dt) {
        Plant plant(r.model(), p);
        return py::make_tuple(plant.integrator_for(dt), plant.spectral_radius());
      },
      py::arg("robot"), py::arg("plant"), py::arg("dt") = 5e-5,
      "(integrator used for a tick of dt [s] (Auto resolved), spectral radius of the plant [1/s]).");
  m.def(
      "plant_modes",
      [](const Robot& r, const PlantConfig& p, double theta2) {
        Plant plant(r.model(), p);
        const auto lin = plant.linearize(JointVec<>(0.0, theta2));
        return Eigen::VectorXd(lin.mode_frequencies);
      },
      py::arg("robot"), py::arg("plant"), py::arg("theta2"),
      "Undamped flexible-mode frequencies [Hz] of the plant at elbow angle theta2 [rad].");

  py::class_<FaultInjection>(m, "FaultInjection", "Faults injected into the loop (times [s], inf = never).")
      .def(py::init<>())
      .def_readwrite("encoder_dropout_time", &FaultInjection::encoder_dropout_time)
      .def_readwrite("encoder_dropout_axis", &FaultInjection::encoder_dropout_axis)
      .def_readwrite("encoder_dropout_mode", &FaultInjection::encoder_dropout_mode)
      .def_readwrite("nonfinite_current_time", &FaultInjection::nonfinite_current_time)
      .def_readwrite("nonfinite_current_axis", &FaultInjection::nonfinite_current_axis)
      .def_readwrite("external_torque_time", &FaultInjection::external_torque_time)
      .def_readwrite("external_torque", &FaultInjection::external_torque, "[N·m] on the links, (2,)")
      .def(struct_pickle<FaultInjection>(kFaultInjectionFields, "FaultInjection"));
  py::class_<SimOptions>(m, "SimOptions", "Options of simulate().")
      .def(py::init<>())
      .def_readwrite("settle_time", &SimOptions::settle_time, "simulated after the trajectory [s]")
      .def_readwrite("settle_band_deg", &SimOptions::settle_band_deg, "[deg]")
      .def_readwrite("bus_voltage", &SimOptions::bus_voltage, "[V]")
      .def_readwrite("log_every", &SimOptions::log_every)
      .def_readwrite("faults", &SimOptions::faults)
      .def(struct_pickle<SimOptions>(std::make_tuple(&SimOptions::settle_time, &SimOptions::settle_band_deg,
                                                     &SimOptions::bus_voltage, &SimOptions::log_every,
                                                     &SimOptions::faults),
                                     "SimOptions"));

  py::class_<SimLog>(m, "SimLog", "Closed-loop log (arrays (n,) or (n, 2), SI units) and metrics.")
      .def_property_readonly("t", [](const SimLog& l) { return vec(l.t); }, "[s]")
      .def_property_readonly("q_ref", [](const SimLog& l) { return rows(l.q_ref); }, "[rad]")
      .def_property_readonly("v_ref", [](const SimLog& l) { return rows(l.v_ref); }, "[rad/s]")
      .def_property_readonly("q", [](const SimLog& l) { return rows(l.q); }, "true motor-side angle [rad]")
      .def_property_readonly("q_link", [](const SimLog& l) { return rows(l.q_link); }, "load-side angle [rad]")
      .def_property_readonly("following_error", [](const SimLog& l) { return rows(l.following_error); },
                             "position_reference - q [rad]")
      .def_property_readonly("position_reference", [](const SimLog& l) { return rows(l.position_reference); },
                             "what the position loop tracked: q_ref, or q_ref + deflection with DffModel.Elastic [rad]")
      .def_property_readonly("velocity", [](const SimLog& l) { return rows(l.velocity); }, "motor side [rad/s]")
      .def_property_readonly("v", [](const SimLog& l) { return rows(l.velocity); }, "alias of velocity [rad/s]")
      .def_property_readonly("velocity_estimate", [](const SimLog& l) { return rows(l.velocity_estimate); }, "[rad/s]")
      .def_property_readonly("current", [](const SimLog& l) { return rows(l.current); }, "[A]")
      .def_property_readonly("current_ref", [](const SimLog& l) { return rows(l.current_ref); }, "[A]")
      .def_property_readonly("current_ff", [](const SimLog& l) { return rows(l.current_ff); }, "DFF, eq. (25) [A]")
      .def_property_readonly("voltage", [](const SimLog& l) { return rows(l.voltage); }, "[V]")
      .def_property_readonly("posture", [](const SimLog& l) { return vec(l.posture); }, "θ2 of the schedules [rad]")
      .def_property_readonly(
          "fault_history",
          [](const SimLog& l) {
            py::array_t<std::uint32_t> a({static_cast<py::ssize_t>(l.faults.size())});
            std::copy(l.faults.begin(), l.faults.end(), a.mutable_data());
            return a;
          },
          "servo fault bits per logged tick")
      .def_property_readonly("faults", [](const SimLog& l) { return l.final_faults; }, "latched fault bits at the end")
      .def_property_readonly("fault_names", [](const SimLog& l) { return fault_names(l.final_faults); })
      .def_property_readonly("first_fault_time", [](const SimLog& l) { return l.first_fault_time; }, "[s], nan if none")
      .def_property_readonly("status", [](const SimLog& l) { return l.status; })
      .def_property_readonly("ticks", [](const SimLog& l) { return l.ticks; })
      .def_property_readonly("mae_deg", [](const SimLog& l) { return l.metrics.mae_deg; }, "(2,) [deg]")
      .def_property_readonly("max_error_deg", [](const SimLog& l) { return l.metrics.max_error_deg; }, "(2,) [deg]")
      .def_property_readonly("mae_link_deg", [](const SimLog& l) { return l.metrics.mae_link_deg; }, "(2,) [deg]")
      .def_property_readonly("copper_loss", [](const SimLog& l) { return l.metrics.copper_loss; }, "(2,) [J]")
      .def_property_readonly("rms_current", [](const SimLog& l) { return l.metrics.rms_current; }, "(2,) [A]")
      .def_property_readonly("peak_current", [](const SimLog& l) { return l.metrics.peak_current; }, "(2,) [A]")
      .def_property_readonly("peak_voltage", [](const SimLog& l) { return l.metrics.peak_voltage; }, "(2,) [V]")
      .def_property_readonly("settling_time", [](const SimLog& l) { return l.metrics.settling_time; }, "(2,) [s]")
      .def_property_readonly("final_error_deg", [](const SimLog& l) { return l.metrics.final_error_deg; }, "(2,) [deg]")
      .def_property_readonly("payload_mass", [](const SimLog& l) { return l.metrics.payload_mass; },
                             "the servo's payload mass at the end [kg]: the online estimate with "
                             "ServoConfig.payload_estimation, else the model's")
      .def_property_readonly("real_time_factor", [](const SimLog& l) { return l.metrics.real_time_factor; })
      .def_property_readonly("wall_time", [](const SimLog& l) { return l.metrics.wall_time; }, "[s]")
      .def_property_readonly("plant_steps", [](const SimLog& l) { return l.plant_stats.steps; })
      .def(py::pickle(&log_state, &log_from_state))
      .def("__repr__", &repr_log);

  m.def(
      "simulate",
      [](const Robot& r, const py::object& traj, std::optional<ServoConfig> servo, std::optional<PlantConfig> plant,
         std::optional<SimOptions> options, std::optional<double> settle_time) {
        const AnyTrajectory task = as_task(traj);
        const ServoConfig s = servo ? *servo : ServoConfig::paper_default(r.model());
        const PlantConfig p = plant ? *plant : PlantConfig::paper_default(r.model());
        SimOptions o = options ? *options : SimOptions{};
        if (settle_time) o.settle_time = *settle_time;
        return run_cancellable([&](const CancelHook& hook) {
          o.cancel = hook;  // Ctrl-C -> KeyboardInterrupt within ~20 ms (py_cancel.hpp)
          return simulate(r.model(), task, s, p, o);
        });
      },
      py::arg("robot"), py::arg("trajectory"), py::arg("servo") = py::none(), py::arg("plant") = py::none(),
      py::arg("options") = py::none(), py::arg("settle_time") = py::none(),
      R"doc(Closed-loop simulation: the servo (default ServoConfig.paper_default) on the plant (default
PlantConfig.paper_default) along `trajectory` — a Trajectory, or a list of moves (Trajectory) and
rests (float [s]) — for its duration plus settle_time [s] (default 0.2). Returns a SimLog.)doc");

  m.def("square_task_corners", []() {
    const auto c = square_task_corners();
    Eigen::Matrix<double, 4, 2, Eigen::RowMajor> a;
    for (int k = 0; k < 4; ++k) a.row(k) = c[static_cast<std::size_t>(k)].transpose();
    return a;
  }, "Corners A, B, C, D [m] of the 200 mm square of Fig. 15, (4, 2).");
  m.def(
      "square_task_joint_targets",
      [](const Robot& r, int elbow) {
        const auto q = square_task_joint_targets(r.model(), elbow);
        Eigen::Matrix<double, 4, 2, Eigen::RowMajor> a;
        for (int k = 0; k < 4; ++k) a.row(k) = q[static_cast<std::size_t>(k)].transpose();
        return a;
      },
      py::arg("robot"), py::arg("elbow") = 1, "Joint angles [rad] of the corners, (4, 2).");
  m.def(
      "square_task",
      [](const Robot& r, double tm, double rest, double alpha, double beta) { return square_task(r.model(), tm, rest, alpha, beta); },
      py::arg("robot"), py::arg("tm"), py::arg("rest") = 0.1, py::arg("alpha") = 0.2, py::arg("beta") = 0.2,
      "Square task A->B->C->D->A of S-curve moves of tm [s], each followed by `rest` [s] (Table 5).");
  m.def(
      "square_task_from_moves",
      [](const std::vector<AnyTrajectory>& moves, double rest) { return square_task(moves, rest); }, py::arg("moves"),
      py::arg("rest") = 0.1, "Square task from four given moves (e.g. planned ones) with rests.");

  py::class_<FrequencyResponse>(m, "FrequencyResponse", "Bode data of one axis at one posture (docs/sim.md).")
      .def_property_readonly("f", [](const FrequencyResponse& r) { return vec(r.frequency); }, "[Hz]")
      .def_property_readonly("frequencies", [](const FrequencyResponse& r) { return vec(r.frequency); }, "[Hz]")
      .def_property_readonly("open_loop", [](const FrequencyResponse& r) { return cvec(r.open_loop); }, "L(jω), complex")
      .def_property_readonly("closed_loop", [](const FrequencyResponse& r) { return cvec(r.closed_loop); }, "q/q_ref")
      .def_property_readonly("plant", [](const FrequencyResponse& r) { return cvec(r.plant); }, "velocity / current ref")
      .def_property_readonly("filters", [](const FrequencyResponse& r) { return cvec(r.filters); }, "F(z) of the axis")
      .def_property_readonly("open_loop_db", [](const FrequencyResponse& r) { return db(r.open_loop); })
      .def_property_readonly("open_loop_phase_deg", [](const FrequencyResponse& r) { return vec(r.open_loop_phase_deg); },
                             "angle L unwrapped from f_min on the branch (-270, 90] deg there: the margins' phase [deg]")
      .def_property_readonly("closed_loop_db", [](const FrequencyResponse& r) { return db(r.closed_loop); })
      .def_property_readonly("closed_loop_phase_deg", [](const FrequencyResponse& r) { return phase_deg(r.closed_loop); })
      .def_readonly("crossover_hz", &FrequencyResponse::crossover_frequency,
                    "the 0 dB crossing where the phase margin is smallest [Hz] (NaN if none)")
      .def_readonly("crossover_phase_deg", &FrequencyResponse::crossover_phase_deg,
                    "open_loop_phase_deg at crossover_hz [deg] (NaN if none)")
      .def_property_readonly("crossings_hz", [](const FrequencyResponse& r) { return vec(r.crossings); },
                             "every 0 dB crossing of |L| [Hz]")
      .def_property_readonly("crossing_phase_margins_deg",
                             [](const FrequencyResponse& r) { return vec(r.crossing_phase_margins_deg); },
                             "phase margin at each of crossings_hz [deg]")
      .def_readonly("phase_margin_deg", &FrequencyResponse::phase_margin_deg)
      .def_readonly("gain_margin_db", &FrequencyResponse::gain_margin_db,
                    "[dB]; negative for an unstable loop (the gain reduction to the nearest -180 deg crossing)")
      .def_readonly("peak_sensitivity_db", &FrequencyResponse::peak_sensitivity_db, "[dB]; NaN for an unstable loop")
      .def_readonly("mode_frequencies", &FrequencyResponse::mode_frequencies, "[Hz]")
      .def_readonly("theta2", &FrequencyResponse::theta2)
      .def_readonly("axis", &FrequencyResponse::axis)
      .def_property_readonly(
          "peaks",
          [](const FrequencyResponse& r) {
            py::list l;
            for (const auto& p : r.peaks) l.append(py::make_tuple(p.frequency, p.magnitude_db, p.prominence_db));
            return l;
          },
          "[(f [Hz], |L| [dB], prominence [dB]), ...]");

  m.def(
      "frequency_response",
      [](const Robot& r, const ServoConfig& s, const PlantConfig& p, double theta2, int axis,
         std::optional<std::vector<double>> frequencies, int points, double f_min, double f_max) {
        FrequencyResponseOptions o;
        if (frequencies) o.frequencies = *frequencies;
        o.points = points;
        o.f_min = f_min;
        o.f_max = f_max;
        const ServoConfig servo = s;  // copies: the work runs without the GIL
        const PlantConfig plant = p;
        return run_cancellable([&](const CancelHook& hook) {
          o.cancel = hook;
          return frequency_response(r.model(), servo, plant, theta2, axis, o);
        });
      },
      py::arg("robot"), py::arg("servo"), py::arg("plant"), py::arg("theta2"), py::arg("axis") = 0,
      py::arg("frequencies") = py::none(), py::arg("points") = 1200, py::arg("f_min") = 1.0, py::arg("f_max") = 0.0,
      "Open-loop (velocity loop), closed-loop and plant response of `axis` at elbow angle theta2 [rad].");

  py::class_<ClosedLoopMode>(m, "ClosedLoopMode",
                             "A closed-loop mode: eigenvalue z of the sampled-data loop, s = ln(z) / T.")
      .def_readonly("eigenvalue", &ClosedLoopMode::eigenvalue, "z [-]")
      .def_readonly("frequency", &ClosedLoopMode::frequency, "natural frequency |s| / 2pi [Hz]")
      .def_readonly("damping_ratio", &ClosedLoopMode::damping_ratio, "zeta = -Re(s) / |s| [-]")
      .def_readonly("damped_frequency", &ClosedLoopMode::damped_frequency, "|Im s| / 2pi [Hz]")
      .def("__repr__", [](const ClosedLoopMode& c) {
        return "ClosedLoopMode(frequency=" + std::to_string(c.frequency) + ", damping_ratio=" +
               std::to_string(c.damping_ratio) + ")";
      });
  py::class_<StabilityResult>(m, "StabilityResult", "Sampled-data closed-loop stability.")
      .def_readonly("spectral_radius", &StabilityResult::spectral_radius)
      .def_readonly("stable", &StabilityResult::stable)
      .def_readonly("dominant_frequency", &StabilityResult::dominant_frequency, "[Hz]")
      .def_readonly("modes", &StabilityResult::modes,
                    "oscillatory modes (one per conjugate pair, negative real z too), by damped frequency")
      .def_readonly("slowest_mode_frequency", &StabilityResult::slowest_mode_frequency,
                    "natural frequency of the oscillatory mode of lowest damped frequency [Hz] (NaN: none)")
      .def_readonly("slowest_mode_damping_ratio", &StabilityResult::slowest_mode_damping_ratio,
                    "its damping ratio [-] (NaN: none)")
      .def_readonly("least_damped_mode_frequency", &StabilityResult::least_damped_mode_frequency,
                    "natural frequency of the oscillatory mode of smallest damping ratio [Hz] (NaN: none)")
      .def_readonly("least_damped_mode_damping_ratio", &StabilityResult::least_damped_mode_damping_ratio,
                    "its damping ratio [-] (NaN: none)")
      .def("__repr__", [](const StabilityResult& s) {
        return "StabilityResult(spectral_radius=" + std::to_string(s.spectral_radius) + ", stable=" +
               (s.stable ? "True" : "False") + ")";
      });
  m.def(
      "closed_loop_stability",
      [](const Robot& r, const ServoConfig& s, const PlantConfig& p, double theta2) {
        const ServoConfig servo = s;
        const PlantConfig plant = p;
        return run_cancellable(
            [&](const CancelHook& hook) { return closed_loop_stability(r.model(), servo, plant, theta2, hook); });
      },
      py::arg("robot"), py::arg("servo"), py::arg("plant"), py::arg("theta2"),
      "Spectral radius of the linearized sampled-data loop (both axes closed) at theta2 [rad].");

  m.def(
      "sampled_loop_matrices",
      [](const Robot& r, const ServoConfig& s, const PlantConfig& p, double theta2) {
        const SampledLoopMatrices l = sampled_loop_matrices(r.model(), s, p, theta2);
        py::dict d;
        d["period"] = l.period;
        d["phi"] = Eigen::MatrixXd(l.phi);
        d["current_injection"] = Eigen::MatrixXd(l.current_injection);
        d["plant_a"] = Eigen::MatrixXd(l.plant_a);
        d["plant_b"] = Eigen::MatrixXd(l.plant_b);
        d["plant_ad"] = Eigen::MatrixXd(l.plant_ad);
        d["plant_bd"] = Eigen::MatrixXd(l.plant_bd);
        d["plant_c"] = Eigen::MatrixXd(l.plant_c);
        d["controller_states"] = l.controller_states;
        return d;
      },
      py::arg("robot"), py::arg("servo"), py::arg("plant"), py::arg("theta2"),
      "closed_loop_stability's sampled-data loop at theta2 [rad] as matrices (dict): period T [s]; phi, the "
      "transition matrix over one tick of z = [plant (12), controller states, inverter delay line]; "
      "current_injection (n, 2), the response to a current-reference correction [A] added after the filters; "
      "plant_a, plant_b (continuous), plant_ad, plant_bd (ZOH over T), plant_c (currents, encoder angles).");

  py::class_<TunedFilters>(m, "TunedFilters", "Result of tune_filters_detailed(): the servo and what the tuner found.")
      .def_readonly("servo", &TunedFilters::servo, "the base servo with the new filter banks")
      .def_property_readonly("theta2_grid", [](const TunedFilters& t) { return vec(t.theta2_grid); }, "[rad]")
      .def_property_readonly(
          "peak_frequencies",
          [](const TunedFilters& t) {
            // (axis, posture, slot) -> numpy array [Hz], NaN where no peak was found
            const std::size_t ng = t.theta2_grid.size();
            const std::size_t nf = ng && !t.peak_frequencies.empty() ? t.peak_frequencies[0][0].size() : 0;
            py::array_t<double> a({static_cast<py::ssize_t>(kNumJoints), static_cast<py::ssize_t>(ng), static_cast<py::ssize_t>(nf)});
            auto w = a.mutable_unchecked<3>();
            for (std::size_t i = 0; i < t.peak_frequencies.size(); ++i)
              for (std::size_t g = 0; g < ng; ++g)
                for (std::size_t k = 0; k < nf; ++k) w(static_cast<py::ssize_t>(i), static_cast<py::ssize_t>(g), static_cast<py::ssize_t>(k)) = t.peak_frequencies[i][g][k];
            return a;
          },
          "peaks found (axis, posture, slot) [Hz], NaN where none")
      .def_property_readonly("worst_phase_margin_deg", [](const TunedFilters& t) { return vec(std::vector<double>(t.worst_phase_margin_deg.begin(), t.worst_phase_margin_deg.end())); }, "per axis, over the grid [deg]")
      .def_property_readonly("worst_peak_sensitivity_db", [](const TunedFilters& t) { return vec(std::vector<double>(t.worst_peak_sensitivity_db.begin(), t.worst_peak_sensitivity_db.end())); }, "per axis, over the grid [dB]")
      .def_readonly("max_spectral_radius", &TunedFilters::max_spectral_radius, "of the sampled-data loop over the grid [-] (NaN if k != 1)")
      .def_readonly("stable", &TunedFilters::stable, "stable at every grid posture");

  const auto make_options = [](std::optional<std::vector<double>> grid, int max_filters, double depth_db, double min_width,
                               double min_prominence_db, double min_frequency, bool keep_low_pass, bool optimize_shape,
                               int passes, int evaluation_points, bool compensate_antiresonance,
                               double antiresonance_damping, std::optional<std::vector<double>> pole_ratio,
                               std::optional<std::vector<double>> pole_damping,
                               std::optional<std::vector<double>> zero_damping) {
    TuneFiltersOptions o;
    if (pole_ratio) o.candidate_pole_ratio = *pole_ratio;
    if (pole_damping) o.candidate_pole_damping = *pole_damping;
    if (zero_damping) o.candidate_zero_damping = *zero_damping;
    if (grid) o.theta2_grid = *grid;
    o.max_filters = max_filters;
    o.depth_db = depth_db;
    o.min_width = min_width;
    o.min_prominence_db = min_prominence_db;
    o.min_frequency = min_frequency;
    o.keep_low_pass = keep_low_pass;
    o.optimize_shape = optimize_shape;
    o.passes = passes;
    o.evaluation_points = evaluation_points;
    o.compensate_antiresonance = compensate_antiresonance;
    o.antiresonance_damping = antiresonance_damping;
    return o;
  };
  const char* tune_doc = R"doc(Places Bi-Quads (eq. 24) at the resonance peaks of each axis over a grid of postures theta2_grid
[rad] (default: 9 over the elbow range) and builds their θ2 schedules (PCHIP). optimize_shape
(default): ωz follows each resonance and the shape (ωp/ωz, ξz, ξp; notch, gain-lowering Bi-Quad or
none) minimizes the worst-case peak sensitivity of both axes over the grid among candidates that keep
the sampled-data loop stable; otherwise notches (or, with compensate_antiresonance, two-mass
compensating Bi-Quads) from the peak widths. candidate_* (None: the C++ defaults) are the shape search's
ωp/ωz ratios, pole and zero damping ratios. See docs/sim.md.)doc";
  // pybind11 keeps the doc pointer: the strings must outlive the module.
  static const std::string tune_doc_servo =
      std::string(tune_doc) + "\nReturns the servo configuration; tune_filters_detailed() also returns the margins.";
  static const std::string tune_doc_detailed =
      std::string(tune_doc) + "\nReturns a TunedFilters (servo, peaks found, worst margins over the grid).";
  // One implementation behind both names; the keyword defaults are the C++ struct's (one place).
  const std::function tune = [make_options](const Robot& r, const ServoConfig& base, const PlantConfig& p,
                                            std::optional<std::vector<double>> grid, int max_filters, double depth_db,
                                            double min_width, double min_prominence_db, double min_frequency,
                                            bool keep_low_pass, bool optimize_shape, int passes, int evaluation_points,
                                            bool compensate_antiresonance, double antiresonance_damping,
                                            std::optional<std::vector<double>> pole_ratio,
                                            std::optional<std::vector<double>> pole_damping,
                                            std::optional<std::vector<double>> zero_damping) -> TunedFilters {
    TuneFiltersOptions o = make_options(grid, max_filters, depth_db, min_width, min_prominence_db, min_frequency,
                                        keep_low_pass, optimize_shape, passes, evaluation_points,
                                        compensate_antiresonance, antiresonance_damping, pole_ratio, pole_damping,
                                        zero_damping);
    const ServoConfig servo = base;
    const PlantConfig plant = p;
    return run_cancellable([&](const CancelHook& hook) {
      o.cancel = hook;
      return tune_filters(r.model(), servo, plant, o);
    });
  };
  const TuneFiltersOptions d;
  const auto def_tune = [&m, &d](const char* name, auto fn, const std::string& doc) {
    m.def(name, fn, py::arg("robot"), py::arg("servo"), py::arg("plant"), py::arg("theta2_grid") = py::none(),
          py::arg("max_filters") = d.max_filters, py::arg("depth_db") = d.depth_db, py::arg("min_width") = d.min_width,
          py::arg("min_prominence_db") = d.min_prominence_db, py::arg("min_frequency") = d.min_frequency,
          py::arg("keep_low_pass") = d.keep_low_pass, py::arg("optimize_shape") = d.optimize_shape,
          py::arg("passes") = d.passes, py::arg("evaluation_points") = d.evaluation_points,
          py::arg("compensate_antiresonance") = d.compensate_antiresonance,
          py::arg("antiresonance_damping") = d.antiresonance_damping, py::arg("candidate_pole_ratio") = py::none(),
          py::arg("candidate_pole_damping") = py::none(), py::arg("candidate_zero_damping") = py::none(),
          doc.c_str());
  };
  def_tune("tune_filters", servo_of(tune), tune_doc_servo);
  def_tune("tune_filters_detailed", tune, tune_doc_detailed);
}

}  // namespace ddscara::python
