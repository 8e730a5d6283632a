#pragma once
//! Online estimate of the payload mass for the dynamics feedforward (ServoConfig::payload_estimation).
//!
//! Why: the feedforward of eq. (25), and the elastic one even more (it also leads the motor by the
//! deflection the spring torque needs, eq. 23), is only as good as the model's payload. On the paper arm the
//! 1.55 kg load is 88 % of the elbow's link-side inertia, so a payload off by 50 % leaves a torque error that
//! the cascade must reject and a deflection that no fixed model can know (docs/servo.md, "Payload estimation").
//!
//! The model: with the payload a point body of mass m (and inertia about its own centre of mass
//! m · I_model / m_model) at the tool point, the coefficients a, b, c of eqs. (12)-(14) are affine in m, so the
//! rigid feedforward (eq. 25) is too: I_FF(m) = I_FF(0) + m · y, y = I_FF(1 kg) − I_FF(0) [A/kg] (the
//! regressor, evaluated on the reference). The elastic one is affine in m too with its friction term (at the
//! motor-side rate θ̇L + δ̇, which moves with m) and its base motion held; the servo takes y that way: from
//! friction-free 0 kg and 1 kg models, with the base motion of the m̂ evaluation. With i the measured q-axis
//! currents and r = I_FF(m̂) − m̂ y (= I_FF(0) for Rigid), i − r ≈ m y wherever the servo tracks. Both sides pass
//! through the same first-order low-pass F at filter_cutoff (a filtered regressor: F is linear, so F[i − r] ≈
//! m F[y] still holds, while the closed loop's ringing and the feedforward's own fast errors, which would otherwise
//! correlate with y, are attenuated). Then recursive least squares on both axes, regularized by the model's mass
//! m_model, with yf = F[y], zf = F[i − r]:
//!   S_yy ← (1 − κ) S_yy + |yf|² dt,   S_yz ← (1 − κ) S_yz + yfᵀ zf dt,   κ = |yf|² dt / memory,
//!   m̂ = (S_yz + w m_model) / (S_yy + w),  clamped to [0, max_mass].
//! The forgetting κ is per unit of excitation, not per second: new moves replace old data once they carry about
//! `memory` worth of |y|² dt. Under steady excitation S_yy tends to `memory`, so the prior keeps the weight
//! w / (memory + w) (0.4 % by default). The servo feeds only samples taken while the reference moves (pause()
//! otherwise): the estimate holds at rest and through any pause (the Elastic base model rings on after a move,
//! and its y is not zero then), and the linearized servo about a resting reference (closed_loop_stability, bode)
//! is the one with the feedforward's mass frozen.
//! m̂ is an effective mass: it absorbs any model error that correlates with y (docs/servo.md, "Payload
//! estimation": e.g. the base model of the Elastic feedforward on a plant without a flexible base).
//!
//! Real-time: update() and mass() are noexcept, allocate nothing, and ignore non-finite samples.

#include <ddscara/core/types.hpp>

#include <algorithm>
#include <cmath>

namespace ddscara {

class PayloadEstimator {
 public:
  PayloadEstimator() = default;
  //! prior_mass: the model's payload [kg], >= 0; prior_weight w [A²·s/kg²], > 0; memory [A²·s/kg²], > 0;
  //! max_mass: the clamp [kg], > 0; filter_cutoff [Hz], >= 0 (0 = no filter); dt: the sample period [s], > 0
  //! (validated by ServoConfig::validate and the servo).
  PayloadEstimator(double prior_mass, double prior_weight, double memory, double max_mass, double filter_cutoff,
                   double dt) noexcept
      : prior_mass_(prior_mass), prior_weight_(prior_weight), memory_(memory), max_mass_(max_mass), dt_(dt),
        // F exact for a first-order lag at filter_cutoff sampled at dt (1 = no filter).
        filter_gain_(filter_cutoff > 0.0 ? 1.0 - std::exp(-6.28318530717958647692 * filter_cutoff * dt) : 1.0) {
    reset();
  }
  //! Back to the prior (no data, filters at 0).
  void reset() noexcept {
    s_yy_ = s_yz_ = 0.0;
    y_filtered_.setZero();
    z_filtered_.setZero();
    mass_ = std::clamp(prior_mass_, 0.0, max_mass_);
  }
  //! No data for a while (the reference at rest, a tick the servo rejects): the filters restart from 0 at the next
  //! sample, the estimate and its data are kept.
  void pause() noexcept {
    y_filtered_.setZero();
    z_filtered_.setZero();
  }
  //! One sample: y = ∂I_FF/∂m [A/kg] and residual = i_measured − (I_FF(m̂) − m̂ y) [A], both axes. A sample that
  //! is not finite is skipped (the filters hold).
  void update(const JointVec<>& y_sample, const JointVec<>& residual_sample) noexcept {
    if (!y_sample.allFinite() || !residual_sample.allFinite()) return;
    y_filtered_ += filter_gain_ * (y_sample - y_filtered_);
    z_filtered_ += filter_gain_ * (residual_sample - z_filtered_);
    const double yy = y_filtered_.squaredNorm() * dt_;
    const double yz = y_filtered_.dot(z_filtered_) * dt_;
    if (!std::isfinite(yy) || !std::isfinite(yz) || yy <= 0.0) return;
    const double keep = 1.0 - std::min(yy / memory_, 1.0);
    s_yy_ = keep * s_yy_ + yy;
    s_yz_ = keep * s_yz_ + yz;
    const double m = (s_yz_ + prior_weight_ * prior_mass_) / (s_yy_ + prior_weight_);
    mass_ = std::isfinite(m) ? std::clamp(m, 0.0, max_mass_) : mass_;
  }
  double mass() const noexcept { return mass_; }              ///< m̂ [kg]
  double excitation() const noexcept { return s_yy_; }         ///< S_yy [A²·s/kg²]

 private:
  double prior_mass_{0.0}, prior_weight_{1.0}, memory_{1.0}, max_mass_{1.0};
  double dt_{5e-5};
  double filter_gain_{1.0};
  double s_yy_{0.0}, s_yz_{0.0};
  JointVec<> y_filtered_{JointVec<>::Zero()}, z_filtered_{JointVec<>::Zero()};
  double mass_{0.0};
};

}  // namespace ddscara
