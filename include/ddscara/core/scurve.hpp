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
//!
//! Jerk smoothing (an option beyond the seed, for the compliance-aware feedforward, which needs the
//! reference to its 4th derivative): with ε = jerk_smoothing in (0, 0.5] each of the four jerk pulses
//! (length Tj, height A/Tj) is replaced by a pulse of the same length and the same area whose edges ramp
//! over ε Tj with the cubic smoothstep 3x² − 2x³ (height H = A / (Tj (1 − ε))). The snap is then
//! continuous (it is 0 at every edge end); the acceleration reached after each pulse, the peak velocity and,
//! because each pulse stays symmetric, the distance covered in each period are those of the seed's profile:
//! same tm, α, β, V and A; the peak jerk rises by 1/(1 − ε). ε = 0 is the seed's profile (C2); ε > 0 makes
//! it C4 and needs α > 0. Continuity: α = 0 → C1 (the acceleration jumps), ε = 0 → C2, ε > 0 → C4.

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
  double snap{0.0};  ///< d⁴s/dt⁴ [1/s⁴] (0 for the unsmoothed profile, where it is a sum of impulses).
};

//! Largest jerk_smoothing ε [-]: at 0.5 the two smoothstep edges of a jerk pulse meet (a bell pulse).
constexpr double kMaxJerkSmoothing = 0.5;

//! The normalized jerk-limited profile s(t) on [0, tm]; closed-form at any t.
class ScurveProfile {
 public:
  //! Throws ConfigError naming the parameter when tm, α, β or jerk_smoothing is out of range.
  //! jerk_smoothing ε in [0, kMaxJerkSmoothing] [-] (see the file comment; > 0 needs α > 0).
  ScurveProfile(double tm, double alpha, double beta, double jerk_smoothing = 0.0)
      : tm_(tm), alpha_(alpha), beta_(beta), smoothing_(jerk_smoothing) {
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
    if (!(std::isfinite(jerk_smoothing) && jerk_smoothing >= 0.0 && jerk_smoothing <= kMaxJerkSmoothing))
      fail("jerk_smoothing", jerk_smoothing, "in [0, 0.5]");
    if (jerk_smoothing > 0.0 && !(Tj > 0.0))
      fail("jerk_smoothing", jerk_smoothing, "0 when alpha = 0 (a trapezoid has no jerk phase to smooth)");
    if (jerk_smoothing > 0.0) {
      build_smooth(Tj, Tca, Tc);
      return;
    }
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
  double peak_jerk() const noexcept { return peak_jerk_; }    ///< A/Tj/(1 − ε) [1/s³]; 0 when α = 0 (unbounded).
  double jerk_smoothing() const noexcept { return smoothing_; }  ///< ε [-].
  //! Peak |snap| 1.5 H / (ε Tj) [1/s⁴] of the smoothed profile; 0 for ε = 0 (impulses).
  double peak_snap() const noexcept { return peak_snap_; }
  //! C1 for α = 0, C2 for ε = 0, C4 for ε > 0 (see Continuity).
  Continuity continuity() const noexcept {
    if (smoothing_ > 0.0) return Continuity::C4;
    return alpha_ > 0.0 ? Continuity::C2 : Continuity::C1;
  }

  //! Closed-form state at t [s]; s = 0 before 0 and s = 1 after tm.
  ScurveState at(double t) const noexcept {
    if (std::isnan(t)) {
      constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
      return ScurveState{kNaN, kNaN, kNaN, kNaN, kNaN};
    }
    if (!(t > 0.0)) return ScurveState{0.0, 0.0, 0.0, 0.0};
    if (t >= tm_) return ScurveState{1.0, 0.0, 0.0, 0.0};
    if (smooth_count_ > 0) return at_smooth(t);
    std::size_t k = 6;
    while (k > 0 && t < start_[k]) --k;
    ScurveState x = advance(state_[k], t - start_[k]);
    x.j = state_[k].j;
    return x;
  }

  //! Phase boundaries in (0, tm) [s] (where jerk, or for α = 0 acceleration, jumps).
  std::vector<double> breakpoints() const {
    std::vector<double> b;
    if (smooth_count_ > 0) {  // where the snap's slope jumps (segment starts)
      for (std::size_t k = 1; k < smooth_count_; ++k)
        if (seg_[k].start > 0.0 && seg_[k].start < tm_ && (b.empty() || seg_[k].start > b.back())) b.push_back(seg_[k].start);
      return b;
    }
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
  // Smoothed profile: up to 15 segments (3 per jerk pulse, 3 constant phases), each with its start
  // state (s, v, a) and its jerk as a cubic in the local time τ, j(τ) = c0 + c1 τ + c2 τ² + c3 τ³.
  struct Segment {
    double start{0.0};
    double s{0.0}, v{0.0}, a{0.0};
    std::array<double, 4> c{};
  };
  static ScurveState eval(const Segment& g, double tau) noexcept {
    const auto& c = g.c;
    const double t2 = tau * tau, t3 = t2 * tau, t4 = t3 * tau, t5 = t4 * tau, t6 = t5 * tau;
    ScurveState x;
    x.snap = c[1] + 2.0 * c[2] * tau + 3.0 * c[3] * t2;
    x.j = c[0] + c[1] * tau + c[2] * t2 + c[3] * t3;
    x.a = g.a + c[0] * tau + c[1] * t2 / 2.0 + c[2] * t3 / 3.0 + c[3] * t4 / 4.0;
    x.v = g.v + g.a * tau + c[0] * t2 / 2.0 + c[1] * t3 / 6.0 + c[2] * t4 / 12.0 + c[3] * t5 / 20.0;
    x.s = g.s + g.v * tau + g.a * t2 / 2.0 + c[0] * t3 / 6.0 + c[1] * t4 / 24.0 + c[2] * t5 / 60.0 + c[3] * t6 / 120.0;
    return x;
  }
  void build_smooth(double Tj, double Tca, double Tc) {
    const double eps = smoothing_;
    const double H = peak_acceleration_ / (Tj * (1.0 - eps));
    const double Te = eps * Tj;
    peak_jerk_ = H;
    peak_snap_ = 1.5 * H / Te;
    ScurveState x;
    double t = 0.0;
    const auto push = [&](double dur, std::array<double, 4> c) {
      if (!(dur > 0.0)) return;
      Segment g{t, x.s, x.v, x.a, c};
      seg_[smooth_count_++] = g;
      x = eval(g, dur);
      t += dur;
    };
    const auto pulse = [&](double sign) {  // smoothstep rise, flat top, smoothstep fall; area sign·A
      const double h = sign * H;
      push(Te, {0.0, 0.0, 3.0 * h / (Te * Te), -2.0 * h / (Te * Te * Te)});
      push(Tj - 2.0 * Te, {h, 0.0, 0.0, 0.0});
      push(Te, {h, 0.0, -3.0 * h / (Te * Te), 2.0 * h / (Te * Te * Te)});
    };
    pulse(1.0);
    push(Tca, {0.0, 0.0, 0.0, 0.0});
    pulse(-1.0);
    push(Tc, {0.0, 0.0, 0.0, 0.0});
    pulse(-1.0);
    push(Tca, {0.0, 0.0, 0.0, 0.0});
    pulse(1.0);
  }
  ScurveState at_smooth(double t) const noexcept {
    std::size_t k = smooth_count_ - 1;
    while (k > 0 && t < seg_[k].start) --k;
    return eval(seg_[k], t - seg_[k].start);
  }

  double tm_, alpha_, beta_, smoothing_;
  double peak_velocity_{0.0}, peak_acceleration_{0.0}, peak_jerk_{0.0}, peak_snap_{0.0};
  std::array<Segment, 15> seg_{};
  std::size_t smooth_count_{0};
  std::array<double, 7> start_{};
  std::array<ScurveState, 7> state_{};
};

//! Joint-space S-curve move q0 -> q1 in tm (a Trajectory).
class ScurveTrajectory {
 public:
  //! q_start, q_end [rad]; tm [s]; jerk_smoothing ε [-] (0 = the seed's profile, see ScurveProfile).
  //! Throws ConfigError for bad tm/α/β/ε or non-finite end points.
  ScurveTrajectory(const JointVec<>& q_start, const JointVec<>& q_end, double tm, double alpha = 0.2,
                   double beta = 0.2, double jerk_smoothing = 0.0)
      : q0_(q_start), dq_(q_end - q_start), profile_(tm, alpha, beta, jerk_smoothing) {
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
    out.jerk = dq_ * x.j;
    out.snap = dq_ * x.snap;
    return out;
  }
  //! The profile's continuity (C1 for α = 0, C2 for the seed's profile, C4 when jerk-smoothed).
  Continuity continuity() const noexcept { return profile_.continuity(); }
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
