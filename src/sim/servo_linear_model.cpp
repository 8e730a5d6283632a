// The servo's linear model, block by block (include/ddscara/sim/servo_linear_model.hpp).
#include <ddscara/sim/servo_linear_model.hpp>

#include <cmath>
#include <numbers>

namespace ddscara::sim {

namespace {

using cd = std::complex<double>;
constexpr double kTwoPi = 2.0 * std::numbers::pi;

LinearBlock make(int n) {
  LinearBlock b;
  b.A.setZero(n, n);
  b.B.setZero(n);
  b.C.setZero(n);
  b.D = 0.0;
  return b;
}

//! PI in the servo's form: integral += Ki e Ts, then y = Kp e + integral (A = 1, B = Ki Ts, C = 1,
//! D = Kp + Ki Ts; response Kp + Ki Ts / (1 - z^-1)).
LinearBlock pi_block(double kp, double ki, double ts) {
  LinearBlock b = make(1);
  b.A(0, 0) = 1.0;
  b.B(0) = ki * ts;
  b.C(0) = 1.0;
  b.D = kp + ki * ts;
  return b;
}

//! Direct form II of a DigitalBiquad: w = u - a1 w1 - a2 w2, y = b0 w + b1 w1 + b2 w2, (w1, w2) <- (w, w1).
LinearBlock biquad_block(const DigitalBiquad& d) {
  LinearBlock b = make(2);
  b.A << -d.a1, -d.a2, 1.0, 0.0;
  b.B << 1.0, 0.0;
  b.C << d.b1 - d.b0 * d.a1, d.b2 - d.b0 * d.a2;
  b.D = d.b0;
  return b;
}

}  // namespace

static_assert(kMaxBlockStates == 2, "LinearBlock::response writes out the inverse for up to two states");

cd LinearBlock::response(cd z) const {
  // D + C (zI - A)^-1 B written out for the block sizes there are (the filter tuner evaluates it some
  // 10^7 times): 1 / (z - a) for one state, the adjugate over the determinant for two.
  switch (states()) {
    case 0:
      return {D, 0.0};
    case 1:
      return D + C(0) * B(0) / (z - A(0, 0));
    default: {
      const cd m00 = z - A(0, 0), m11 = z - A(1, 1);
      const double m01 = -A(0, 1), m10 = -A(1, 0);
      const cd det = m00 * m11 - m01 * m10;
      const cd x0 = (m11 * B(0) - m01 * B(1)) / det, x1 = (m00 * B(1) - m10 * B(0)) / det;
      return D + C(0) * x0 + C(1) * x1;
    }
  }
}

double LinearBlock::step(double* x, double u) const noexcept {
  const int n = states();
  double y = D * u;
  std::array<double, kMaxBlockStates> next{};
  for (int i = 0; i < n; ++i) {
    y += C(i) * x[i];
    next[static_cast<std::size_t>(i)] = B(i) * u;
    for (int j = 0; j < n; ++j) next[static_cast<std::size_t>(i)] += A(i, j) * x[j];
  }
  for (int i = 0; i < n; ++i) x[i] = next[static_cast<std::size_t>(i)];
  return y;
}

LinearBlock LinearBlock::series(const LinearBlock& f, const LinearBlock& s) {
  // x = [x_f; x_s]: u_s = C_f x_f + D_f u.
  const int nf = f.states(), ns = s.states();
  LinearBlock b = make(nf + ns);
  b.A.topLeftCorner(nf, nf) = f.A;
  b.A.bottomLeftCorner(ns, nf) = s.B * f.C;
  b.A.bottomRightCorner(ns, ns) = s.A;
  b.B.head(nf) = f.B;
  b.B.tail(ns) = s.B * f.D;
  b.C.head(nf) = s.D * f.C;
  b.C.tail(ns) = s.C;
  b.D = s.D * f.D;
  return b;
}

cd AxisLinearModel::filter_response(cd z_outer) const {
  cd h(1.0, 0.0);
  for (int j = 0; j < filter_count; ++j) h *= filters[static_cast<std::size_t>(j)].response(z_outer);
  return h;
}

ServoLinearModel::ServoLinearModel(const ScaraModel& robot, const ServoConfig& s, double theta2) {
  s.validate<true>();
  period_ = 1.0 / s.current_loop_rate;
  divider_ = s.outer_loop_divider;
  const double To = period_ * divider_;
  const double f_outer = s.current_loop_rate / divider_;
  for (int a = 0; a < kNumJoints; ++a) {
    const AxisServoConfig& c = s.axes[static_cast<std::size_t>(a)];
    AxisLinearModel& m = axes_[static_cast<std::size_t>(a)];
    m.position_gain = c.position_gain;
    // Differentiator of the outer-rate position samples: v = (θ - θ_prev) / T_o.
    LinearBlock diff = make(1);
    diff.B(0) = 1.0;
    diff.C(0) = -1.0 / To;
    diff.D = 1.0 / To;
    if (c.velocity_filter_cutoff > 0.0) {
      // v += α (v_raw - v): state v, output the updated v.
      const double alpha = 1.0 - std::exp(-kTwoPi * c.velocity_filter_cutoff * To);
      LinearBlock lp = make(1);
      lp.A(0, 0) = 1.0 - alpha;
      lp.B(0) = alpha;
      lp.C(0) = 1.0 - alpha;
      lp.D = alpha;
      m.velocity_estimator = LinearBlock::series(diff, lp);
    } else {
      m.velocity_estimator = diff;
    }
    // velocity_gain_scheduling: the scale Servo::step applies at this posture (1 when off).
    const double g = velocity_gain_scale(robot, s, a, theta2);
    m.velocity_pi = pi_block(g * c.velocity_gain, g * c.velocity_integral_gain, To);
    m.filter_count = 0;
    if (s.filters_enabled)
      for (const FilterSlotConfig& sl : c.filters.slots) {
        if (!sl.enabled) continue;
        // The servo's own discretization of the scheduled section at θ2 (FilterBankConfig::response).
        const BiquadParams p = ddscara::detail::sanitize(sl.type, sl.schedule.evaluate(theta2), sl.schedule.evaluate(theta2), f_outer);
        m.filters[static_cast<std::size_t>(m.filter_count++)] = biquad_block(discretize(sl.type, p, f_outer));
      }
    m.current_pi = pi_block(c.current_gain, c.current_integral_gain, period_);
    m.back_emf_gain = s.back_emf_decoupling ? c.back_emf_constant * robot.ratio()(a) : 0.0;
  }
  int n = 0;
  for (int a = 0; a < kNumJoints; ++a) {
    const AxisLinearModel& m = axes_[static_cast<std::size_t>(a)];
    offset_[static_cast<std::size_t>(a)] = n;
    n += m.velocity_estimator.states() + m.velocity_pi.states() + m.current_pi.states();
    for (int j = 0; j < m.filter_count; ++j) n += m.filters[static_cast<std::size_t>(j)].states();
    if (divider_ > 1) n += 2;  // held v and i_ref
  }
  state_feedback_ = s.state_feedback_enabled;  // validate(): divider 1, 20 kHz
  feedback_offset_ = n;
  if (state_feedback_) {
    StateFeedback sf(&paper_state_feedback_table());
    sf.set_posture(theta2);
    sf_A_ = sf.A();
    sf_B_ = sf.B();
    sf_L_ = sf.L();
    sf_K_ = sf.K();
    n += kStateFeedbackStates;
  }
  states_ = n;
}

AxisResponse ServoLinearModel::response(int a, double w) const {
  if (state_feedback_)
    throw ConfigError("ServoLinearModel::response: ServoConfig.state_feedback_enabled = 1 is invalid: the z-domain view "
                      "(frequency_response, bode, tune_filters) does not model the multivariable state feedback "
                      "(use closed_loop_stability)");
  const AxisLinearModel& m = axes_[static_cast<std::size_t>(a)];
  const cd jw(0.0, w);
  const cd z = std::exp(jw * period_), zo = std::exp(jw * (period_ * divider_));
  AxisResponse r;
  r.current_pi = m.current_pi.response(z);
  r.velocity = m.velocity_estimator.response(zo);
  r.velocity_pi = m.velocity_pi.response(zo);
  r.filters = m.filter_response(zo);
  // Fundamental of a sample held over the k ticks: (1/k) Σ_r z^-r = (1 - z^-k) / (k (1 - z^-1)).
  r.hold = divider_ == 1 ? cd(1.0, 0.0) : (1.0 - 1.0 / zo) / (static_cast<double>(divider_) * (1.0 - 1.0 / z));
  r.back_emf = m.back_emf_gain * r.velocity * r.hold;
  r.position_gain = m.position_gain;
  return r;
}

std::pair<cd, cd> ServoLinearModel::voltage_response(int a, double w) const {
  const AxisResponse r = response(a, w);
  const cd i_ref = -r.hold * r.filters * r.velocity_pi * (r.position_gain + r.velocity);
  return {r.current_pi * i_ref + r.back_emf, -r.current_pi};
}

JointVec<> ServoLinearModel::step(double* x, const JointVec<>& theta, const JointVec<>& current, long tick) const noexcept {
  JointVec<> u;
  const bool outer = tick % divider_ == 0;
  JointVec<> di = JointVec<>::Zero();
  Eigen::Map<StateFeedbackVec> xf(x + feedback_offset_);
  if (state_feedback_) di = -(sf_K_ * xf);
  for (int a = 0; a < kNumJoints; ++a) {
    const AxisLinearModel& m = axes_[static_cast<std::size_t>(a)];
    double* est = x + offset_[static_cast<std::size_t>(a)];
    double* pi = est + m.velocity_estimator.states();
    double* flt = pi + m.velocity_pi.states();
    for (int j = 0; j < m.filter_count; ++j) flt += m.filters[static_cast<std::size_t>(j)].states();
    double* held = flt;  // [v, i_ref] when k > 1
    double* cur = held + (divider_ > 1 ? 2 : 0);
    double v = divider_ > 1 ? held[0] : 0.0, i_ref = divider_ > 1 ? held[1] : 0.0;
    if (outer) {
      v = m.velocity_estimator.step(est, theta(a));
      const double e_v = m.position_gain * (-theta(a)) - v;
      double i = m.velocity_pi.step(pi, e_v);
      double* f = pi + m.velocity_pi.states();
      for (int j = 0; j < m.filter_count; ++j) {
        const LinearBlock& b = m.filters[static_cast<std::size_t>(j)];
        i = b.step(f, i);
        f += b.states();
      }
      i_ref = i + di(a);
      if (divider_ > 1) {
        held[0] = v;
        held[1] = i_ref;
      }
    }
    u(a) = m.current_pi.step(cur, i_ref - current(a)) + m.back_emf_gain * v;
  }
  if (state_feedback_) {
    const StateFeedbackVec xo = xf;
    xf = sf_A_ * xo + sf_B_ * current + sf_L_ * (theta - state_feedback_output(xo));
  }
  return u;
}

}  // namespace ddscara::sim
