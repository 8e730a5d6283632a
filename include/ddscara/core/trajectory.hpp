#pragma once
//! Not real-time: allocates (AnyTrajectory's shared_ptr, the sequence's vectors, breakpoints()); sample() does not.
//! The Trajectory concept shared by the S-curve generator, planned trajectories and sequences of
//! moves, plus an owning type-erased wrapper (AnyTrajectory) and a move/rest sequence.

#include <ddscara/core/types.hpp>

#include <algorithm>
#include <cmath>
#include <concepts>
#include <limits>
#include <memory>
#include <sstream>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

namespace ddscara {

//! Link-side setpoint at one instant.
struct TrajectorySample {
  JointVec<> q{JointVec<>::Zero()};  ///< Angles [rad].
  JointVec<> v{JointVec<>::Zero()};  ///< Rates [rad/s].
  JointVec<> a{JointVec<>::Zero()};  ///< Accelerations [rad/s²].
  //! Jerk d³q/dt³ [rad/s³] where the trajectory provides it (the S-curves), else 0. Continuous only for
  //! continuity >= C3 (see Continuity).
  JointVec<> jerk{JointVec<>::Zero()};
  //! Snap d⁴q/dt⁴ [rad/s⁴] where the trajectory provides it (the jerk-smoothed S-curve), else 0.
  //! Continuous only for continuity C4.
  JointVec<> snap{JointVec<>::Zero()};
};

//! How many time derivatives of q a trajectory keeps continuous over its whole definition domain,
//! including its start and end (where it is held at rest: q̇ = q̈ = ... = 0 outside [0, duration]).
//! Ck: q, q̇, ..., q^(k) are continuous; q^(k+1) may jump (and is reported 0 by sample() if k+1 > 2
//! unless the type provides it). The compliance-aware feedforward (elastic_feedforward.hpp) needs C4.
enum class Continuity : int {
  C0 = 0,  ///< position only (a step setpoint)
  C1 = 1,  ///< rate continuous, acceleration may jump
  C2 = 2,  ///< acceleration continuous, jerk may jump (the jerk-limited S-curve of Fig. 8)
  C3 = 3,  ///< jerk continuous, snap may jump
  C4 = 4,  ///< snap continuous (the jerk-smoothed S-curve)
};

//! "C0" ... "C4".
constexpr const char* to_string(Continuity c) noexcept {
  switch (c) {
    case Continuity::C0: return "C0";
    case Continuity::C1: return "C1";
    case Continuity::C2: return "C2";
    case Continuity::C3: return "C3";
    case Continuity::C4: return "C4";
  }
  return "C?";
}

//! A trajectory type that states its continuity.
template <typename T>
concept HasContinuity = requires(const T& tr) {
  { tr.continuity() } noexcept -> std::same_as<Continuity>;
};

//! The continuity of tr: its own statement, or C0 for a type that makes none (nothing is assumed).
template <typename T>
Continuity continuity_of(const T& tr) noexcept {
  if constexpr (HasContinuity<T>) {
    return tr.continuity();
  } else {
    (void)tr;
    return Continuity::C0;
  }
}

//! A joint-space trajectory on [0, duration()]: sample(t) is defined for every t (held at the
//! end points outside the interval), noexcept and allocation-free.
template <typename T>
concept Trajectory = requires(const T& tr, double t) {
  { tr.duration() } -> std::convertible_to<double>;
  { tr.sample(t) } noexcept -> std::same_as<TrajectorySample>;
};

//! A Trajectory that can also list the instants where it is not smooth (phase boundaries);
//! quadrature over it splits there.
template <typename T>
concept PiecewiseSmoothTrajectory = Trajectory<T> && requires(const T& tr) {
  { tr.breakpoints() } -> std::convertible_to<std::vector<double>>;
};

//! Owning, copyable, type-erased Trajectory (copies share the immutable implementation).
class AnyTrajectory {
 public:
  AnyTrajectory() = default;
  template <Trajectory T>
    requires(!std::same_as<std::remove_cvref_t<T>, AnyTrajectory>)
  AnyTrajectory(T tr)  // NOLINT(google-explicit-constructor): a Trajectory *is* an AnyTrajectory
      : impl_(std::make_shared<Model<T>>(std::move(tr))) {}

  bool empty() const noexcept { return impl_ == nullptr; }
  //! [s]; 0 for an empty wrapper.
  double duration() const noexcept { return impl_ ? impl_->duration() : 0.0; }
  //! Setpoint at time t [s]; zeros for an empty wrapper.
  TrajectorySample sample(double t) const noexcept { return impl_ ? impl_->sample(t) : TrajectorySample{}; }
  //! Instants [s] in (0, duration) where the trajectory is not smooth.
  std::vector<double> breakpoints() const { return impl_ ? impl_->breakpoints() : std::vector<double>{}; }
  //! The wrapped trajectory's continuity (continuity_of); C4 for an empty wrapper (a rest is C-infinity).
  Continuity continuity() const noexcept { return impl_ ? impl_->continuity() : Continuity::C4; }
  //! The wrapped object when it is a T, else nullptr.
  template <typename T>
  const T* target() const noexcept {
    const auto* m = dynamic_cast<const Model<T>*>(impl_.get());
    return m ? &m->tr : nullptr;
  }

 private:
  struct Concept {
    virtual ~Concept() = default;
    virtual double duration() const noexcept = 0;
    virtual TrajectorySample sample(double t) const noexcept = 0;
    virtual std::vector<double> breakpoints() const = 0;
    virtual Continuity continuity() const noexcept = 0;
  };
  template <typename T>
  struct Model final : Concept {
    explicit Model(T t) : tr(std::move(t)) {}
    double duration() const noexcept override { return tr.duration(); }
    TrajectorySample sample(double t) const noexcept override { return tr.sample(t); }
    Continuity continuity() const noexcept override { return continuity_of(tr); }
    std::vector<double> breakpoints() const override {
      if constexpr (PiecewiseSmoothTrajectory<T>) {
        return tr.breakpoints();
      } else {
        return {};
      }
    }
    T tr;
  };
  std::shared_ptr<const Concept> impl_;
};

//! Moves and rests played one after another: a multi-segment task such as the square of Fig. 15.
//! A rest holds the end position of the previous move with zero rate and acceleration.
class TrajectorySequence {
 public:
  //! Largest jump [rad] accepted between the end of the sequence and the start of a new move (round-off
  //! of planned / inverse-kinematics end points; a real jump would be a step setpoint).
  static constexpr double kContinuityTolerance = 1e-6;

  //! Appends a move. Throws ConfigError if it is empty, has a non-positive or non-finite duration, or
  //! does not start where the sequence ends (|Δq| > kContinuityTolerance on a joint).
  TrajectorySequence& add_move(AnyTrajectory move) {
    if (move.empty() || !(move.duration() > 0.0) || !std::isfinite(move.duration()))
      throw ConfigError("TrajectorySequence.add_move: duration = " + std::to_string(move.duration()) +
                        " is invalid: must be > 0 s and finite");
    if (!segments_.empty()) {
      const JointVec<> end = hold_position_.back();
      const JointVec<> start = move.sample(0.0).q;
      for (int i = 0; i < kNumJoints; ++i)
        if (!(std::abs(start(i) - end(i)) <= kContinuityTolerance)) {
          std::ostringstream m;
          m.precision(12);
          m << "TrajectorySequence.add_move: segment " << segments_.size() << " start q[" << i << "] = " << start(i)
            << " rad is invalid: must equal the end of the sequence, " << end(i) << " rad (within "
            << kContinuityTolerance << " rad: moves must be continuous)";
          throw ConfigError(m.str());
        }
    }
    const double d = move.duration();
    push(Segment{std::move(move), d});
    return *this;
  }
  //! Appends a rest of `duration` [s] at the current end position. Throws ConfigError if duration < 0
  //! or no move precedes it.
  TrajectorySequence& add_rest(double duration) {
    if (!(duration >= 0.0))
      throw ConfigError("TrajectorySequence.add_rest: duration = " + std::to_string(duration) +
                        " is invalid: must be >= 0 s");
    if (segments_.empty())
      throw ConfigError("TrajectorySequence.add_rest: a rest needs a preceding move (the position to hold)");
    if (duration > 0.0) push(Segment{AnyTrajectory{}, duration});
    return *this;
  }
  double duration() const noexcept { return starts_.empty() ? 0.0 : starts_.back() + segments_.back().duration; }
  TrajectorySample sample(double t) const noexcept {
    if (segments_.empty()) return {};
    if (std::isnan(t)) {  // NaN in, NaN out (a rest would otherwise return its hold position)
      TrajectorySample nan;
      nan.q.setConstant(std::numeric_limits<double>::quiet_NaN());
      nan.v = nan.a = nan.jerk = nan.snap = nan.q;
      return nan;
    }
    // Segment containing t (the last one whose start is <= t).
    const auto it = std::upper_bound(starts_.begin(), starts_.end(), t);
    std::size_t k = it == starts_.begin() ? 0 : static_cast<std::size_t>(it - starts_.begin()) - 1;
    const Segment& s = segments_[k];
    if (!s.move.empty()) return s.move.sample(t - starts_[k]);
    TrajectorySample hold;
    hold.q = hold_position_[k];
    return hold;
  }
  std::vector<double> breakpoints() const {
    std::vector<double> out;
    for (std::size_t k = 0; k < segments_.size(); ++k) {
      if (k > 0) out.push_back(starts_[k]);
      for (double b : segments_[k].move.breakpoints()) out.push_back(starts_[k] + b);
    }
    return out;
  }
  //! The lowest continuity of its moves (rests are at rest, and every move starts and ends at rest in
  //! the derivatives its continuity covers); C4 for an empty sequence.
  Continuity continuity() const noexcept {
    int c = static_cast<int>(Continuity::C4);
    for (const Segment& s : segments_)
      if (!s.move.empty()) c = std::min(c, static_cast<int>(s.move.continuity()));
    return static_cast<Continuity>(c);
  }
  //! Number of segments (moves and rests).
  std::size_t size() const noexcept { return segments_.size(); }
  //! Start time [s] of segment k.
  double segment_start(std::size_t k) const { return starts_.at(k); }
  //! True when segment k is a rest.
  bool is_rest(std::size_t k) const { return segments_.at(k).move.empty(); }

 private:
  struct Segment {
    AnyTrajectory move;  // empty = rest
    double duration;
  };
  void push(Segment s) {
    const double start = duration();
    JointVec<> hold = JointVec<>::Zero();
    if (!segments_.empty()) hold = sample(start).q;  // end of the previous segment
    if (!s.move.empty()) hold = s.move.sample(s.duration).q;
    starts_.push_back(start);
    hold_position_.push_back(hold);
    segments_.push_back(std::move(s));
  }
  std::vector<Segment> segments_;
  std::vector<double> starts_;
  std::vector<JointVec<>> hold_position_;
};

}  // namespace ddscara
