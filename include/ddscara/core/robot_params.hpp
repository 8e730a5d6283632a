#pragma once
//! Not real-time: allocates (validate() builds std::string messages); configuration time.
//! Parameters of a two-joint SCARA arm: links, lumped bodies and motors (Liu et al. 2024, Tables 3-4).
//!
//! Conventions: joint i = 0 is the shoulder (axis 0), i = 1 the elbow (axis 1). Link-side angles θ,
//! motor-side angles q = N θ (eq. 17). Friction, rotor inertia, torque constant and torque limit are
//! motor-side quantities (eq. 18, 21-22). SI units throughout.

#include <ddscara/core/types.hpp>

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <sstream>
#include <string>

namespace ddscara {

//! One joint of the arm: the link it moves and the motor that drives it.
struct JointParams {
  double link_length{0.2};          ///< L, joint axis to next joint axis (or tool point) [m].
  double com_distance{0.1};         ///< Lc, joint axis to the link's centre of mass [m].
  double link_mass{1.0};            ///< m, mass of the bare link [kg].
  double link_inertia{0.0};         ///< I, inertia of the bare link about its centre of mass, z axis [kg·m²].
  double rotor_inertia{0.0};        ///< J, motor rotor (+ reducer input) inertia, motor side [kg·m²].
  double ratio{1.0};                ///< N >= 1, reduction ratio q = N θ; N = 1 is direct drive [-].
  double viscous{0.0};              ///< Bv, viscous friction, motor side, eq. (18) [N·m·s/rad].
  double coulomb{0.0};              ///< Fc, Coulomb friction, motor side, eq. (18) [N·m].
  double torque_constant{1.0};      ///< Kt, motor torque per ampere, eq. (25) [N·m/A].
  double resistance{1.0};           ///< R, phase resistance, eq. (29) [Ω].
  double inductance{1e-3};          ///< Phase (q-axis) inductance [H].
  double continuous_current{10.0};  ///< Continuous current rating [A].
  double peak_current{20.0};        ///< Peak current rating [A].
  double torque_limit{20.0};        ///< Maximum motor torque, eq. (32) [N·m].
  double position_min{-3.14159265358979323846};  ///< Lower joint limit, link side [rad].
  double position_max{3.14159265358979323846};   ///< Upper joint limit, link side [rad].
};

//! A rigid body carried by the arm that is folded into a link's inertial parameters
//! (parallel-axis theorem): the elbow motor at the end of link 1, or a payload at the tool point.
struct LumpedBody {
  double mass{0.0};     ///< [kg]
  double inertia{0.0};  ///< About its own centre of mass, z axis [kg·m²].
};

//! Full description of an arm. The dynamics use the *effective* links, i.e. bare links with the
//! elbow body and the payload folded in (see effective_link()).
struct RobotParams {
  std::array<JointParams, kNumJoints> joints{};
  LumpedBody elbow_body{};  ///< Mass at the end of link 0 (the elbow motor), moves with link 0.
  LumpedBody payload{};     ///< Mass at the tool point (end of link 1), moves with link 1.
  //! Multiplier k in P = k i² R. k = 1 reproduces eq. (29) (i²R once per motor); a three-phase motor
  //! whose Kt is given in N·m/A_rms dissipates 3 i² R (k = 3). Default: eq. (29).
  double copper_loss_phase_factor{1.0};

  //! Checks every field. With Throw = true a violation throws ConfigError naming the field, the
  //! value and the limit; with Throw = false it returns false and writes the message to *why.
  template <bool Throw>
  bool validate(std::string* why = nullptr) const;
};

//! Inertial parameters of one effective link (bare link + lumped body at its far end).
struct EffectiveLink {
  double mass{0.0};          ///< [kg]
  double com_distance{0.0};  ///< From the joint axis [m].
  double inertia{0.0};       ///< About the effective centre of mass [kg·m²].
};

//! Folds a body of mass mb and inertia Ib placed at distance L from the joint axis into a link
//! (mass m, centre of mass Lc, inertia I) by the parallel-axis theorem.
inline EffectiveLink fold_body(double m, double Lc, double I, double L, const LumpedBody& body) {
  EffectiveLink e;
  e.mass = m + body.mass;
  if (e.mass <= 0.0) return EffectiveLink{0.0, Lc, I};
  e.com_distance = (m * Lc + body.mass * L) / e.mass;
  const double d_link = Lc - e.com_distance;
  const double d_body = L - e.com_distance;
  e.inertia = I + m * d_link * d_link + body.inertia + body.mass * d_body * d_body;
  return e;
}

//! The effective link i of `p`: link 0 carries the elbow body, link 1 the payload.
inline EffectiveLink effective_link(const RobotParams& p, int i) {
  const JointParams& j = p.joints[static_cast<std::size_t>(i)];
  return fold_body(j.link_mass, j.com_distance, j.link_inertia, j.link_length,
                   i == 0 ? p.elbow_body : p.payload);
}

//! Constant coefficients of the inertia matrix of eqs. (12)-(14) for the effective links:
//! M11 = a + 2 b cos θ2, M12 = M21 = c + b cos θ2, M22 = c [kg·m²].
struct InertiaCoefficients {
  double a{0.0};  ///< m1 Lc1² + I1 + m2 (L1² + Lc2²) + I2
  double b{0.0};  ///< m2 L1 Lc2
  double c{0.0};  ///< m2 Lc2² + I2
};

//! The coefficients a, b, c of `p` (elbow body folded into link 0, payload into link 1).
inline InertiaCoefficients inertia_coefficients(const RobotParams& p) noexcept {
  const EffectiveLink e0 = effective_link(p, 0);
  const EffectiveLink e1 = effective_link(p, 1);
  const double L1 = p.joints[0].link_length;
  InertiaCoefficients k;
  k.a = e0.mass * e0.com_distance * e0.com_distance + e0.inertia +
        e1.mass * (L1 * L1 + e1.com_distance * e1.com_distance) + e1.inertia;
  k.b = e1.mass * L1 * e1.com_distance;
  k.c = e1.mass * e1.com_distance * e1.com_distance + e1.inertia;
  return k;
}

namespace detail {

//! Collects the first violation; throws or reports it depending on Throw.
template <bool Throw>
class FieldChecker {
 public:
  explicit FieldChecker(std::string* why) : why_(why) {}
  //! Requires `ok`; otherwise records "<field> = <value> is invalid: must be <limit>".
  bool require(bool ok, const std::string& field, double value, const std::string& limit) {
    if (ok || failed_) return !failed_;
    std::ostringstream msg;
    msg.precision(12);
    msg << field << " = " << value << " is invalid: must be " << limit;
    failed_ = true;
    if constexpr (Throw) {
      throw ConfigError(msg.str());
    } else {
      if (why_ != nullptr) *why_ = msg.str();
    }
    return false;
  }
  bool ok() const { return !failed_; }

 private:
  std::string* why_;
  bool failed_{false};
};

}  // namespace detail

template <bool Throw>
bool RobotParams::validate(std::string* why) const {
  detail::FieldChecker<Throw> c(why);
  const auto fin = [](double v) { return std::isfinite(v); };
  for (int i = 0; i < kNumJoints; ++i) {
    const JointParams& j = joints[static_cast<std::size_t>(i)];
    const std::string p = "joints[" + std::to_string(i) + "].";
    c.require(fin(j.link_length) && j.link_length > 0.0, p + "link_length", j.link_length, "> 0 m");
    c.require(fin(j.com_distance) && j.com_distance >= 0.0, p + "com_distance", j.com_distance, ">= 0 m");
    c.require(fin(j.link_mass) && j.link_mass >= 0.0, p + "link_mass", j.link_mass, ">= 0 kg");
    c.require(fin(j.link_inertia) && j.link_inertia >= 0.0, p + "link_inertia", j.link_inertia, ">= 0 kg·m²");
    c.require(fin(j.rotor_inertia) && j.rotor_inertia >= 0.0, p + "rotor_inertia", j.rotor_inertia,
              ">= 0 kg·m²");
    c.require(fin(j.ratio) && j.ratio >= 1.0, p + "ratio", j.ratio, ">= 1 (1 = direct drive)");
    c.require(fin(j.viscous) && j.viscous >= 0.0, p + "viscous", j.viscous, ">= 0 N·m·s/rad");
    c.require(fin(j.coulomb) && j.coulomb >= 0.0, p + "coulomb", j.coulomb, ">= 0 N·m");
    c.require(fin(j.torque_constant) && j.torque_constant > 0.0, p + "torque_constant", j.torque_constant,
              "> 0 N·m/A");
    c.require(fin(j.resistance) && j.resistance > 0.0, p + "resistance", j.resistance, "> 0 Ω");
    c.require(fin(j.inductance) && j.inductance > 0.0, p + "inductance", j.inductance, "> 0 H");
    c.require(fin(j.continuous_current) && j.continuous_current > 0.0, p + "continuous_current",
              j.continuous_current, "> 0 A");
    c.require(fin(j.peak_current) && j.peak_current >= j.continuous_current, p + "peak_current",
              j.peak_current, ">= continuous_current (" + std::to_string(j.continuous_current) + " A)");
    c.require(fin(j.torque_limit) && j.torque_limit > 0.0, p + "torque_limit", j.torque_limit, "> 0 N·m");
    c.require(fin(j.position_min), p + "position_min", j.position_min, "finite");
    c.require(fin(j.position_max) && j.position_max > j.position_min, p + "position_max", j.position_max,
              "> position_min (" + std::to_string(j.position_min) + " rad)");
  }
  c.require(fin(elbow_body.mass) && elbow_body.mass >= 0.0, "elbow_body.mass", elbow_body.mass, ">= 0 kg");
  c.require(fin(elbow_body.inertia) && elbow_body.inertia >= 0.0, "elbow_body.inertia", elbow_body.inertia,
            ">= 0 kg·m²");
  c.require(fin(payload.mass) && payload.mass >= 0.0, "payload.mass", payload.mass, ">= 0 kg");
  c.require(fin(payload.inertia) && payload.inertia >= 0.0, "payload.inertia", payload.inertia, ">= 0 kg·m²");
  c.require(fin(copper_loss_phase_factor) && copper_loss_phase_factor > 0.0, "copper_loss_phase_factor",
            copper_loss_phase_factor, "> 0 (1 = eq. 29, 3 = three-phase with Kt in N·m/A_rms)");
  // The reflected inertia A(θ2) = M(θ2) + diag(J N²) must be positive definite at every posture,
  // or forward dynamics is singular. det A is a concave quadratic in x = cos θ2 (leading coefficient
  // -b²), so it is smallest at x = ±1: checking both ends covers every θ2.
  if (c.ok()) {
    const InertiaCoefficients k = inertia_coefficients(*this);
    const EffectiveLink e0 = effective_link(*this, 0), e1 = effective_link(*this, 1);
    const double L1 = joints[0].link_length;
    const double r0 = joints[0].rotor_inertia * joints[0].ratio * joints[0].ratio;
    const double r1 = joints[1].rotor_inertia * joints[1].ratio * joints[1].ratio;
    const double A22 = k.c + r1;
    c.require(A22 > 0.0, "joints[1] inertia (m Lc² + I + payload + J N²)", A22, "> 0 kg·m²");
    for (double x : {1.0, -1.0}) {
      const double A11 = k.a + 2.0 * k.b * x + r0;
      // det A = A11 A22 − A12² expanded into a sum of non-negative terms (no cancellation): with
      // P = m0 Lc0² + I0 + J0 N0² (link 0 alone), det = P (c + r1) + (m1 (L1² + 2 L1 Lc1 x + Lc1²) + I1) r1
      // + m1 L1² I1 + m1² L1² Lc1² (1 − x²).
      const double P = e0.mass * e0.com_distance * e0.com_distance + e0.inertia + r0;
      const double reach1 = e1.mass * (L1 * L1 + 2.0 * L1 * e1.com_distance * x + e1.com_distance * e1.com_distance) + e1.inertia;
      const double det = P * A22 + reach1 * r1 + e1.mass * L1 * L1 * e1.inertia +
                         e1.mass * e1.mass * L1 * L1 * e1.com_distance * e1.com_distance * (1.0 - x * x);
      const double scale = std::max(A11 * A22, 1e-300);
      if (!(det > 1e-12 * scale)) {
        // One body that outweighs all the others by 1e6 or more (typically a mass in the wrong unit)
        // is the problem to name, not the determinant it drowns in round-off.
        struct Body { const char* name; double mass; };
        const Body bodies[] = {{"joints[0].link_mass", joints[0].link_mass}, {"joints[1].link_mass", joints[1].link_mass},
                               {"elbow_body.mass", elbow_body.mass}, {"payload.mass", payload.mass}};
        const Body* big = &bodies[0];
        for (const Body& b : bodies)
          if (b.mass > big->mass) big = &b;
        double others = 0.0;  // summed apart: 1e30 + 3 - 1e30 is 0 in double precision
        for (const Body& b : bodies)
          if (&b != big) others += b.mass;
        if (others > 0.0 && big->mass >= 1e6 * others) {
          std::ostringstream lim;
          lim.precision(3);
          lim << "small enough that the inertia matrix stays well conditioned (det(M) / (M11 M22) = " << det / scale
              << " at θ2 = " << (x > 0 ? "0" : "π") << ", must be > 1e-12): it outweighs the rest of the arm ("
              << others << " kg) " << big->mass / others << " times; is it in kg?";
          c.require(false, big->name, big->mass, lim.str());
        }
      }
      c.require(det > 1e-12 * scale, "det(M(θ2) + diag(J N²)) at θ2 = " + std::string(x > 0 ? "0" : "π"), det,
                "> 0 (the arm needs inertia about joint 0 independent of joint 1: link 0 mass/inertia or rotor J0)");
    }
  }
  return c.ok();
}

}  // namespace ddscara
