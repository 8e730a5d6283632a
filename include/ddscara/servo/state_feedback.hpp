#pragma once
//! Vibration-damping state feedback (issue 13, item 4; docs/vibration.md, "State feedback with an observer"):
//! a Kalman predictor of the arm's ten mechanical states — base angle φ, rotor 0, link 0 (absolute), rotor 1,
//! link 1 (relative to link 0), then their rates, as the simulator's PlantIndex — and of an external torque
//! on each link (d0, d1 [N·m], modelled as constant: random walks; what dd.simulate's
//! FaultInjection.external_torque applies), from both encoder angles (rotor relative to its stator: θm0 − φ,
//! θm1) and the measured q-currents, and a current-reference correction on both axes Δi = −K(θ2) (x̂ − x̂_ref)
//! (K acts on the disturbance estimates too: their compensation current), everything scheduled on θ2 by
//! linear interpolation in
//! |θ2| between the knots of a StateFeedbackTable (held outside). x̂_ref is the same predictor run on the
//! references — the position references as encoder angles and the feedforward current — i.e. what x̂ would
//! be under perfect tracking, so that the model's errors during motion (Coriolis terms, the posture
//! schedule) cancel; at rest with no feedforward it stays at rest and Δi = −K x̂ (the design's loop).
//! One tick of the current loop T:
//!   Δi_k = −K(θ2) (x̂_k − x̂_ref,k)                       (outer ticks; Servo adds it after the filter bank)
//!   x̂_k+1 = A x̂_k + B i_k + L (y_k − C x̂_k)             (every tick, after the current measurement)
//!   x̂_ref,k+1 = A x̂_ref,k + B i_ff,k + L (y_ref,k − C x̂_ref,k)
//! Real-time: noexcept, no allocation, fixed-size Eigen. The tables are generated offline
//! (tools/slow_mode_design --header: paper_state_feedback_table.hpp, for paper_ddscara() on the simulator's
//! PlantConfig::paper_default at f_cur = 20 kHz).

#include <ddscara/core/types.hpp>

#include <Eigen/Dense>

#include <algorithm>
#include <array>
#include <cmath>

namespace ddscara {

constexpr int kStateFeedbackMechanicalStates = 10;  ///< φ, θm0, θL0, θm1, θL1 and their rates
constexpr int kStateFeedbackStates = 12;  ///< the mechanical states, then d0, d1 [N·m]
constexpr int kMaxStateFeedbackKnots = 10;

using StateFeedbackVec = Eigen::Matrix<double, kStateFeedbackStates, 1>;

//! The observer and the gain at one posture (per current-loop tick T).
struct StateFeedbackKnot {
  double theta2{0.0};  ///< |θ2| of the knot [rad], ascending in the table
  Eigen::Matrix<double, kStateFeedbackStates, kStateFeedbackStates> A{};  ///< state transition over T [-]
  Eigen::Matrix<double, kStateFeedbackStates, kNumJoints> B{};  ///< per measured current [state units / A]
  Eigen::Matrix<double, kStateFeedbackStates, kNumJoints> L{};  ///< predictor gain [state units / rad]
  Eigen::Matrix<double, kNumJoints, kStateFeedbackStates> K{};  ///< feedback gain [A / state units]
};

//! Knots in ascending |θ2| (count in [2, kMaxStateFeedbackKnots]).
struct StateFeedbackTable {
  int count{0};
  std::array<StateFeedbackKnot, kMaxStateFeedbackKnots> knots{};
};

//! The encoder angles the observer measures, y = C x: θm0 − φ and θm1 [rad].
inline JointVec<> state_feedback_output(const StateFeedbackVec& x) noexcept { return JointVec<>(x(1) - x(0), x(3)); }

//! The observer and the feedback of one servo.
class StateFeedback {
 public:
  explicit StateFeedback(const StateFeedbackTable* table = nullptr) noexcept : table_(table) { set_posture(0.0); }

  //! At rest at q_link [rad]: rotors on their links, base at 0, rates 0. Non-finite: unknown until the first
  //! update(), which then starts from rest at the measured angles (correction() is 0 until then).
  void reset(const JointVec<>& q_link) noexcept {
    initialized_ = q_link.allFinite();
    at_rest(initialized_ ? q_link : JointVec<>::Zero());
    x_ref_ = x_;
  }
  //! Interpolates A, B, L, K at θ2 [rad] (linear in |θ2| between the knots, held outside; NaN: kept).
  void set_posture(double theta2) noexcept {
    if (table_ == nullptr || table_->count < 2 || !std::isfinite(theta2)) return;
    const double a = std::abs(theta2);
    int j = 0;
    while (j + 2 < table_->count && a > table_->knots[static_cast<std::size_t>(j + 1)].theta2) ++j;
    const StateFeedbackKnot& lo = table_->knots[static_cast<std::size_t>(j)];
    const StateFeedbackKnot& hi = table_->knots[static_cast<std::size_t>(j + 1)];
    const double w = std::clamp((a - lo.theta2) / (hi.theta2 - lo.theta2), 0.0, 1.0);
    A_ = (1.0 - w) * lo.A + w * hi.A;
    B_ = (1.0 - w) * lo.B + w * hi.B;
    L_ = (1.0 - w) * lo.L + w * hi.L;
    K_ = (1.0 - w) * lo.K + w * hi.K;
  }
  //! Δi = −K (x̂ − x_ref) [A] with the current estimate.
  JointVec<> correction() const noexcept {
    if (!initialized_) return JointVec<>::Zero();
    return -(K_ * (x_ - x_ref_));
  }
  //! One tick: y the encoder angles [rad], i the measured q-currents [A] of this tick; y_ref the position
  //! references in encoder coordinates [rad], i_ff the feedforward current [A] (non-finite: the tick skipped).
  void update(const JointVec<>& y, const JointVec<>& i, const JointVec<>& y_ref, const JointVec<>& i_ff) noexcept {
    if (!y.allFinite() || !i.allFinite() || !y_ref.allFinite() || !i_ff.allFinite()) return;
    if (!initialized_) {
      at_rest(y);
      x_ref_ = x_;
      initialized_ = true;
      return;
    }
    x_ = A_ * x_ + B_ * i + L_ * (y - state_feedback_output(x_));
    x_ref_ = A_ * x_ref_ + B_ * i_ff + L_ * (y_ref - state_feedback_output(x_ref_));
  }
  const StateFeedbackVec& estimate() const noexcept { return x_; }
  const StateFeedbackVec& reference_estimate() const noexcept { return x_ref_; }
  bool initialized() const noexcept { return initialized_; }
  //! The interpolated matrices at the last set_posture (identity / zero without a table).
  const Eigen::Matrix<double, kStateFeedbackStates, kStateFeedbackStates>& A() const noexcept { return A_; }
  const Eigen::Matrix<double, kStateFeedbackStates, kNumJoints>& B() const noexcept { return B_; }
  const Eigen::Matrix<double, kStateFeedbackStates, kNumJoints>& L() const noexcept { return L_; }
  const Eigen::Matrix<double, kNumJoints, kStateFeedbackStates>& K() const noexcept { return K_; }
  bool ready() const noexcept { return table_ != nullptr && table_->count >= 2; }

 private:
  void at_rest(const JointVec<>& q) noexcept {
    x_.setZero();  // rates and disturbance torques 0
    x_(1) = x_(2) = q(0);
    x_(3) = x_(4) = q(1);
  }
  const StateFeedbackTable* table_{nullptr};
  bool initialized_{false};
  StateFeedbackVec x_{StateFeedbackVec::Zero()};
  StateFeedbackVec x_ref_{StateFeedbackVec::Zero()};
  Eigen::Matrix<double, kStateFeedbackStates, kStateFeedbackStates> A_{Eigen::Matrix<double, kStateFeedbackStates, kStateFeedbackStates>::Identity()};
  Eigen::Matrix<double, kStateFeedbackStates, kNumJoints> B_{Eigen::Matrix<double, kStateFeedbackStates, kNumJoints>::Zero()};
  Eigen::Matrix<double, kStateFeedbackStates, kNumJoints> L_{Eigen::Matrix<double, kStateFeedbackStates, kNumJoints>::Zero()};
  Eigen::Matrix<double, kNumJoints, kStateFeedbackStates> K_{Eigen::Matrix<double, kNumJoints, kStateFeedbackStates>::Zero()};
};

}  // namespace ddscara
