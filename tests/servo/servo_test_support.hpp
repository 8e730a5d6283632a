#pragma once
// Helpers shared by the servo's block tests (tests/servo/*_test.cpp): the paper model, ConfigError capture,
// encoder counts computed independently of the servo, the rigid-arm + R-L plant, a tracking run, the
// safe-output check, phase currents by inverse Park + Clarke, and a dq machine model integrated by RK4.
#include <ddscara/core/dynamics.hpp>
#include <ddscara/core/presets.hpp>
#include <ddscara/core/scurve.hpp>
#include <ddscara/servo/servo.hpp>

#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <string>

namespace ddscara::servo_test {

inline constexpr double kPi = 3.14159265358979323846;

inline ScaraModel paper_model() { return ScaraModel(paper_ddscara()); }

inline std::string config_error(const ScaraModel& m, const ServoConfig& c) {
  try {
    Servo s(m, c);
  } catch (const ConfigError& e) {
    return e.what();
  }
  return "";
}

// Encoder counts of link angle q on axis i, computed independently of the servo.
inline std::int64_t counts(const ScaraModel& m, const ServoConfig& c, int i, double q) {
  const double cpr = static_cast<double>(c.axes[static_cast<std::size_t>(i)].encoder_counts_per_rev);
  return static_cast<std::int64_t>(std::floor(q * m.ratio()(i) * cpr / (2 * kPi)));
}

// Rigid coupled arm (eqs. 21-22 via forward_dynamics) + per-axis R-L motor with back-EMF Ke = Kt,
// voltage held over each tick: the electrical ODE L di/dt = u - R i - Ke N v is integrated exactly
// for v frozen over the tick, the mechanics by 4 semi-implicit Euler substeps.
struct RigidPlant {
  const ScaraModel& m;
  JointVec<> q{JointVec<>::Zero()}, v{JointVec<>::Zero()}, i{JointVec<>::Zero()};
  void advance(const JointVec<>& u, double T) {
    for (int k = 0; k < kNumJoints; ++k) {
      const JointParams& jp = m.params().joints[static_cast<std::size_t>(k)];
      const double a = std::exp(-jp.resistance * T / jp.inductance);
      const double emf = jp.torque_constant * jp.ratio * v(k);
      i(k) = a * i(k) + (1 - a) * (u(k) - emf) / jp.resistance;
    }
    const int sub = 4;
    for (int s = 0; s < sub; ++s) {
      const JointVec<> tau = m.torque_constant().cwiseProduct(i);
      v += forward_dynamics<double>(m, q, v, tau, 1e-3) * (T / sub);
      q += v * (T / sub);
    }
  }
};

struct Tracking {
  JointVec<> mae{JointVec<>::Zero()}, max_err{JointVec<>::Zero()}, peak_current{JointVec<>::Zero()};
  std::uint32_t faults{0};
};

inline Tracking run_move(const ScaraModel& m, const ServoConfig& cfg, const ScurveTrajectory& tr, double t_end) {
  Servo servo(m, cfg);
  RigidPlant plant{m};
  plant.q = tr.sample(0.0).q;
  servo.reset(plant.q);
  ServoInput in;
  Tracking r;
  const int n = static_cast<int>(t_end / servo.dt());
  for (int k = 0; k < n; ++k) {
    in.setpoint = tr.sample(k * servo.dt());
    for (int a = 0; a < kNumJoints; ++a) in.encoder_counts[static_cast<std::size_t>(a)] = counts(m, cfg, a, plant.q(a));
    in.current_q = plant.i;
    const ServoOutput out = servo.step(in);
    r.faults |= out.faults;
    const JointVec<> e = (in.setpoint.q - plant.q).cwiseAbs();
    r.mae += e;
    r.max_err = r.max_err.cwiseMax(e);
    r.peak_current = r.peak_current.cwiseMax(plant.i.cwiseAbs());
    plant.advance(out.voltage_q, servo.dt());
  }
  r.mae /= n;
  return r;
}

// Phase currents (ia, ib) of a (id, iq) pair at electrical angle th (inverse Park + Clarke, written
// out independently of the servo).
inline std::array<double, 2> phase_currents(double id, double iq, double th) {
  const double ia = id * std::cos(th) - iq * std::sin(th);           // iα
  const double ibeta = id * std::sin(th) + iq * std::cos(th);        // iβ
  return {ia, 0.5 * (-ia + std::sqrt(3.0) * ibeta)};                  // ib = −iα/2 + √3/2 iβ
}

inline void expect_safe(const ServoOutput& o) {
  EXPECT_TRUE(o.voltage_q.allFinite());
  EXPECT_EQ(o.voltage_q, JointVec<>::Zero());
  EXPECT_EQ(o.current_ref, JointVec<>::Zero());
  EXPECT_TRUE(o.velocity_estimate.allFinite());
  EXPECT_TRUE(o.following_error.allFinite());
  EXPECT_TRUE(o.position.allFinite());
}

// Surface-PM machine in the rotor (dq) frame, from its voltage equations (written here, not taken from
// the servo; Harnefors & Nee 1998, the model the servo's class comment quotes):
//   L di_d/dt = v_d − R i_d + ωe L i_q,   L di_q/dt = v_q − R i_q − ωe L i_d − ωe ψm,   ψm = Ke / p.
// The servo's (u_d, u_q) is held over the tick in the rotor frame (a modulator that follows the rotor
// angle over the tick), ωe frozen over the tick; classical RK4 with `sub` substeps. peak_id is the
// largest |i_d − id_origin| seen at any substep since it was last cleared.
struct DqMotor {
  double R{1.0}, L{1e-3}, psi{1.0};
  double id{0.0}, iq{0.0}, peak_id{0.0}, id_origin{0.0};
  void advance(double ud, double uq, double we, double T, int sub = 20) {
    const double h = T / sub;
    const auto f = [&](double d, double q, double* dd, double* dq) {
      *dd = (ud - R * d + we * L * q) / L;
      *dq = (uq - R * q - we * L * d - we * psi) / L;
    };
    for (int k = 0; k < sub; ++k) {
      double k1d, k1q, k2d, k2q, k3d, k3q, k4d, k4q;
      f(id, iq, &k1d, &k1q);
      f(id + 0.5 * h * k1d, iq + 0.5 * h * k1q, &k2d, &k2q);
      f(id + 0.5 * h * k2d, iq + 0.5 * h * k2q, &k3d, &k3q);
      f(id + h * k3d, iq + h * k3q, &k4d, &k4q);
      id += h / 6 * (k1d + 2 * k2d + 2 * k3d + k4d);
      iq += h / 6 * (k1q + 2 * k2q + 2 * k3q + k4q);
      peak_id = std::max(peak_id, std::abs(id - id_origin));
    }
  }
};

inline DqMotor dq_motor(const ScaraModel& m, int axis, int pole_pairs) {
  const JointParams& jp = m.params().joints[static_cast<std::size_t>(axis)];
  DqMotor mot;
  mot.R = jp.resistance;
  mot.L = jp.inductance;
  mot.psi = jp.torque_constant / pole_pairs;  // Ke = Kt (SI), ωe ψm = Ke ω_motor
  return mot;
}

}  // namespace ddscara::servo_test
