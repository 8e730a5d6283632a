#pragma once
//! ScaraModel: a validated RobotParams with the constants of the dynamics precomputed.

#include <ddscara/core/robot_params.hpp>
#include <ddscara/core/types.hpp>

namespace ddscara {

//! Validated, immutable model of a two-joint SCARA. Construction checks every parameter
//! (throws ConfigError) and precomputes the inertia coefficients of eqs. (12)-(14):
//!   M11 = a + 2 b cos θ2,  M12 = M21 = c + b cos θ2,  M22 = c,
//!   a = m1 Lc1² + I1 + m2 (L1² + Lc2²) + I2,  b = m2 L1 Lc2,  c = m2 Lc2² + I2,
//! with the effective links (elbow body folded into link 0, payload into link 1). Eq. (12) as
//! printed carries spurious terms 2 L1 Lc2 + 2 L1 Lc2²; the form above is the corrected one.
class ScaraModel {
 public:
  explicit ScaraModel(const RobotParams& params) : params_(params) {
    params_.validate<true>();
    const InertiaCoefficients k = inertia_coefficients(params_);
    a_ = k.a;
    b_ = k.b;
    c_ = k.c;
    for (int i = 0; i < kNumJoints; ++i) {
      const JointParams& j = params_.joints[static_cast<std::size_t>(i)];
      length_(i) = j.link_length;
      rotor_inertia_(i) = j.rotor_inertia;
      ratio_(i) = j.ratio;
      viscous_(i) = j.viscous;
      coulomb_(i) = j.coulomb;
      torque_constant_(i) = j.torque_constant;
      resistance_(i) = j.resistance;
      torque_limit_(i) = j.torque_limit;
      inverse_ratio_(i) = 1.0 / j.ratio;
      inverse_torque_constant_(i) = 1.0 / j.torque_constant;
    }
  }

  const RobotParams& params() const noexcept { return params_; }

  //! The same arm with the payload's mass replaced by `mass` [kg], its inertia scaled with it (a massless
  //! payload keeps its inertia): params().payload and a, b, c updated, nothing else changes. For the servo's payload
  //! estimate (servo/payload_estimator.hpp); real-time: a copy, no allocation. A mass that is negative or not
  //! finite returns the model unchanged.
  ScaraModel with_payload_mass(double mass) const noexcept {
    ScaraModel r = *this;
    if (!(mass >= 0.0 && mass < 1e300)) return r;
    const LumpedBody& b = params_.payload;
    r.params_.payload = LumpedBody{mass, b.mass > 0.0 ? b.inertia * (mass / b.mass) : b.inertia};
    const InertiaCoefficients k = inertia_coefficients(r.params_);
    r.a_ = k.a;
    r.b_ = k.b;
    r.c_ = k.c;
    return r;
  }

  double a() const noexcept { return a_; }  ///< Constant part of M11 [kg·m²].
  double b() const noexcept { return b_; }  ///< m2 L1 Lc2, coupling coefficient [kg·m²].
  double c() const noexcept { return c_; }  ///< M22 [kg·m²].

  const JointVec<>& link_length() const noexcept { return length_; }          ///< L [m].
  const JointVec<>& rotor_inertia() const noexcept { return rotor_inertia_; }  ///< J [kg·m²].
  const JointVec<>& ratio() const noexcept { return ratio_; }                  ///< N [-].
  const JointVec<>& viscous() const noexcept { return viscous_; }              ///< Bv [N·m·s/rad].
  const JointVec<>& coulomb() const noexcept { return coulomb_; }              ///< Fc [N·m].
  const JointVec<>& torque_constant() const noexcept { return torque_constant_; }  ///< Kt [N·m/A].
  const JointVec<>& resistance() const noexcept { return resistance_; }        ///< R [Ω].
  const JointVec<>& torque_limit() const noexcept { return torque_limit_; }    ///< [N·m], motor side.
  //! 1 / N [-] and 1 / Kt [A/(N·m)], precomputed so the real-time path multiplies instead of dividing.
  const JointVec<>& inverse_ratio() const noexcept { return inverse_ratio_; }
  const JointVec<>& inverse_torque_constant() const noexcept { return inverse_torque_constant_; }

 private:
  RobotParams params_;
  double a_{0.0}, b_{0.0}, c_{0.0};
  JointVec<> length_{JointVec<>::Zero()};
  JointVec<> rotor_inertia_{JointVec<>::Zero()};
  JointVec<> ratio_{JointVec<>::Ones()};
  JointVec<> viscous_{JointVec<>::Zero()};
  JointVec<> coulomb_{JointVec<>::Zero()};
  JointVec<> torque_constant_{JointVec<>::Ones()};
  JointVec<> resistance_{JointVec<>::Ones()};
  JointVec<> torque_limit_{JointVec<>::Ones()};
  JointVec<> inverse_ratio_{JointVec<>::Ones()};
  JointVec<> inverse_torque_constant_{JointVec<>::Ones()};
};

}  // namespace ddscara
