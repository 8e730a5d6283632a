#pragma once
//! Real-time sample(); not real-time: allocates (breakpoints()' std::vector, the constructor's ConfigError).
//! Jerk-limited S-curve point-to-point profile (Liu et al. 2024, Fig. 8 and Table 5), synchronized
//! in joint space: q(t) = q0 + (q1 - q0) s(t), with one shared normalized profile s: 0 -> 1.
//!
//! Definition (motion time tm, ratios α and β):
//!   - each of the four jerk phases lasts Tj = α tm / 4 (α = share of tm spent in jerk phases);
//!   - the cruise at constant velocity lasts Tc = β tm;
//!   - the acceleration and the deceleration period each last Ta = (1 - β) tm / 2, of which
//!     Ta - 2 Tj = (1 - β) tm / 2 - α tm / 2 is at constant acceleration.
//!   Requires tm > 0, 0 <= β < 1, 0 <= α <= 1 - β. α = 0 gives a trapezoidal velocity (infinite jerk).
//! Peak normalized velocity V = 1 / (Ta + Tc), acceleration A = V / (Ta - Tj), jerk A / Tj.
//! tm is at least kMinScurveDuration, and α is 0 or large enough that the peak jerk is finite.
//! A NaN time samples as NaN (not as the start point).

#include <ddscara/core/trajectory.hpp>
#include <ddscara/core/types.hpp>

#include <array>
#include <cmath>
#include <limits>
#include <sstream>
#include <string>
#include <vector>

namespace ddscara {

//! Shortest accepted motion time of an S-curve [s] (1 µs, far below any servo period): below it the
//! peak jerk ~ 1/tm³ overflows double precision long before tm reaches 1e-300.
constexpr double kMinScurveDuration = 1e-6;

//! Normalized state of the S-curve at one instant.
struct ScurveState {
  double s{0.0};  ///< Position share [-], 0 -> 1.
  double v{0.0};  ///< ds/dt [1/s].
  double a{0.0};  ///< d²s/dt² [1/s²].
  double j{0.0};  ///< d³s/dt³ [1/s³] (0 where undefined, α = 0).
};

//! The normalized jerk-limited profile s(t) on [0, tm]; closed-form at any t.
class ScurveProfile {
 public:
  //! Throws ConfigError naming the parameter when tm, α or β is out of range.
  ScurveProfile(double tm, double alpha, double beta) : tm_(tm), alpha_(alpha), beta_(beta) {
    auto fail = [](const std::string& field, double value, const std::string& limit) {
      std::ostringstream m;
      m.precision(12);
      m << "scurve: " << field << " = " << value << " is invalid: must be " << limit;
      throw ConfigError(m.str());
    };
    if (!(std::isfinite(tm) && tm >= kMinScurveDuration))
      fail("tm", tm, ">= kMinScurveDuration = 1e-06 s and finite");
    if (!(std::isfinite(beta) && beta >= 0.0 && beta < 1.0)) fail("beta", beta, "in [0, 1)");
    if (!(std::isfinite(alpha) && alpha >= 0.0 && alpha <= 1.0 - beta + 1e-12))
      fail("alpha", alpha, "in [0, 1 - beta] = [0, " + std::to_string(1.0 - beta) + "]");
    const double Tj = alpha * tm / 4.0, Tc = beta * tm, Ta = (1.0 - beta) * tm / 2.0;
    const double Tca = std::max(0.0, Ta - 2.0 * Tj);
    peak_velocity_ = 1.0 / (Ta + Tc);
    peak_acceleration_ = peak_velocity_ / (Ta - Tj);
    peak_jerk_ = Tj > 0.0 ? peak_acceleration_ / Tj : 0.0;
    if (!std::isfinite(peak_jerk_)) fail("alpha", alpha, "0 or large enough that the peak jerk A / (alpha tm / 4) is finite");
    const double J = peak_jerk_;
    const std::array<double, 7> dur{Tj, Tca, Tj, Tc, Tj, Tca, Tj};
    const std::array<double, 7> jerk{J, 0.0, -J, 0.0, -J, 0.0, J};
    ScurveState x;
    double t = 0.0;
    for (std::size_t k = 0; k < 7; ++k) {
      if (Tj <= 0.0) {
        // Trapezoid: set the acceleration level at the start of the acceleration/deceleration
        // periods and drop it at the start of the cruise and at the end.
        if (k == 1) x.a = peak_acceleration_;
        if (k == 3) x.a = 0.0;
        if (k == 5) x.a = -peak_acceleration_;
      }
      start_[k] = t;
      state_[k] = ScurveState{x.s, x.v, x.a, jerk[k]};
      x = advance(state_[k], dur[k]);
      t += dur[k];
    }
  }

  double duration() const noexcept { return tm_; }            ///< tm [s].
  double alpha() const noexcept { return alpha_; }            ///< α [-].
  double beta() const noexcept { return beta_; }              ///< β [-].
  double peak_velocity() const noexcept { return peak_velocity_; }          ///< V [1/s].
  double peak_acceleration() const noexcept { return peak_acceleration_; }  ///< A [1/s²].
  double peak_jerk() const noexcept { return peak_jerk_; }    ///< A/Tj [1/s³]; 0 when α = 0 (unbounded).

  //! Closed-form state at t [s]; s = 0 before 0 and s = 1 after tm.
  ScurveState at(double t) const noexcept {
    if (std::isnan(t)) {
      constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
      return ScurveState{kNaN, kNaN, kNaN, kNaN};
    }
    if (!(t > 0.0)) return ScurveState{0.0, 0.0, 0.0, 0.0};
    if (t >= tm_) return ScurveState{1.0, 0.0, 0.0, 0.0};
    std::size_t k = 6;
    while (k > 0 && t < start_[k]) --k;
    ScurveState x = advance(state_[k], t - start_[k]);
    x.j = state_[k].j;
    return x;
  }

  //! Phase boundaries in (0, tm) [s] (where jerk, or for α = 0 acceleration, jumps).
  std::vector<double> breakpoints() const {
    std::vector<double> b;
    for (std::size_t k = 1; k < 7; ++k)
      if (start_[k] > 0.0 && start_[k] < tm_ && (b.empty() || start_[k] > b.back())) b.push_back(start_[k]);
    return b;
  }

 private:
  static ScurveState advance(const ScurveState& x, double dt) noexcept {
    ScurveState y;
    y.s = x.s + x.v * dt + x.a * dt * dt / 2.0 + x.j * dt * dt * dt / 6.0;
    y.v = x.v + x.a * dt + x.j * dt * dt / 2.0;
    y.a = x.a + x.j * dt;
    y.j = x.j;
    return y;
  }
  double tm_, alpha_, beta_;
  double peak_velocity_{0.0}, peak_acceleration_{0.0}, peak_jerk_{0.0};
  std::array<double, 7> start_{};
  std::array<ScurveState, 7> state_{};
};

//! Joint-space S-curve move q0 -> q1 in tm (a Trajectory).
class ScurveTrajectory {
 public:
  //! q_start, q_end [rad]; tm [s]. Throws ConfigError for bad tm/α/β or non-finite end points.
  ScurveTrajectory(const JointVec<>& q_start, const JointVec<>& q_end, double tm, double alpha = 0.2,
                   double beta = 0.2)
      : q0_(q_start), dq_(q_end - q_start), profile_(tm, alpha, beta) {
    if (!q_start.allFinite() || !q_end.allFinite())
      throw ConfigError("scurve: q_start/q_end must be finite (got NaN or Inf)");
  }
  double duration() const noexcept { return profile_.duration(); }
  TrajectorySample sample(double t) const noexcept {
    const ScurveState x = profile_.at(t);
    TrajectorySample out;
    out.q = q0_ + dq_ * x.s;
    out.v = dq_ * x.v;
    out.a = dq_ * x.a;
    return out;
  }
  //! Jerk [rad/s³] at t.
  JointVec<> jerk(double t) const noexcept { return dq_ * profile_.at(t).j; }
  std::vector<double> breakpoints() const { return profile_.breakpoints(); }
  const ScurveProfile& profile() const noexcept { return profile_; }
  JointVec<> q_start() const noexcept { return q0_; }
  JointVec<> q_end() const noexcept { return q0_ + dq_; }

 private:
  JointVec<> q0_, dq_;
  ScurveProfile profile_;
};

static_assert(PiecewiseSmoothTrajectory<ScurveTrajectory>);
static_assert(PiecewiseSmoothTrajectory<TrajectorySequence>);

}  // namespace ddscara
