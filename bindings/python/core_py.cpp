// Bindings of the header-only core: robot parameters, model, kinematics, dynamics, S-curve,
// trajectories and copper loss.
#include "pickle_py.hpp"
#include "py_common.hpp"

#include <ddscara/ddscara.hpp>
#include <ddscara/io/robot_file.hpp>

#include <pybind11/eigen.h>
#include <pybind11/stl.h>

#include <array>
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
  if (py::isinstance<py::float_>(t_obj) || py::isinstance<py::int_>(t_obj)) {
    const TrajectorySample s = tr.sample(t_obj.cast<double>());
    return py::make_tuple(Array(py::cast(s.q)), Array(py::cast(s.v)), Array(py::cast(s.a)));
  }
  const Array t = t_obj.cast<Array>();
  if (t.ndim() > 1) throw py::value_error("t must be a scalar or a 1-D array of times [s]");
  const py::ssize_t n = t.ndim() == 0 ? 1 : t.shape(0);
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

}  // namespace

void define_core(py::module_& m) {
  static py::exception<ConfigError> config_error(m, "ConfigError", PyExc_ValueError);
  static py::exception<RobotFileError> file_error(m, "RobotFileError", config_error.ptr());
  py::register_exception_translator([](std::exception_ptr p) {
    try {
      if (p) std::rethrow_exception(p);
    } catch (const RobotFileError& e) {
      py::set_error(file_error, e.what());
    } catch (const ConfigError& e) {
      py::set_error(config_error, e.what());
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
      .def_static("load", [](const std::string& path) { return Robot(load_robot(path)); }, py::arg("path"),
                  "Loads a TOML robot file (raises RobotFileError naming file, key and problem).")
      .def_static("from_toml", [](const std::string& text) { return Robot(parse_robot_toml(text)); },
                  py::arg("text"))
      .def_static(
          "from_params",
          [](Pair link_length, Pair com_distance, Pair link_mass, std::optional<Pair> link_inertia,
             std::optional<Pair> rotor_inertia, std::optional<Pair> ratio, std::optional<Pair> viscous,
             std::optional<Pair> coulomb, std::optional<Pair> torque_constant, std::optional<Pair> resistance,
             std::optional<Pair> torque_limit) {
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
                  if (!s.ok) {
                    std::ostringstream o;
                    o << "target (" << row(xy, i)(0) << ", " << row(xy, i)(1) << ") m is unreachable: radius "
                      << s.reach.radius << " m lies " << s.reach.distance_outside << " m outside the workspace ["
                      << s.reach.radius_min << ", " << s.reach.radius_max << "] m";
                    throw py::value_error(o.str());
                  }
                  return s.q;
                },
                {{"xy", &xy}});
          },
          py::arg("xy"), py::arg("elbow") = 1,
          "Joint angles [rad] reaching xy [m], eqs. (9)-(10); elbow=+1 gives θ2 >= 0, -1 the mirrored branch. "
          "Raises ValueError for an unreachable target, saying how far outside it is.")
      .def(
          "reachability",
          [](const Robot& r, Pair xy) {
            const Reachability s = reachability(r.model(), as_joint(xy));
            py::dict d;
            d["reachable"] = s.reachable;
            d["radius"] = s.radius;
            d["radius_min"] = s.radius_min;
            d["radius_max"] = s.radius_max;
            d["distance_outside"] = s.distance_outside;
            return d;
          },
          py::arg("xy"), "Where xy [m] lies relative to the reachable annulus.")
      .def("jacobian", [](const Robot& r, Pair q) { return JointMat<>(jacobian(r.model(), as_joint(q))); },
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
                [&](py::ssize_t i) { return motor_torque(r.model(), row(q, i), row(v, i), row(a, i), coulomb_width); },
                {{"q", &q}, {"v", &v}, {"a", &a}});
          },
          py::arg("q"), py::arg("v"), py::arg("a"), py::arg("coulomb_width") = 0.0,
          "Motor torques τ1, τ2 [N·m], eqs. (21)-(22). coulomb_width > 0 smooths sign() as tanh(N θ̇ / width).")
      .def(
          "forward_dynamics",
          [](const Robot& r, const Array& q, const Array& v, const Array& tau, double coulomb_width) {
            return map_states(
                [&](py::ssize_t i) {
                  return forward_dynamics(r.model(), row(q, i), row(v, i), row(tau, i), coulomb_width);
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
  py::class_<AnyTrajectory> traj(m, "Trajectory",
                                 "Any joint-space trajectory: duration [s] and sample(t) -> (q, v, a).");
  traj.def_property_readonly("duration", &AnyTrajectory::duration, "[s]")
      .def("sample", &sample_py<AnyTrajectory>, py::arg("t"),
           "(q [rad], v [rad/s], a [rad/s²]) at t [s]: (2,) arrays for a scalar t, (n, 2) for an array.")
      .def("breakpoints", &AnyTrajectory::breakpoints, "Instants [s] where the trajectory is not smooth.");

  py::class_<ScurveTrajectory>(m, "ScurveTrajectory", "Jerk-limited S-curve PTP move (Fig. 8), see scurve().")
      .def_property_readonly("duration", &ScurveTrajectory::duration, "tm [s]")
      .def("sample", &sample_py<ScurveTrajectory>, py::arg("t"), "(q, v, a) at t [s], like Trajectory.sample.")
      .def(
          "jerk", [](const ScurveTrajectory& s, double t) { return s.jerk(t); }, py::arg("t"), "[rad/s³]")
      .def("breakpoints", &ScurveTrajectory::breakpoints)
      .def(py::pickle(
          [](const ScurveTrajectory& s) {
            return py::make_tuple(kPickleVersion, s.q_start(), s.q_end(), s.duration(), s.profile().alpha(),
                                  s.profile().beta());
          },
          [](const py::tuple& t) {
            check_state(t, 5, "ScurveTrajectory");
            return ScurveTrajectory(t[1].cast<JointVec<>>(), t[2].cast<JointVec<>>(), t[3].cast<double>(),
                                    t[4].cast<double>(), t[5].cast<double>());
          }))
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
               ", beta=" + std::to_string(s.profile().beta()) + ")";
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
      .def("__len__", &TrajectorySequence::size);
  traj.def(py::init<TrajectorySequence>());
  py::implicitly_convertible<TrajectorySequence, AnyTrajectory>();

  m.def(
      "scurve",
      [](Pair q_start, Pair q_end, double tm, double alpha, double beta) {
        return ScurveTrajectory(as_joint(q_start), as_joint(q_end), tm, alpha, beta);
      },
      py::arg("q_start"), py::arg("q_end"), py::arg("tm"), py::arg("alpha") = 0.2, py::arg("beta") = 0.2,
      R"doc(Joint-space S-curve q(t) = q0 + (q1 - q0) s(t) (Fig. 8, Table 5).

q_start, q_end [rad]; tm motion time [s]; alpha = share of tm in the four jerk phases;
beta = share at constant velocity. Requires tm > 0, 0 <= beta < 1, 0 <= alpha <= 1 - beta.)doc");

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
