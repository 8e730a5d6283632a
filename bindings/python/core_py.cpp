// Bindings of the header-only core: robot parameters, model, kinematics, dynamics, S-curve,
// trajectories and copper loss.
#include "pickle_py.hpp"
#include "py_common.hpp"

#include <ddscara/ddscara.hpp>
#include <ddscara/io/config_file_error.hpp>
#include <ddscara/io/robot_file.hpp>

#include <pybind11/eigen.h>
#include <pybind11/stl.h>

#include <array>
#include <cmath>
#include <optional>
#include <sstream>

namespace ddscara::python {
namespace {

using Pair = std::array<double, 2>;

std::string repr_pair(const Pair& p) {
  std::ostringstream o;
  o.precision(6);
  o << "(" << p[0] << ", " << p[1] << ")";
  return o.str();
}

//! Vectorized sample(): t scalar -> three (2,) arrays; t array (n,) -> three (n, 2) arrays.
template <typename Tr>
py::tuple sample_py(const Tr& tr, const py::object& t_obj) {
  const auto finite_time = [](double t) {
    if (!std::isfinite(t)) {
      std::ostringstream m;
      m << "t = " << t << " is invalid: must be a finite time [s]";
      throw py::value_error(m.str());
    }
    return t;
  };
  if (py::isinstance<py::float_>(t_obj) || py::isinstance<py::int_>(t_obj)) {
    const TrajectorySample s = tr.sample(finite_time(t_obj.cast<double>()));
    return py::make_tuple(Array(py::cast(s.q)), Array(py::cast(s.v)), Array(py::cast(s.a)));
  }
  const Array t = t_obj.cast<Array>();
  if (t.ndim() > 1) throw py::value_error("t must be a scalar or a 1-D array of times [s]");
  const py::ssize_t n = t.ndim() == 0 ? 1 : t.shape(0);
  for (py::ssize_t i = 0; i < n; ++i) finite_time(t.data()[i]);
  Array q({n, py::ssize_t{2}}), v({n, py::ssize_t{2}}), a({n, py::ssize_t{2}});
  for (py::ssize_t i = 0; i < n; ++i) {
    const TrajectorySample s = tr.sample(t.data()[i]);
    for (int k = 0; k < 2; ++k) {
      q.mutable_data()[2 * i + k] = s.q(k);
      v.mutable_data()[2 * i + k] = s.v(k);
      a.mutable_data()[2 * i + k] = s.a(k);
    }
  }
  return py::make_tuple(q, v, a);
}

JointVec<> as_joint(const Pair& p) { return JointVec<>(p[0], p[1]); }

//! A (2,) argument from any array-like, with an error naming the argument and the expected shape
//! (pybind's own "incompatible function arguments" lists overloads instead of saying what is wrong).
Pair pair_arg(const py::handle& obj, const char* name) {
  const Array a = Array::ensure(obj);
  if (!a) {
    PyErr_Clear();
    throw py::type_error(std::string(name) + " must be 2 numbers (a sequence or array of shape (2,)), got " +
                         std::string(py::str(py::type::of(obj).attr("__name__"))));
  }
  if (a.ndim() != 1 || a.shape(0) != 2) {
    std::string shape = "(";
    for (py::ssize_t i = 0; i < a.ndim(); ++i) shape += (i ? ", " : "") + std::to_string(a.shape(i));
    shape += a.ndim() == 1 ? ",)" : ")";
    throw py::value_error(std::string(name) + " has shape " + shape + ": expected (2,), one value per joint");
  }
  return {a.at(0), a.at(1)};
}

std::optional<Pair> optional_pair_arg(const py::object& obj, const char* name) {
  if (obj.is_none()) return std::nullopt;
  return pair_arg(obj, name);
}

//! coulomb_width of the dynamics functions: 0 (exact sign) or a positive smoothing width.
double checked_coulomb_width(double w) {
  if (!(std::isfinite(w) && w >= 0.0)) {
    std::ostringstream m;
    m << "coulomb_width = " << w << " is invalid: must be >= 0 rad/s (0 = exact sign) and finite";
    throw ConfigError(m.str());
  }
  return w;
}

}  // namespace

void define_core(py::module_& m) {
  static py::exception<ConfigError> config_error(m, "ConfigError", PyExc_ValueError);
  static py::exception<RobotFileError> file_error(m, "RobotFileError", config_error.ptr());
  static py::exception<ConfigFileError> config_file_error(m, "ConfigFileError", config_error.ptr());
  //! Long work stopped by its cancel hook (from Python, Ctrl-C raises KeyboardInterrupt instead).
  static py::exception<Cancelled> cancelled(m, "Cancelled", PyExc_RuntimeError);
  py::register_exception_translator([](std::exception_ptr p) {
    try {
      if (p) std::rethrow_exception(p);
    } catch (const RobotFileError& e) {
      py::set_error(file_error, e.what());
    } catch (const ConfigFileError& e) {
      py::set_error(config_file_error, e.what());
    } catch (const ConfigError& e) {
      py::set_error(config_error, e.what());
    } catch (const Cancelled& e) {
      py::set_error(cancelled, e.what());
    }
  });
  m.attr("NUM_JOINTS") = kNumJoints;

  py::enum_<Status>(m, "Status", "Result of a real-time call; negative values are errors.")
      .value("Ok", Status::Ok)
      .value("Saturated", Status::Saturated)
      .value("ErrorInvalidInput", Status::ErrorInvalidInput)
      .value("ErrorNonFinite", Status::ErrorNonFinite);

  py::class_<JointParams>(m, "JointParams", "One joint: its link and its motor (SI units, motor-side friction).")
      .def(py::init<>())
      .def_readwrite("link_length", &JointParams::link_length, "L [m]")
      .def_readwrite("com_distance", &JointParams::com_distance, "Lc [m]")
      .def_readwrite("link_mass", &JointParams::link_mass, "m [kg]")
      .def_readwrite("link_inertia", &JointParams::link_inertia, "I about the centre of mass [kg·m²]")
      .def_readwrite("rotor_inertia", &JointParams::rotor_inertia, "J, motor side [kg·m²]")
      .def_readwrite("ratio", &JointParams::ratio, "N >= 1 (1 = direct drive)")
      .def_readwrite("viscous", &JointParams::viscous, "Bv, motor side [N·m·s/rad]")
      .def_readwrite("coulomb", &JointParams::coulomb, "Fc, motor side [N·m]")
      .def_readwrite("torque_constant", &JointParams::torque_constant, "Kt [N·m/A]")
      .def_readwrite("resistance", &JointParams::resistance, "R, phase [Ω]")
      .def_readwrite("inductance", &JointParams::inductance, "phase inductance [H]")
      .def_readwrite("continuous_current", &JointParams::continuous_current, "[A]")
      .def_readwrite("peak_current", &JointParams::peak_current, "[A]")
      .def_readwrite("torque_limit", &JointParams::torque_limit, "motor side [N·m]")
      .def_readwrite("position_min", &JointParams::position_min, "link side [rad]")
      .def_readwrite("position_max", &JointParams::position_max, "link side [rad]")
      .def(struct_pickle<JointParams>(
          std::make_tuple(&JointParams::link_length, &JointParams::com_distance, &JointParams::link_mass,
                          &JointParams::link_inertia, &JointParams::rotor_inertia, &JointParams::ratio,
                          &JointParams::viscous, &JointParams::coulomb, &JointParams::torque_constant,
                          &JointParams::resistance, &JointParams::inductance, &JointParams::continuous_current,
                          &JointParams::peak_current, &JointParams::torque_limit, &JointParams::position_min,
                          &JointParams::position_max),
          "JointParams"))
      .def("__repr__", [](const JointParams& j) {
        std::ostringstream o;
        o << "JointParams(L=" << j.link_length << ", Lc=" << j.com_distance << ", m=" << j.link_mass
          << ", N=" << j.ratio << ", Kt=" << j.torque_constant << ", R=" << j.resistance << ")";
        return o.str();
      });

  py::class_<LumpedBody>(m, "LumpedBody", "A body folded into a link by the parallel-axis theorem.")
      .def(py::init<double, double>(), py::arg("mass") = 0.0, py::arg("inertia") = 0.0)
      .def_readwrite("mass", &LumpedBody::mass, "[kg]")
      .def_readwrite("inertia", &LumpedBody::inertia, "about its own centre of mass [kg·m²]")
      .def(struct_pickle<LumpedBody>(std::make_tuple(&LumpedBody::mass, &LumpedBody::inertia), "LumpedBody"))
      .def("__repr__", [](const LumpedBody& b) {
        return "LumpedBody(mass=" + std::to_string(b.mass) + ", inertia=" + std::to_string(b.inertia) + ")";
      });

  py::class_<RobotParams>(m, "RobotParams", "Full description of an arm (see docs/model.md).")
      .def(py::init<>())
      .def_property(
          "joints", [](const RobotParams& p) { return std::vector<JointParams>(p.joints.begin(), p.joints.end()); },
          [](RobotParams& p, const std::vector<JointParams>& j) {
            if (j.size() != 2) throw py::value_error("joints must have 2 entries");
            p.joints = {j[0], j[1]};
          },
          "The two joints (a copy; assign the list back to change it).")
      .def_readwrite("elbow_body", &RobotParams::elbow_body)
      .def_readwrite("payload", &RobotParams::payload)
      .def_readwrite("copper_loss_phase_factor", &RobotParams::copper_loss_phase_factor,
                     "k in P = k i² R: 1 = eq. (29), 3 = three-phase motor with Kt in N·m/A_rms")
      .def("validate", [](const RobotParams& p) { p.validate<true>(); }, "Raises ConfigError on a bad field.")
      .def(
          "check_plausible", [](const RobotParams& p) { check_plausible(p); },
          "Raises ConfigError for a value outside the default plausibility bounds (docs/validation.md), naming "
          "the unit it was probably written in (robot files are checked this way by default).")
      .def(struct_pickle<RobotParams>(std::make_tuple(&RobotParams::joints, &RobotParams::elbow_body,
                                                      &RobotParams::payload, &RobotParams::copper_loss_phase_factor),
                                      "RobotParams"));

  py::class_<Robot>(m, "Robot", R"doc(A validated SCARA model (Liu et al. 2024, eqs. 1-28).

State functions accept one state (shape (2,)) or many (shape (n, 2)) and answer in kind.
Angles in rad, rates in rad/s, accelerations in rad/s², torques in N·m, currents in A.)doc")
      .def(py::init<const RobotParams&>(), py::arg("params"))
      .def_static("paper_ddscara", []() { return Robot(paper_ddscara()); },
                  "The seed's direct-drive platform (Tables 3-4, N = 1); the embedded default.")
      .def_static("paper_reducer", [](double N) { return Robot(paper_reducer(N)); }, py::arg("N") = 100.0,
                  "The same arm with reducers of ratio N and small servo motors.")
      .def_static(
          "load",
          [](const std::string& path, bool allow_implausible) {
            RobotFileOptions o;
            o.allow_implausible = allow_implausible;
            return Robot(load_robot(path, o));
          },
          py::arg("path"), py::kw_only(), py::arg("allow_implausible") = false,
          "Loads a TOML robot file (raises RobotFileError naming file, key and problem: missing file, directory, "
          "empty file, bad value, or a value outside the plausibility bounds that suggests a unit slip, e.g. "
          "lengths in mm; allow_implausible=True skips that last check).")
      .def_static(
          "from_toml",
          [](const std::string& text, bool allow_implausible) {
            RobotFileOptions o;
            o.allow_implausible = allow_implausible;
            return Robot(parse_robot_toml(text, "<string>", o));
          },
          py::arg("text"), py::kw_only(), py::arg("allow_implausible") = false,
          "Parses robot TOML text like load().")
      .def_static(
          "from_params",
          [](const py::object& link_length_arg, const py::object& com_distance_arg, const py::object& link_mass_arg,
             const py::object& link_inertia_arg, const py::object& rotor_inertia_arg, const py::object& ratio_arg,
             const py::object& viscous_arg, const py::object& coulomb_arg, const py::object& torque_constant_arg,
             const py::object& resistance_arg, const py::object& torque_limit_arg) {
            const Pair link_length = pair_arg(link_length_arg, "link_length");
            const Pair com_distance = pair_arg(com_distance_arg, "com_distance");
            const Pair link_mass = pair_arg(link_mass_arg, "link_mass");
            const auto link_inertia = optional_pair_arg(link_inertia_arg, "link_inertia");
            const auto rotor_inertia = optional_pair_arg(rotor_inertia_arg, "rotor_inertia");
            const auto ratio = optional_pair_arg(ratio_arg, "ratio");
            const auto viscous = optional_pair_arg(viscous_arg, "viscous");
            const auto coulomb = optional_pair_arg(coulomb_arg, "coulomb");
            const auto torque_constant = optional_pair_arg(torque_constant_arg, "torque_constant");
            const auto resistance = optional_pair_arg(resistance_arg, "resistance");
            const auto torque_limit = optional_pair_arg(torque_limit_arg, "torque_limit");
            RobotParams p;  // no lumped bodies: raw parameters of eqs. 11-22
            for (std::size_t i = 0; i < 2; ++i) {
              JointParams& j = p.joints[i];
              j.link_length = link_length[i];
              j.com_distance = com_distance[i];
              j.link_mass = link_mass[i];
              j.link_inertia = link_inertia ? (*link_inertia)[i] : 0.0;
              j.rotor_inertia = rotor_inertia ? (*rotor_inertia)[i] : 0.0;
              j.ratio = ratio ? (*ratio)[i] : 1.0;
              j.viscous = viscous ? (*viscous)[i] : 0.0;
              j.coulomb = coulomb ? (*coulomb)[i] : 0.0;
              j.torque_constant = torque_constant ? (*torque_constant)[i] : 1.0;
              j.resistance = resistance ? (*resistance)[i] : 1.0;
              j.torque_limit = torque_limit ? (*torque_limit)[i] : 1e6;
            }
            return Robot(p);
          },
          py::kw_only(), py::arg("link_length"), py::arg("com_distance"), py::arg("link_mass"),
          py::arg("link_inertia") = py::none(), py::arg("rotor_inertia") = py::none(), py::arg("ratio") = py::none(),
          py::arg("viscous") = py::none(), py::arg("coulomb") = py::none(), py::arg("torque_constant") = py::none(),
          py::arg("resistance") = py::none(), py::arg("torque_limit") = py::none(),
          "Raw parameters of eqs. 11-22 (pairs per joint), no lumped bodies. Unset: I = J = Bv = Fc = 0, "
          "N = 1, Kt = R = 1, torque_limit = 1e6.")
      .def_property_readonly("params", [](const Robot& r) { return RobotParams(r.params()); }, "A copy of the parameters (RobotParams).")
      .def("save", [](const Robot& r, const std::string& path) { save_robot(r.params(), path); }, py::arg("path"),
           "Writes the robot as TOML, atomically.")
      .def("to_toml", [](const Robot& r) { return robot_to_toml(r.params()); })
      .def(py::pickle(
          // The robot file format carries every field at 17 significant digits (exact for doubles),
          // and loading it validates: the TOML serializer is the pickled state.
          [](const Robot& r) { return py::make_tuple(kPickleVersion, robot_to_toml(r.params())); },
          [](const py::tuple& t) {
            check_state(t, 1, "Robot");
            return Robot(parse_robot_toml(t[1].cast<std::string>(), "<pickled Robot>"));
          }))
      .def_property_readonly("inertia_coefficients",
                             [](const Robot& r) { return py::make_tuple(r.model().a(), r.model().b(), r.model().c()); },
                             "(a, b, c) with M11 = a + 2b cos θ2, M12 = c + b cos θ2, M22 = c [kg·m²].")
      .def_property_readonly("ratio", [](const Robot& r) { return JointVec<>(r.model().ratio()); })
      .def_property_readonly("torque_constant", [](const Robot& r) { return JointVec<>(r.model().torque_constant()); })
      .def_property_readonly("resistance", [](const Robot& r) { return JointVec<>(r.model().resistance()); })
      .def_property_readonly("torque_limit", [](const Robot& r) { return JointVec<>(r.model().torque_limit()); })
      .def_property_readonly("link_length", [](const Robot& r) { return JointVec<>(r.model().link_length()); })
      .def(
          "forward_kinematics",
          [](const Robot& r, const Array& q) {
            return map_states([&](py::ssize_t i) { return JointVec<>(forward_kinematics(r.model(), row(q, i))); },
                              {{"q", &q}});
          },
          py::arg("q"), "Tool point (x, y) [m] of joint angles q [rad], eqs. (6)-(7).")
      .def(
          "inverse_kinematics",
          [](const Robot& r, const Array& xy, int elbow) {
            return map_states(
                [&](py::ssize_t i) {
                  const IkSolution s = inverse_kinematics(r.model(), row(xy, i), elbow);
                  if (!s.ok) throw py::value_error(describe_ik_failure(r.model(), row(xy, i), elbow, s));
                  return s.q;
                },
                {{"xy", &xy}});
          },
          py::arg("xy"), py::arg("elbow") = 1,
          "Joint angles [rad] reaching xy [m] within the joint limits, eqs. (9)-(10); elbow=+1 gives θ2 >= 0, "
          "-1 the mirrored branch (any other value is a ValueError). Raises ValueError for a target outside the "
          "workspace (saying how far outside it is) or one whose branch needs an angle outside a joint limit "
          "(naming the joint, the angle and the limits).")
      .def(
          "reachability",
          [](const Robot& r, const py::object& xy) {
            const Reachability s = reachability(r.model(), as_joint(pair_arg(xy, "xy")));
            py::dict d;
            d["reachable"] = s.reachable;
            d["radius"] = s.radius;
            d["radius_min"] = s.radius_min;
            d["radius_max"] = s.radius_max;
            d["distance_outside"] = s.distance_outside;
            d["limiting_joint"] = s.limiting_joint;
            return d;
          },
          py::arg("xy"),
          "Where xy [m] lies relative to the workspace: reachable (by some joint angles within the limits), "
          "radius, radius_min/radius_max (the annulus within the elbow limits), distance_outside [m], and "
          "limiting_joint (0 or 1: the joint whose limit excludes xy; -1: none, or beyond the links' reach).")
      .def(
          "workspace_annulus",
          [](const Robot& r) {
            const WorkspaceAnnulus w = workspace_annulus(r.model());
            return py::make_tuple(w.radius_min, w.radius_max);
          },
          "(r_min, r_max) [m] the tool point reaches with the elbow within its joint limits.")
      .def("jacobian", [](const Robot& r, const py::object& q) { return JointMat<>(jacobian(r.model(), as_joint(pair_arg(q, "q")))); },
           py::arg("q"), "d(x, y)/dθ [m/rad].")
      .def(
          "mass_matrix",
          [](const Robot& r, const Array& q) -> py::object {
            bool single = false;
            const py::ssize_t n = state_rows(q, "q", &single);
            if (single) return py::cast(JointMat<>(mass_matrix(r.model(), row(q, 0))));
            Array out({n, py::ssize_t{2}, py::ssize_t{2}});
            for (py::ssize_t i = 0; i < n; ++i) {
              const JointMat<> M = mass_matrix(r.model(), row(q, i));
              double* o = out.mutable_data() + 4 * i;
              o[0] = M(0, 0);
              o[1] = M(0, 1);
              o[2] = M(1, 0);
              o[3] = M(1, 1);
            }
            return out;
          },
          py::arg("q"), "Link-side inertia matrix M(θ) [kg·m²], eqs. (11)-(14) (eq. 12 corrected).")
      .def(
          "coriolis_torque",
          [](const Robot& r, const Array& q, const Array& v) {
            return map_states([&](py::ssize_t i) { return coriolis_torque(r.model(), row(q, i), row(v, i)); },
                              {{"q", &q}, {"v", &v}});
          },
          py::arg("q"), py::arg("v"), "Centripetal/Coriolis torques c(θ, θ̇) [N·m], eqs. (15)-(16).")
      .def(
          "link_torque",
          [](const Robot& r, const Array& q, const Array& v, const Array& a) {
            return map_states([&](py::ssize_t i) { return link_torque(r.model(), row(q, i), row(v, i), row(a, i)); },
                              {{"q", &q}, {"v", &v}, {"a", &a}});
          },
          py::arg("q"), py::arg("v"), py::arg("a"), "Link-side torque M θ̈ + c [N·m].")
      .def(
          "coupling_torque",
          [](const Robot& r, const Array& q, const Array& v, const Array& a) {
            return map_states(
                [&](py::ssize_t i) { return coupling_torque(r.model(), row(q, i), row(v, i), row(a, i)); },
                {{"q", &q}, {"v", &v}, {"a", &a}});
          },
          py::arg("q"), py::arg("v"), py::arg("a"), "Coupling disturbance torques τd1, τd2 [N·m], eqs. (19)-(20).")
      .def(
          "motor_torque",
          [](const Robot& r, const Array& q, const Array& v, const Array& a, double coulomb_width) {
            return map_states(
                [&](py::ssize_t i) { return motor_torque(r.model(), row(q, i), row(v, i), row(a, i), checked_coulomb_width(coulomb_width)); },
                {{"q", &q}, {"v", &v}, {"a", &a}});
          },
          py::arg("q"), py::arg("v"), py::arg("a"), py::arg("coulomb_width") = 0.0,
          "Motor torques τ1, τ2 [N·m], eqs. (21)-(22). coulomb_width > 0 smooths sign() as tanh(N θ̇ / width).")
      .def(
          "forward_dynamics",
          [](const Robot& r, const Array& q, const Array& v, const Array& tau, double coulomb_width) {
            return map_states(
                [&](py::ssize_t i) {
                  return forward_dynamics(r.model(), row(q, i), row(v, i), row(tau, i), checked_coulomb_width(coulomb_width));
                },
                {{"q", &q}, {"v", &v}, {"tau", &tau}});
          },
          py::arg("q"), py::arg("v"), py::arg("tau"), py::arg("coulomb_width") = 0.0,
          "Link accelerations θ̈ [rad/s²] for motor torques τ [N·m]: eqs. (21)-(22) solved for any N "
          "(eqs. 26-27 with friction).")
      .def(
          "feedforward_current",
          [](const Robot& r, const Array& q, const Array& v, const Array& a) {
            return map_states(
                [&](py::ssize_t i) { return feedforward_current(r.model(), row(q, i), row(v, i), row(a, i)); },
                {{"q", &q}, {"v", &v}, {"a", &a}});
          },
          py::arg("q"), py::arg("v"), py::arg("a"), "Dynamics feedforward currents I_FF = τ / Kt [A], eq. (25).")
      .def("__repr__", [](const Robot& r) {
        const auto& j = r.params().joints;
        return "Robot(N=" + repr_pair({j[0].ratio, j[1].ratio}) + ", Kt=" +
               repr_pair({j[0].torque_constant, j[1].torque_constant}) + ", payload=" +
               std::to_string(r.params().payload.mass) + " kg)";
      });

  // ---- trajectories ----
  py::enum_<Continuity>(m, "Continuity", "How many derivatives of q a trajectory keeps continuous (Ck).")
      .value("C0", Continuity::C0)
      .value("C1", Continuity::C1)
      .value("C2", Continuity::C2)
      .value("C3", Continuity::C3)
      .value("C4", Continuity::C4);
  py::class_<AnyTrajectory> traj(m, "Trajectory",
                                 "Any joint-space trajectory: duration [s] and sample(t) -> (q, v, a).");
  traj.def_property_readonly("duration", &AnyTrajectory::duration, "[s]")
      .def("sample", &sample_py<AnyTrajectory>, py::arg("t"),
           "(q [rad], v [rad/s], a [rad/s²]) at t [s]: (2,) arrays for a scalar t, (n, 2) for an array.")
      .def("breakpoints", &AnyTrajectory::breakpoints, "Instants [s] where the trajectory is not smooth.")
      .def_property_readonly("continuity", &AnyTrajectory::continuity,
                             "Continuity (C0 for a type that states none)");

  py::class_<ScurveTrajectory>(m, "ScurveTrajectory", "Jerk-limited S-curve PTP move (Fig. 8), see scurve().")
      .def_property_readonly("duration", &ScurveTrajectory::duration, "tm [s]")
      .def("sample", &sample_py<ScurveTrajectory>, py::arg("t"), "(q, v, a) at t [s], like Trajectory.sample.")
      .def(
          "jerk", [](const ScurveTrajectory& s, double t) { return s.jerk(t); }, py::arg("t"), "[rad/s³]")
      .def(
          "snap", [](const ScurveTrajectory& s, double t) { return s.sample(t).snap; }, py::arg("t"),
          "[rad/s⁴] (0 unless jerk_smoothing > 0)")
      .def("breakpoints", &ScurveTrajectory::breakpoints)
      .def_property_readonly("continuity", &ScurveTrajectory::continuity,
                             "C1 (alpha = 0), C2 (the seed's profile) or C4 (jerk_smoothing > 0)")
      .def(py::pickle(
          [](const ScurveTrajectory& s) {
            return py::make_tuple(kPickleVersion, s.q_start(), s.q_end(), s.duration(), s.profile().alpha(),
                                  s.profile().beta(), s.profile().jerk_smoothing());
          },
          [](const py::tuple& t) {
            check_state(t, 6, "ScurveTrajectory");
            return ScurveTrajectory(t[1].cast<JointVec<>>(), t[2].cast<JointVec<>>(), t[3].cast<double>(),
                                    t[4].cast<double>(), t[5].cast<double>(), t[6].cast<double>());
          }))
      .def_property_readonly("jerk_smoothing", [](const ScurveTrajectory& s) { return s.profile().jerk_smoothing(); })
      .def_property_readonly("alpha", [](const ScurveTrajectory& s) { return s.profile().alpha(); })
      .def_property_readonly("beta", [](const ScurveTrajectory& s) { return s.profile().beta(); })
      .def_property_readonly("q_start", &ScurveTrajectory::q_start)
      .def_property_readonly("q_end", &ScurveTrajectory::q_end)
      .def_property_readonly(
          "peak_velocity",
          [](const ScurveTrajectory& s) { return JointVec<>((s.q_end() - s.q_start()).cwiseAbs() * s.profile().peak_velocity()); },
          "[rad/s] per joint")
      .def_property_readonly(
          "peak_acceleration",
          [](const ScurveTrajectory& s) {
            return JointVec<>((s.q_end() - s.q_start()).cwiseAbs() * s.profile().peak_acceleration());
          },
          "[rad/s²] per joint")
      .def_property_readonly(
          "peak_jerk",
          [](const ScurveTrajectory& s) { return JointVec<>((s.q_end() - s.q_start()).cwiseAbs() * s.profile().peak_jerk()); },
          "[rad/s³] per joint (0 when alpha = 0)")
      .def("__repr__", [](const ScurveTrajectory& s) {
        return "ScurveTrajectory(tm=" + std::to_string(s.duration()) + ", alpha=" + std::to_string(s.profile().alpha()) +
               ", beta=" + std::to_string(s.profile().beta()) +
               (s.profile().jerk_smoothing() > 0.0 ? ", jerk_smoothing=" + std::to_string(s.profile().jerk_smoothing()) : "") +
               ")";
      });
  traj.def(py::init<ScurveTrajectory>());
  py::implicitly_convertible<ScurveTrajectory, AnyTrajectory>();

  py::class_<TrajectorySequence>(m, "TrajectorySequence", "Moves and rests played one after another.")
      .def(py::init<>())
      .def(
          "add_move", [](TrajectorySequence& s, const AnyTrajectory& t) -> TrajectorySequence& { return s.add_move(t); },
          py::arg("move"), py::return_value_policy::reference_internal)
      .def("add_rest", &TrajectorySequence::add_rest, py::arg("duration"), py::return_value_policy::reference_internal,
           "Holds the last position for duration [s].")
      .def_property_readonly("duration", &TrajectorySequence::duration, "[s]")
      .def("sample", &sample_py<TrajectorySequence>, py::arg("t"))
      .def("breakpoints", &TrajectorySequence::breakpoints)
      .def_property_readonly("continuity", &TrajectorySequence::continuity, "the lowest of its moves")
      .def("__len__", &TrajectorySequence::size);
  traj.def(py::init<TrajectorySequence>());
  py::implicitly_convertible<TrajectorySequence, AnyTrajectory>();

  m.def(
      "scurve",
      [](const py::object& q_start, const py::object& q_end, double tm, double alpha, double beta,
         double jerk_smoothing) {
        return ScurveTrajectory(as_joint(pair_arg(q_start, "q_start")), as_joint(pair_arg(q_end, "q_end")), tm, alpha,
                                beta, jerk_smoothing);
      },
      py::arg("q_start"), py::arg("q_end"), py::arg("tm"), py::arg("alpha") = 0.2, py::arg("beta") = 0.2,
      py::arg("jerk_smoothing") = 0.0,
      R"doc(Joint-space S-curve q(t) = q0 + (q1 - q0) s(t) (Fig. 8, Table 5).

q_start, q_end [rad]; tm motion time [s]; alpha = share of tm in the four jerk phases;
beta = share at constant velocity. Requires tm >= 1e-6 s, 0 <= beta < 1, 0 <= alpha <= 1 - beta
(alpha 0 or large enough that the peak jerk is finite). Sampling at a non-finite t is a ValueError.
jerk_smoothing in [0, 0.5]: 0 = the seed's profile (C2); > 0 replaces each jerk pulse by one of the same
length and area with smoothstep edges over that share of it (snap-continuous, C4; same tm, V, A).)doc");

  m.def(
      "copper_loss",
      [](const Robot& r, const AnyTrajectory& t, double rtol) {
        CopperLossOptions o;
        o.rtol = rtol;
        return JointVec<>(copper_loss(r.model(), t, o).per_axis);
      },
      py::arg("robot"), py::arg("trajectory"), py::arg("rtol") = 1e-10,
      "Copper loss per axis [J], eq. (29) times robot.params.copper_loss_phase_factor.");
  m.def(
      "copper_loss_details",
      [](const Robot& r, const AnyTrajectory& t, double rtol) {
        CopperLossOptions o;
        o.rtol = rtol;
        const CopperLoss c = copper_loss(r.model(), t, o);
        py::dict d;
        d["per_axis"] = JointVec<>(c.per_axis);
        d["total"] = c.total;
        d["error_estimate"] = c.error_estimate;
        d["panels_per_piece"] = c.panels_per_piece;
        return d;
      },
      py::arg("robot"), py::arg("trajectory"), py::arg("rtol") = 1e-10,
      "copper_loss with its quadrature error estimate [J] and panel count.");
}

}  // namespace ddscara::python
