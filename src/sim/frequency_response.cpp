// Frequency response, margins, sampled-data stability and filter placement
// (include/ddscara/sim/frequency_response.hpp).
#include <ddscara/sim/frequency_response.hpp>

#include <Eigen/Dense>
#include <Eigen/Eigenvalues>
#include <unsupported/Eigen/MatrixFunctions>

#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>
#include <sstream>

namespace ddscara::sim {

namespace {

using cd = std::complex<double>;
using I = PlantIndex;
constexpr double kTwoPi = 2.0 * std::numbers::pi;
constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

void check_args(const ServoConfig& servo, double theta2, int axis) {
  servo.validate<true>();
  if (!std::isfinite(theta2))
    throw ConfigError("frequency_response: theta2 = " + std::to_string(theta2) + " is invalid: must be finite");
  if (axis < 0 || axis >= kNumJoints)
    throw ConfigError("frequency_response: axis = " + std::to_string(axis) + " is invalid: must be 0 or 1");
}

//! Encoder outputs of the plant: θ_a = rotor angle relative to the stator (link units).
Eigen::Matrix<double, 4, kPlantStates> output_matrix(const PlantConfig& p) {
  Eigen::Matrix<double, 4, kPlantStates> C = Eigen::Matrix<double, 4, kPlantStates>::Zero();
  C(0, I::kCurrent) = 1.0;
  C(1, I::kCurrent + 1) = 1.0;
  C(2, p.joints[0].compliant ? I::kRotor0 : I::kLink0) = 1.0;
  if (p.base.enabled) C(2, I::kBase) = -1.0;
  C(3, p.joints[1].compliant ? I::kRotor1 : I::kLink1) = 1.0;
  return C;
}

//! The discrete controller pieces of one axis at one frequency.
struct AxisParts {
  cd Ci, Cv, D, F, E, Ho;
  double Kpp{0.0};
};

struct LoopAtFrequency {
  cd zoh;
  std::array<AxisParts, kNumJoints> ax;
  Eigen::Matrix<cd, 2, 2> Hi, Ht;  // plant: v -> i, v -> θ
};

using PlantFrf = Eigen::Matrix<cd, 4, kNumJoints>;

//! H(jω) = C (jωI - A)^-1 B: voltages to (currents, encoder angles); servo-independent.
PlantFrf plant_frf(const PlantLinearization& lin, const Eigen::Matrix<double, 4, kPlantStates>& C, double w) {
  const Eigen::Matrix<cd, kPlantStates, kPlantStates> M =
      cd(0.0, w) * Eigen::Matrix<cd, kPlantStates, kPlantStates>::Identity() - lin.A.cast<cd>();
  const Eigen::Matrix<cd, kPlantStates, kNumJoints> X = M.partialPivLu().solve(lin.B.cast<cd>());
  return C.cast<cd>() * X;
}

LoopAtFrequency evaluate(const ScaraModel& robot, const ServoConfig& s, const PlantLinearization& lin,
                         const Eigen::Matrix<double, 4, kPlantStates>& C, double theta2, double w, int delay,
                         const PlantFrf* cached = nullptr) {
  LoopAtFrequency L;
  const double T = 1.0 / s.current_loop_rate;
  const int k = s.outer_loop_divider;
  const double To = T * k;
  const cd jw(0.0, w);
  const cd z1 = std::exp(-jw * T), zk = std::exp(-jw * To);
  // Zero-order hold and the inverter's command delay (PlantConfig::voltage_delay_ticks).
  L.zoh = (1.0 - z1) / (jw * T) * std::exp(-jw * (T * delay));
  for (int a = 0; a < kNumJoints; ++a) {
    const AxisServoConfig& c = s.axes[static_cast<std::size_t>(a)];
    AxisParts& p = L.ax[static_cast<std::size_t>(a)];
    p.Ci = c.current_gain + c.current_integral_gain * T / (1.0 - z1);
    p.D = (1.0 - zk) / To;
    if (c.velocity_filter_cutoff > 0.0) {
      const double alpha = 1.0 - std::exp(-kTwoPi * c.velocity_filter_cutoff * To);
      p.D *= alpha / (1.0 - (1.0 - alpha) * zk);
    }
    // velocity_gain_scheduling: the servo's own scale of Kvp and Kvi at the analysed posture.
    p.Cv = velocity_gain_scale(robot, s, a, theta2) * (c.velocity_gain + c.velocity_integral_gain * To / (1.0 - zk));
    p.F = s.filters_enabled ? c.filters.response(w, theta2, s.current_loop_rate / k) : cd(1.0, 0.0);
    p.E = s.back_emf_decoupling ? c.back_emf_constant * robot.ratio()(a) * p.D : cd(0.0, 0.0);
    p.Ho = k == 1 ? cd(1.0, 0.0) : (1.0 - zk) / (static_cast<double>(k) * (1.0 - z1));
    p.Kpp = c.position_gain;
  }
  const PlantFrf H = cached ? *cached : plant_frf(lin, C, w);
  L.Hi = H.topRows<2>();
  L.Ht = H.bottomRows<2>();
  return L;
}

//! Voltage response v to a current-reference injection g (per axis), with i_ref = g + K θ.
Eigen::Matrix<cd, 2, 1> solve_voltage(const LoopAtFrequency& L, const Eigen::Matrix<cd, 2, 2>& K,
                                      const Eigen::Matrix<cd, 2, 1>& g) {
  Eigen::Matrix<cd, 2, 2> Ci = Eigen::Matrix<cd, 2, 2>::Zero(), E = Eigen::Matrix<cd, 2, 2>::Zero();
  for (int a = 0; a < 2; ++a) {
    Ci(a, a) = L.ax[static_cast<std::size_t>(a)].Ci;
    E(a, a) = L.ax[static_cast<std::size_t>(a)].E;
  }
  // v = ZOH (Ci (g + K θ - i) + E θ), θ = Ht v, i = Hi v
  const Eigen::Matrix<cd, 2, 2> A =
      Eigen::Matrix<cd, 2, 2>::Identity() - L.zoh * ((Ci * K + E) * L.Ht) + L.zoh * (Ci * L.Hi);
  return A.partialPivLu().solve(L.zoh * (Ci * g));
}

cd closed_axis_gain(const AxisParts& p) { return -p.Ho * p.F * p.Cv * (p.Kpp + p.D); }

std::vector<ResonancePeak> find_peaks(const std::vector<double>& f, const std::vector<cd>& P,
                                      const std::vector<cd>& Lv, double min_prom) {
  const std::size_t n = f.size();
  std::vector<double> g(n);
  for (std::size_t i = 0; i < n; ++i) g[i] = 20.0 * std::log10(std::abs(P[i]) * kTwoPi * f[i] + 1e-300);
  std::vector<ResonancePeak> out;
  const double half = 0.3;  // decades searched on each side for the bases
  for (std::size_t k = 1; k + 1 < n; ++k) {
    if (!(g[k] >= g[k - 1] && g[k] > g[k + 1])) continue;
    double lmin = g[k], rmin = g[k];
    for (std::size_t j = k; j-- > 0 && std::log10(f[k] / f[j]) <= half;) {
      if (g[j] > g[k]) break;
      lmin = std::min(lmin, g[j]);
    }
    for (std::size_t j = k + 1; j < n && std::log10(f[j] / f[k]) <= half; ++j) {
      if (g[j] > g[k]) break;
      rmin = std::min(rmin, g[j]);
    }
    const double prom = g[k] - std::max(lmin, rmin);
    if (prom >= min_prom) out.push_back(ResonancePeak{f[k], 20.0 * std::log10(std::abs(Lv[k])), prom});
  }
  return out;
}

//! Phase of L unwrapped along the frequency grid [rad], starting on the branch (-3π/2, π/2] at
//! f_min: a velocity loop lags by up to 180° there (PI and the inertia's integrator) or leads by up
//! to 90° (between an anti-resonance and its resonance, if f_min lies there).
std::vector<double> unwrapped_phase(const std::vector<cd>& L) {
  std::vector<double> ph(L.size());
  for (std::size_t k = 0; k < L.size(); ++k) {
    double a = std::arg(L[k]);
    if (k == 0) {
      if (a > 0.5 * std::numbers::pi) a -= kTwoPi;
    } else {
      while (a - ph[k - 1] > std::numbers::pi) a -= kTwoPi;
      while (a - ph[k - 1] < -std::numbers::pi) a += kTwoPi;
    }
    ph[k] = a;
  }
  return ph;
}

//! Phase margin of one 0 dB crossing at unwrapped phase φ [deg]: 180° + φ for a lagging loop (φ ≤ 0;
//! negative once φ < -180°, the loop has lagged past -1), 180° - φ for a leading one (φ > 0: the
//! angular distance from -1 the other way round).
double crossing_margin_deg(double phi_deg) { return phi_deg <= 0.0 ? 180.0 + phi_deg : 180.0 - phi_deg; }

//! Margins of the loop L sampled at f (FrequencyResponse's fields); returns max |1 / (1 + L)| [dB],
//! which the filter tuner scores whether or not the loop is stable.
double margins(const std::vector<double>& f, const std::vector<cd>& L, FrequencyResponse* r) {
  r->crossover_frequency = kNaN;
  r->phase_margin_deg = kNaN;
  r->gain_margin_db = std::numeric_limits<double>::infinity();
  r->crossings.clear();
  r->crossing_phase_margins_deg.clear();
  double sens = 0.0;
  for (std::size_t k = 0; k < L.size(); ++k) sens = std::max(sens, 1.0 / std::abs(1.0 + L[k]));
  const double sens_db = 20.0 * std::log10(sens);
  const std::vector<double> ph = unwrapped_phase(L);
  constexpr double kDeg = 180.0 / std::numbers::pi;
  double gm_below = std::numeric_limits<double>::infinity();  // smallest -|L| [dB] of the crossings with |L| < 1
  double lift_above = std::numeric_limits<double>::infinity();  // smallest |L| [dB] of those with |L| > 1
  for (std::size_t k = 0; k + 1 < L.size(); ++k) {
    const double m0 = std::log10(std::abs(L[k])), m1 = std::log10(std::abs(L[k + 1]));
    if ((m0 > 0.0) != (m1 > 0.0)) {
      // Phase margin at this 0 dB crossing on the phase unwrapped from f_min, so a loop that has
      // lagged past -180° (-257°, say) reads -77° (unstable), not the +77° of the principal value.
      const double w = m0 / (m0 - m1);
      r->crossings.push_back(std::pow(10.0, std::log10(f[k]) + w * (std::log10(f[k + 1]) - std::log10(f[k]))));
      r->crossing_phase_margins_deg.push_back(crossing_margin_deg((ph[k] + w * (ph[k + 1] - ph[k])) * kDeg));
    }
    // Phase crossings of -180° (mod 360°): the gain could rise by 1/|L| there if |L| < 1, and must
    // fall by |L| to bring this crossing onto -1 if |L| > 1.
    const double c0 = std::floor((ph[k] + std::numbers::pi) / kTwoPi), c1 = std::floor((ph[k + 1] + std::numbers::pi) / kTwoPi);
    if (c0 != c1) {
      const double target = std::max(c0, c1) * kTwoPi - std::numbers::pi;
      const double w = (target - ph[k]) / (ph[k + 1] - ph[k]);
      const double mag_db = 20.0 * (m0 + w * (m1 - m0));  // interpolated in dB
      if (mag_db < 0.0) gm_below = std::min(gm_below, -mag_db);
      else lift_above = std::min(lift_above, mag_db);
    }
  }
  for (std::size_t c = 0; c < r->crossings.size(); ++c)
    if (!(r->crossing_phase_margins_deg[c] >= r->phase_margin_deg)) {  // first of the smallest (NaN start)
      r->phase_margin_deg = r->crossing_phase_margins_deg[c];
      r->crossover_frequency = r->crossings[c];
    }
  const bool unstable = r->phase_margin_deg < 0.0;
  // Unstable: the negative margin, the gain change that brings the nearest -180° crossing with
  // |L| > 1 onto -1 (-inf if the phase never crosses -180° there).
  r->gain_margin_db = unstable ? -lift_above : gm_below;
  r->peak_sensitivity_db = unstable ? kNaN : sens_db;  // sensitivity of an unstable loop means nothing
  return sens_db;
}

}  // namespace

namespace {

//! The options of frequency_response() against their documented ranges and kMaxFrequencyPoints
//! (before anything is allocated). Throws ConfigError naming the option, the value and the limit.
void check_frequency_options(const FrequencyResponseOptions& opt, double current_loop_rate) {
  const auto fail = [](const std::string& field, double v, const std::string& limit) {
    std::ostringstream m;
    m.precision(12);
    m << "frequency_response: " << field << " = " << v << " is invalid: must be " << limit;
    throw ConfigError(m.str());
  };
  if (!(std::isfinite(opt.min_prominence_db) && opt.min_prominence_db >= 0.0))
    fail("min_prominence_db", opt.min_prominence_db, ">= 0 dB");
  if (!opt.frequencies.empty()) {
    const std::size_t n = opt.frequencies.size();
    if (n < 2) fail("len(frequencies)", static_cast<double>(n), ">= 2 (margins need neighbouring points)");
    if (n > static_cast<std::size_t>(kMaxFrequencyPoints))
      fail("len(frequencies)", static_cast<double>(n), "<= kMaxFrequencyPoints = " + std::to_string(kMaxFrequencyPoints));
    for (std::size_t k = 0; k < n; ++k) {
      const double f = opt.frequencies[k];
      if (!(std::isfinite(f) && f > 0.0)) fail("frequencies[" + std::to_string(k) + "]", f, "> 0 Hz and finite");
      if (k > 0 && !(f > opt.frequencies[k - 1])) {
        std::ostringstream lim;
        lim.precision(12);
        lim << "> frequencies[" << k - 1 << "] = " << opt.frequencies[k - 1] << " Hz (sorted, strictly increasing)";
        fail("frequencies[" + std::to_string(k) + "]", f, lim.str());
      }
    }
    return;
  }
  if (!(std::isfinite(opt.f_min) && opt.f_min > 0.0)) fail("f_min", opt.f_min, "> 0 Hz and finite");
  if (!(std::isfinite(opt.f_max) && opt.f_max >= 0.0)) fail("f_max", opt.f_max, ">= 0 Hz (0 = 0.45 f_cur) and finite");
  const double fmax = opt.f_max > 0.0 ? opt.f_max : 0.45 * current_loop_rate;
  if (!(fmax > opt.f_min)) {
    std::ostringstream lim;
    lim.precision(12);
    lim << "> f_min = " << opt.f_min << " Hz";
    fail(opt.f_max > 0.0 ? "f_max" : "f_max (0: 0.45 f_cur)", fmax, lim.str());
  }
  if (opt.points < 2) fail("points", opt.points, ">= 2 (margins need neighbouring points)");
  if (opt.points > kMaxFrequencyPoints) fail("points", opt.points, "<= kMaxFrequencyPoints = " + std::to_string(kMaxFrequencyPoints));
}

//! frequency_response() on a given linearization (the filter tuner reuses one per posture).
FrequencyResponse response_on(const ScaraModel& robot, const ServoConfig& servo, const PlantConfig& plant_cfg,
                              const PlantLinearization& lin, double theta2, int axis,
                              const FrequencyResponseOptions& opt, bool closed_loop,
                              const std::vector<PlantFrf>* cache = nullptr, bool other_axis_closed = true,
                              double* raw_peak_sensitivity_db = nullptr) {
  const auto C = output_matrix(plant_cfg);
  FrequencyResponse r;
  r.theta2 = theta2;
  r.axis = axis;
  r.mode_frequencies.assign(lin.mode_frequencies.data(), lin.mode_frequencies.data() + lin.mode_frequencies.size());
  check_frequency_options(opt, servo.current_loop_rate);
  if (!opt.frequencies.empty()) {
    r.frequency = opt.frequencies;
  } else {
    const double fmax = opt.f_max > 0.0 ? opt.f_max : 0.45 * servo.current_loop_rate;
    r.frequency.reserve(static_cast<std::size_t>(opt.points));
    for (int k = 0; k < opt.points; ++k)
      r.frequency.push_back(opt.f_min * std::pow(fmax / opt.f_min, static_cast<double>(k) / (opt.points - 1)));
  }
  const int b = 1 - axis;
  const bool use_cache = cache != nullptr && cache->size() == r.frequency.size();
  for (std::size_t kf = 0; kf < r.frequency.size(); ++kf) {
    if (kf % kCancelPollPoints == 0) poll_cancel(opt.cancel, "frequency_response");
    const double f = r.frequency[kf];
    const LoopAtFrequency L = evaluate(robot, servo, lin, C, theta2, kTwoPi * f, plant_cfg.voltage_delay_ticks,
                                       use_cache ? &(*cache)[kf] : nullptr);
    const AxisParts& pa = L.ax[static_cast<std::size_t>(axis)];
    // Open loop: axis b closed, axis a's velocity loop broken at its current reference.
    Eigen::Matrix<cd, 2, 2> K = Eigen::Matrix<cd, 2, 2>::Zero();
    if (other_axis_closed) K(b, b) = closed_axis_gain(L.ax[static_cast<std::size_t>(b)]);
    Eigen::Matrix<cd, 2, 1> g = Eigen::Matrix<cd, 2, 1>::Zero();
    g(axis) = 1.0;
    const Eigen::Matrix<cd, 2, 1> v = solve_voltage(L, K, g);
    const cd theta_a = (L.Ht * v)(axis);
    const cd P = pa.D * theta_a;
    r.plant.push_back(P);
    r.open_loop.push_back(pa.Ho * pa.F * pa.Cv * P);
    r.filters.push_back(pa.F);
    if (!closed_loop) continue;
    // Closed loop: both axes closed, reference on axis a.
    K(axis, axis) = closed_axis_gain(pa);
    Eigen::Matrix<cd, 2, 1> gr = Eigen::Matrix<cd, 2, 1>::Zero();
    gr(axis) = pa.Ho * pa.F * pa.Cv * pa.Kpp;
    const Eigen::Matrix<cd, 2, 1> vr = solve_voltage(L, K, gr);
    r.closed_loop.push_back((L.Ht * vr)(axis));
  }
  const double sens_db = margins(r.frequency, r.open_loop, &r);
  if (raw_peak_sensitivity_db != nullptr) *raw_peak_sensitivity_db = sens_db;
  r.peaks = find_peaks(r.frequency, r.plant, r.open_loop, opt.min_prominence_db);
  return r;
}

}  // namespace

FrequencyResponse frequency_response(const ScaraModel& robot, const ServoConfig& servo, const PlantConfig& plant_cfg,
                                     double theta2, int axis, const FrequencyResponseOptions& opt) {
  check_args(servo, theta2, axis);
  Plant plant(robot, plant_cfg);
  const PlantLinearization lin = plant.linearize(JointVec<>(0.0, theta2));
  return response_on(robot, servo, plant_cfg, lin, theta2, axis, opt, true);
}

// ---- sampled-data stability --------------------------------------------------------------------

namespace {

//! StabilityResult::modes and the slowest / least-damped summaries from the eigenvalues z of the
//! transition matrix over one tick T: s = ln(z) / T (principal branch), f = |s| / 2π, ζ = -Re(s) / |s|.
void fill_modes(const Eigen::VectorXcd& ev, double T, StabilityResult* res) {
  for (Eigen::Index i = 0; i < ev.size(); ++i) {
    const cd z = ev(i);
    if (!(std::abs(z) > 0.0)) continue;  // the delay line's dead-beat eigenvalues
    const bool negative_real = z.imag() == 0.0 && z.real() < 0.0;
    if (!(z.imag() > 0.0) && !negative_real) continue;  // one of each conjugate pair; real z > 0 does not ring
    const cd sp = std::log(z) / T;
    // A pair split off the real axis by rounding only (|Im s| ~ 1e-6 |s|) does not ring either.
    if (!negative_real && std::abs(sp.imag()) <= 1e-6 * std::abs(sp)) continue;
    res->modes.push_back(ClosedLoopMode{z, std::abs(sp) / kTwoPi, -sp.real() / std::abs(sp), std::abs(sp.imag()) / kTwoPi});
  }
  std::sort(res->modes.begin(), res->modes.end(),
            [](const ClosedLoopMode& a, const ClosedLoopMode& b) { return a.damped_frequency < b.damped_frequency; });
  if (res->modes.empty()) return;
  res->slowest_mode_frequency = res->modes.front().frequency;
  res->slowest_mode_damping_ratio = res->modes.front().damping_ratio;
  const auto least = std::min_element(res->modes.begin(), res->modes.end(), [](const ClosedLoopMode& a, const ClosedLoopMode& b) {
    return a.damping_ratio < b.damping_ratio;
  });
  res->least_damped_mode_frequency = least->frequency;
  res->least_damped_mode_damping_ratio = least->damping_ratio;
}

//! closed_loop_stability() on a given linearization.
StabilityResult stability_on(const ScaraModel& robot, const ServoConfig& s, const PlantConfig& plant_cfg,
                             const PlantLinearization& lin, double theta2, const CancelHook& cancel = {}) {
  poll_cancel(cancel, "closed_loop_stability");
  const double T = 1.0 / s.current_loop_rate;
  // Exact ZOH discretization: exp([[A, B], [0, 0]] T).
  Eigen::Matrix<double, kPlantStates + 2, kPlantStates + 2> Mc = Eigen::Matrix<double, kPlantStates + 2, kPlantStates + 2>::Zero();
  Mc.topLeftCorner<kPlantStates, kPlantStates>() = lin.A * T;
  Mc.topRightCorner<kPlantStates, 2>() = lin.B * T;
  const Eigen::Matrix<double, kPlantStates + 2, kPlantStates + 2> Md = Mc.exp();
  const PlantMatrix Ad = Md.topLeftCorner<kPlantStates, kPlantStates>();
  const Eigen::Matrix<double, kPlantStates, 2> Bd = Md.topRightCorner<kPlantStates, 2>();
  const auto C = output_matrix(plant_cfg);

  // Controller state layout per axis: [ci, pprev, vf, vi, (w1, w2) x kMaxFilters].
  // Then per axis the inverter's delay line [u(k-1), ..., u(k-kMaxVoltageDelayTicks)].
  constexpr int kPerAxis = 4 + 2 * kMaxFilters;
  constexpr int kDelayBase = kPlantStates + 2 * kPerAxis;
  constexpr int n = kDelayBase + 2 * kMaxVoltageDelayTicks;
  const int delay = plant_cfg.voltage_delay_ticks;
  const double fo = s.current_loop_rate;
  std::array<std::array<DigitalBiquad, kMaxFilters>, kNumJoints> coeffs{};
  std::array<std::array<bool, kMaxFilters>, kNumJoints> on{};
  // velocity_gain_scheduling: Kvp, Kvi scaled as Servo::step scales them at this posture.
  const JointVec<> gain_scale(velocity_gain_scale(robot, s, 0, theta2), velocity_gain_scale(robot, s, 1, theta2));
  for (int a = 0; a < kNumJoints; ++a)
    for (int j = 0; j < kMaxFilters; ++j) {
      const FilterSlotConfig& sl = s.axes[static_cast<std::size_t>(a)].filters.slots[static_cast<std::size_t>(j)];
      on[static_cast<std::size_t>(a)][static_cast<std::size_t>(j)] = s.filters_enabled && sl.enabled;
      if (sl.enabled) {
        const BiquadParams p0 = sl.schedule.evaluate(theta2);
        coeffs[static_cast<std::size_t>(a)][static_cast<std::size_t>(j)] = discretize(sl.type, ddscara::detail::sanitize(sl.type, p0, p0, fo), fo);
      }
    }
  const auto step = [&](const Eigen::Matrix<double, n, 1>& z) {
    Eigen::Matrix<double, n, 1> zn = z;
    const PlantState x = z.head<kPlantStates>();
    const Eigen::Matrix<double, 4, 1> y = C * x;
    Eigen::Vector2d u;
    for (int a = 0; a < kNumJoints; ++a) {
      const AxisServoConfig& c = s.axes[static_cast<std::size_t>(a)];
      const int o = kPlantStates + a * kPerAxis;
      const double th = y(2 + a), cur = y(a);
      const double v_raw = (th - z(o + 1)) / T;
      zn(o + 1) = th;
      double v = v_raw;
      if (c.velocity_filter_cutoff > 0.0) {
        const double alpha = 1.0 - std::exp(-kTwoPi * c.velocity_filter_cutoff * T);
        v = z(o + 2) + alpha * (v_raw - z(o + 2));
        zn(o + 2) = v;
      }
      const double e_v = c.position_gain * (-th) - v;
      zn(o + 3) = z(o + 3) + gain_scale(a) * c.velocity_integral_gain * e_v * T;
      double xin = gain_scale(a) * c.velocity_gain * e_v + zn(o + 3);
      for (int j = 0; j < kMaxFilters; ++j) {
        if (!on[static_cast<std::size_t>(a)][static_cast<std::size_t>(j)]) continue;
        const DigitalBiquad& d = coeffs[static_cast<std::size_t>(a)][static_cast<std::size_t>(j)];
        const int wi = o + 4 + 2 * j;
        const double w = xin - d.a1 * z(wi) - d.a2 * z(wi + 1);
        xin = d.b0 * w + d.b1 * z(wi) + d.b2 * z(wi + 1);
        zn(wi + 1) = z(wi);
        zn(wi) = w;
      }
      const double e_i = xin - cur;
      zn(o) = z(o) + c.current_integral_gain * e_i * T;
      u(a) = c.current_gain * e_i + zn(o) + (s.back_emf_decoupling ? c.back_emf_constant * robot.ratio()(a) * v : 0.0);
    }
    Eigen::Vector2d applied = u;
    if (delay > 0) {
      for (int a = 0; a < kNumJoints; ++a) {
        const int dl = kDelayBase + a * kMaxVoltageDelayTicks;
        applied(a) = z(dl + delay - 1);
        for (int j = delay - 1; j > 0; --j) zn(dl + j) = z(dl + j - 1);
        zn(dl) = u(a);
      }
    }
    zn.head<kPlantStates>() = Ad * x + Bd * applied;
    return zn;
  };
  Eigen::Matrix<double, n, n> Phi;
  for (int j = 0; j < n; ++j) Phi.col(j) = step(Eigen::Matrix<double, n, 1>::Unit(j));
  // Keep the states that take part (slaved / disabled ones only carry eigenvalues at 1 or 0).
  std::vector<int> keep;
  for (int i = 0; i < kPlantStates; ++i) {
    if (!plant_cfg.base.enabled && (i == I::kBase || i == I::kVel + I::kBase)) continue;
    if (!plant_cfg.joints[0].compliant && (i == I::kRotor0 || i == I::kVel + I::kRotor0)) continue;
    if (!plant_cfg.joints[1].compliant && (i == I::kRotor1 || i == I::kVel + I::kRotor1)) continue;
    keep.push_back(i);
  }
  for (int a = 0; a < kNumJoints; ++a) {
    const int o = kPlantStates + a * kPerAxis;
    keep.push_back(o);
    keep.push_back(o + 1);
    if (s.axes[static_cast<std::size_t>(a)].velocity_filter_cutoff > 0.0) keep.push_back(o + 2);
    keep.push_back(o + 3);
    for (int j = 0; j < kMaxFilters; ++j)
      if (on[static_cast<std::size_t>(a)][static_cast<std::size_t>(j)]) {
        keep.push_back(o + 4 + 2 * j);
        keep.push_back(o + 5 + 2 * j);
      }
  }
  for (int a = 0; a < kNumJoints; ++a)
    for (int j = 0; j < delay; ++j) keep.push_back(kDelayBase + a * kMaxVoltageDelayTicks + j);
  Eigen::MatrixXd P(keep.size(), keep.size());
  for (std::size_t r = 0; r < keep.size(); ++r)
    for (std::size_t c = 0; c < keep.size(); ++c) P(static_cast<Eigen::Index>(r), static_cast<Eigen::Index>(c)) = Phi(keep[r], keep[c]);
  poll_cancel(cancel, "closed_loop_stability");
  const Eigen::VectorXcd ev = P.eigenvalues();
  StabilityResult res;
  Eigen::Index imax = 0;
  res.spectral_radius = ev.cwiseAbs().maxCoeff(&imax);
  res.stable = res.spectral_radius < 1.0;
  res.dominant_frequency = std::abs(std::arg(ev(imax))) / (kTwoPi * T);
  fill_modes(ev, T, &res);
  return res;
}

}  // namespace

StabilityResult closed_loop_stability(const ScaraModel& robot, const ServoConfig& s, const PlantConfig& plant_cfg,
                                      double theta2, const CancelHook& cancel) {
  check_args(s, theta2, 0);
  if (s.outer_loop_divider != 1)
    throw ConfigError("closed_loop_stability: ServoConfig.outer_loop_divider = " + std::to_string(s.outer_loop_divider) +
                      " is invalid: must be 1 for this analysis");
  Plant plant(robot, plant_cfg);
  return stability_on(robot, s, plant_cfg, plant.linearize(JointVec<>(0.0, theta2)), theta2, cancel);
}

// ---- filter placement ----------------------------------------------------------------------------

namespace {

//! One posture of the tuning grid: the plant linearized once.
struct GridPoint {
  double theta2{0.0};
  PlantLinearization lin;
  std::vector<PlantFrf> frf;  ///< at the evaluation frequencies
};

//! Worst case over the grid of one candidate servo: peak sensitivity and phase margin per axis, the
//! largest spectral radius of the sampled-data loop (NaN when outer_loop_divider != 1).
struct GridScore {
  std::array<double, kNumJoints> peak_sensitivity_db{{0.0, 0.0}};
  std::array<double, kNumJoints> phase_margin_deg{{std::numeric_limits<double>::infinity(),
                                                   std::numeric_limits<double>::infinity()}};
  double spectral_radius{kNaN};
  bool stable{true};
  //! What the shape search minimizes: sum over axes of the worst peak sensitivity [dB], plus a
  //! penalty that ranks every unstable candidate behind every stable one (and, when the spectral
  //! radius is known — outer_loop_divider 1 — the less unstable first).
  double cost() const {
    double c = peak_sensitivity_db[0] + peak_sensitivity_db[1];
    if (!stable) c += 1e3 * (1.0 + (std::isfinite(spectral_radius) ? spectral_radius : 1.0));
    return c;
  }
};

GridScore score(const ScaraModel& robot, const ServoConfig& servo, const PlantConfig& plant,
                const std::vector<GridPoint>& grid, const FrequencyResponseOptions& fo) {
  GridScore sc;
  const bool exact = servo.outer_loop_divider == 1;
  if (exact) sc.spectral_radius = 0.0;
  for (const GridPoint& g : grid) {
    if (exact) {
      const StabilityResult st = stability_on(robot, servo, plant, g.lin, g.theta2, fo.cancel);
      sc.spectral_radius = std::max(sc.spectral_radius, st.spectral_radius);
      if (!st.stable) sc.stable = false;
    }
    for (int a = 0; a < kNumJoints; ++a) {
      double sens_db = 0.0;  // scored for unstable candidates too (ranks them among themselves)
      const FrequencyResponse fr = response_on(robot, servo, plant, g.lin, g.theta2, a, fo, false, &g.frf, true, &sens_db);
      const auto u = static_cast<std::size_t>(a);
      sc.peak_sensitivity_db[u] = std::max(sc.peak_sensitivity_db[u], sens_db);
      const double pm = std::isfinite(fr.phase_margin_deg) ? fr.phase_margin_deg : 180.0;
      sc.phase_margin_deg[u] = std::min(sc.phase_margin_deg[u], pm);
      if (!exact && pm <= 0.0) sc.stable = false;
    }
  }
  return sc;
}

//! A slot shape: ωp = kappa ωz, damping ratios ξz, ξp; kappa = 0 means "no filter".
struct Shape {
  double kappa{0.0}, xz{0.0}, xp{0.0};
};

std::vector<Shape> candidate_shapes(const TuneFiltersOptions& opt) {
  std::vector<Shape> c{Shape{}};
  const double depth = std::pow(10.0, -opt.depth_db / 20.0);
  for (double xp : opt.candidate_pole_damping) {
    if (!(xp >= opt.min_width)) continue;
    c.push_back(Shape{1.0, xp * depth, xp});  // notch of depth_db
    for (double k : opt.candidate_pole_ratio)
      for (double xz : opt.candidate_zero_damping) c.push_back(Shape{k, xz, xp});
  }
  return c;
}

void set_slot(FilterSlotConfig& slot, const std::vector<double>& theta2, const std::vector<double>& w_res, const Shape& sh) {
  if (sh.kappa <= 0.0) {
    slot.enabled = false;
    return;
  }
  std::vector<ScheduleKnot> knots;
  for (std::size_t g = 0; g < theta2.size(); ++g)
    knots.push_back(ScheduleKnot{theta2[g], BiquadParams{w_res[g], sh.xz, sh.kappa * w_res[g], sh.xp}});
  slot.enabled = true;
  slot.type = FilterType::Biquad;
  slot.schedule = PostureSchedule::pchip(knots);
}

}  // namespace

TunedFilters tune_filters(const ScaraModel& robot, const ServoConfig& base, const PlantConfig& plant,
                          const TuneFiltersOptions& opt) {
  base.validate<true>();
  plant.validate<true>();
  if (opt.max_filters < 1 || opt.max_filters > kMaxFilters - 1)
    throw ConfigError("tune_filters: max_filters = " + std::to_string(opt.max_filters) + " is invalid: must be in [1, " +
                      std::to_string(kMaxFilters - 1) + "]");
  if (!(std::isfinite(opt.depth_db) && opt.depth_db > 0.0))
    throw ConfigError("tune_filters: depth_db = " + std::to_string(opt.depth_db) + " is invalid: must be > 0 dB");
  if (!(std::isfinite(opt.min_width) && opt.min_width > 0.0))
    throw ConfigError("tune_filters: min_width = " + std::to_string(opt.min_width) + " is invalid: must be > 0");
  if (!(std::isfinite(opt.min_frequency) && opt.min_frequency >= 0.0))
    throw ConfigError("tune_filters: min_frequency = " + std::to_string(opt.min_frequency) +
                      " is invalid: must be >= 0 Hz");
  if (!(std::isfinite(opt.min_prominence_db) && opt.min_prominence_db >= 0.0))
    throw ConfigError("tune_filters: min_prominence_db = " + std::to_string(opt.min_prominence_db) +
                      " is invalid: must be >= 0 dB");
  if (!(std::isfinite(opt.antiresonance_damping) && opt.antiresonance_damping > 0.0))
    throw ConfigError("tune_filters: antiresonance_damping = " + std::to_string(opt.antiresonance_damping) +
                      " is invalid: must be > 0");
  if (opt.passes < 1 || opt.passes > 10)
    throw ConfigError("tune_filters: passes = " + std::to_string(opt.passes) + " is invalid: must be in [1, 10]");
  if (opt.evaluation_points < 50 || opt.evaluation_points > 20000)
    throw ConfigError("tune_filters: evaluation_points = " + std::to_string(opt.evaluation_points) +
                      " is invalid: must be in [50, 20000]");
  const auto check_list = [](const std::vector<double>& v, const char* name, double lo, double hi) {
    for (double x : v)
      if (!(std::isfinite(x) && x > lo && x <= hi))
        throw ConfigError(std::string("tune_filters: ") + name + " contains " + std::to_string(x) + ": must be in (" +
                          std::to_string(lo) + ", " + std::to_string(hi) + "]");
  };
  check_list(opt.candidate_pole_ratio, "candidate_pole_ratio", 0.0, 1.0);
  check_list(opt.candidate_pole_damping, "candidate_pole_damping", 0.0, 10.0);
  check_list(opt.candidate_zero_damping, "candidate_zero_damping", 0.0, 10.0);
  if (opt.optimize_shape &&
      std::none_of(opt.candidate_pole_damping.begin(), opt.candidate_pole_damping.end(),
                   [&](double x) { return x >= opt.min_width; }))
    throw ConfigError("tune_filters: candidate_pole_damping has no value >= min_width = " +
                      std::to_string(opt.min_width) + ": the search would have no filter to try");
  if (opt.optimize_shape && (opt.candidate_pole_ratio.empty() || opt.candidate_zero_damping.empty()))
    throw ConfigError("tune_filters: candidate_pole_ratio and candidate_zero_damping must not be empty");
  {
    // Sizes in floating point: the product of three user-sized lists can overflow an int.
    const double shapes = 1.0 + static_cast<double>(opt.candidate_pole_damping.size()) *
                                    (1.0 + static_cast<double>(opt.candidate_pole_ratio.size()) *
                                               static_cast<double>(opt.candidate_zero_damping.size()));
    if (opt.optimize_shape && shapes > kMaxTunerCandidates)
      throw ConfigError("tune_filters: candidate shapes = " + std::to_string(static_cast<long long>(shapes)) +
                        " (1 + |candidate_pole_damping| (1 + |candidate_pole_ratio| |candidate_zero_damping|)) is "
                        "invalid: must be <= kMaxTunerCandidates = " + std::to_string(kMaxTunerCandidates));
  }
  TunedFilters out;
  out.servo = base;
  std::vector<double> grid = opt.theta2_grid;
  if (grid.empty()) {
    const double lo = robot.params().joints[1].position_min, hi = robot.params().joints[1].position_max;
    for (int k = 0; k < 9; ++k) grid.push_back(lo + (hi - lo) * k / 8.0);
  }
  for (double th : grid)
    if (!std::isfinite(th))
      throw ConfigError("tune_filters: theta2_grid contains " + std::to_string(th) + ": must be finite");
  std::sort(grid.begin(), grid.end());
  if (std::adjacent_find(grid.begin(), grid.end()) != grid.end())
    throw ConfigError("tune_filters: theta2_grid contains a posture twice: postures must be distinct");
  if (grid.size() > static_cast<std::size_t>(kMaxScheduleKnots))
    throw ConfigError("tune_filters: theta2_grid has " + std::to_string(grid.size()) + " points: must be <= " +
                      std::to_string(kMaxScheduleKnots));
  out.theta2_grid = grid;
  const double f_outer = base.current_loop_rate / base.outer_loop_divider;
  const double f_cap = 0.9 * kMaxFilterFrequencyRatio * f_outer;
  FrequencyResponseOptions fo;
  fo.f_max = std::min(0.45 * base.current_loop_rate, f_cap);
  fo.points = 1500;
  fo.min_prominence_db = opt.min_prominence_db;
  fo.cancel = opt.cancel;  // polled inside every response and stability evaluation
  ServoConfig probe = base;
  probe.filters_enabled = false;
  const std::size_t nf = static_cast<std::size_t>(opt.max_filters);
  out.peak_frequencies.assign(kNumJoints, std::vector<std::vector<double>>(grid.size(), std::vector<double>(nf, kNaN)));
  Plant plant_model(robot, plant);
  std::vector<GridPoint> points;
  for (double th : grid) points.push_back(GridPoint{th, plant_model.linearize(JointVec<>(0.0, th)), {}});

  // 1. Resonance peaks of each axis at every posture (filters off), tracked by frequency rank (postures
  // with fewer peaks: by nearest frequency, below).
  // par[a][g][slot] = (ωz, ξz, ξp, ωp) of the heuristic shapes; tracks[a][slot][g] = ω_r.
  std::array<std::vector<std::vector<std::array<double, 4>>>, kNumJoints> par;
  for (int a = 0; a < kNumJoints; ++a) {
    auto& pa = par[static_cast<std::size_t>(a)];
    pa.assign(grid.size(), std::vector<std::array<double, 4>>(nf, {kNaN, kNaN, kNaN, kNaN}));
    std::vector<std::size_t> found(grid.size(), 0);  // peaks found at each posture
    for (std::size_t g = 0; g < grid.size(); ++g) {
      // The other axis under its current loop only: with the filters off its own velocity loop may
      // be unstable (the paper elbow's is), and an unstable loop has no steady-state response.
      const FrequencyResponse fr = response_on(robot, probe, plant, points[g].lin, grid[g], a, fo, false, nullptr, false);
      std::vector<ResonancePeak> pk;
      for (const auto& p : fr.peaks)
        if (p.frequency >= opt.min_frequency && p.frequency < f_cap) pk.push_back(p);
      std::sort(pk.begin(), pk.end(), [](const auto& x, const auto& y) { return x.prominence_db > y.prominence_db; });
      if (pk.size() > nf) pk.resize(nf);
      std::sort(pk.begin(), pk.end(), [](const auto& x, const auto& y) { return x.frequency < y.frequency; });
      for (std::size_t r = 0; r < pk.size(); ++r) {
        // Half-power width of the peak on |P| ω: ζ ≈ Δf / (2 f).
        const double f0 = pk[r].frequency;
        const auto it = std::lower_bound(fr.frequency.begin(), fr.frequency.end(), f0);
        const std::size_t k0 = static_cast<std::size_t>(it - fr.frequency.begin());
        const auto gdb = [&](std::size_t k) { return 20.0 * std::log10(std::abs(fr.plant[k]) * kTwoPi * fr.frequency[k]); };
        const double top = gdb(std::min(k0, fr.frequency.size() - 1));
        std::size_t lo = k0, hi = k0;
        while (lo > 0 && gdb(lo) > top - 3.0) --lo;
        while (hi + 1 < fr.frequency.size() && gdb(hi) > top - 3.0) ++hi;
        const double zeta = 0.5 * (fr.frequency[hi] - fr.frequency[lo]) / f0;
        const double xp = std::max(opt.min_width, 3.0 * zeta);
        const double xz = xp * std::pow(10.0, -opt.depth_db / 20.0);
        pa[g][r] = {kTwoPi * f0, xz, xp, kTwoPi * f0};
        if (opt.compensate_antiresonance) {
          // Anti-resonance: the minimum of |P| ω within half a decade below the peak.
          std::size_t kmin = k0;
          for (std::size_t j = k0; j-- > 0 && std::log10(f0 / fr.frequency[j]) <= 0.5;)
            if (gdb(j) < gdb(kmin)) kmin = j;
          if (kmin < k0 && top - gdb(kmin) >= 3.0 && fr.frequency[kmin] < f0)
            pa[g][r] = {kTwoPi * f0, std::max(2.0 * zeta, 0.05), opt.antiresonance_damping, kTwoPi * fr.frequency[kmin]};
        }
        out.peak_frequencies[static_cast<std::size_t>(a)][g][r] = f0;
      }
      found[g] = pk.size();
    }
    // Postures with fewer peaks than the most found anywhere: each peak goes to the track whose
    // frequency is nearest (in log) at the nearest posture (in θ2) where the most peaks were found —
    // not by rank, and not following the sweep direction, so that a symmetric plant (θ2 -> -θ2)
    // gets a symmetric assignment (a lone elbow peak at -150° joins the same track as at +150°).
    const std::size_t most = *std::max_element(found.begin(), found.end());
    const auto ranked = pa;
    for (std::size_t g = 0; g < grid.size(); ++g) {
      if (found[g] == most) continue;
      std::size_t ref = g;
      double ref_dist = std::numeric_limits<double>::infinity();
      for (std::size_t h = 0; h < grid.size(); ++h)
        if (found[h] == most && std::abs(grid[h] - grid[g]) < ref_dist) {
          ref_dist = std::abs(grid[h] - grid[g]);
          ref = h;
        }
      std::vector<std::array<double, 4>> re(nf, {kNaN, kNaN, kNaN, kNaN});
      std::vector<bool> used(nf, false);
      for (std::size_t r = 0; r < found[g]; ++r) {
        std::size_t best = 0;
        double bd = std::numeric_limits<double>::infinity();
        for (std::size_t q = 0; q < most; ++q) {
          const double d = std::abs(std::log(ranked[g][r][0] / ranked[ref][q][0]));
          if (!used[q] && d < bd) {
            bd = d;
            best = q;
          }
        }
        used[best] = true;
        re[best] = ranked[g][r];
      }
      pa[g] = re;
      for (std::size_t q = 0; q < nf; ++q) out.peak_frequencies[static_cast<std::size_t>(a)][g][q] = pa[g][q][0] / kTwoPi;
    }
    // Postures where a slot's peak was not found take the nearest posture where it was.
    for (std::size_t r = 0; r < nf; ++r) {
      const auto orig = pa;
      for (std::size_t g = 0; g < grid.size(); ++g) {
        if (std::isfinite(orig[g][r][0])) continue;
        double bd = std::numeric_limits<double>::infinity();
        for (std::size_t h = 0; h < grid.size(); ++h)
          if (std::isfinite(orig[h][r][0]) && std::abs(grid[h] - grid[g]) < bd) {
            bd = std::abs(grid[h] - grid[g]);
            pa[g][r] = orig[h][r];
          }
      }
    }
  }

  // 2. The banks: the base's low-pass (kept in slot 0), then one slot per tracked peak.
  struct Slot {
    std::size_t axis, index;     // bank slot
    std::vector<double> w_res;   // the track's resonance at each grid posture [rad/s]
    std::size_t track;
  };
  std::vector<Slot> slots;
  for (std::size_t u = 0; u < static_cast<std::size_t>(kNumJoints); ++u) {
    FilterBankConfig& bank = out.servo.axes[u].filters;
    FilterBankConfig fresh;
    std::size_t index = 0;
    if (opt.keep_low_pass && bank.slots[0].enabled && bank.slots[0].type == FilterType::LowPass) {
      fresh.slots[0] = bank.slots[0];
      index = 1;
    }
    bank = fresh;
    for (std::size_t r = 0; r < nf && index < static_cast<std::size_t>(kMaxFilters); ++r) {
      if (!std::isfinite(par[u][0][r][0])) continue;  // filled: finite everywhere or nowhere
      Slot sl{u, index++, std::vector<double>(grid.size()), r};
      for (std::size_t g = 0; g < grid.size(); ++g) sl.w_res[g] = par[u][g][r][0];
      slots.push_back(std::move(sl));
    }
  }
  out.servo.filters_enabled = true;
  // The evaluation frequencies and the plant's response there, once per posture.
  fo.points = opt.evaluation_points;
  fo.f_min = 2.0;
  fo.frequencies.clear();
  for (int k = 0; k < fo.points; ++k)
    fo.frequencies.push_back(fo.f_min * std::pow(fo.f_max / fo.f_min, static_cast<double>(k) / (fo.points - 1)));
  {
    const auto C = output_matrix(plant);
    for (GridPoint& g : points) {
      poll_cancel(opt.cancel, "tune_filters");
      for (double f : fo.frequencies) g.frf.push_back(plant_frf(g.lin, C, kTwoPi * f));
    }
  }

  if (!opt.optimize_shape) {
    // Heuristic shapes from the peak widths (step 1).
    for (const Slot& sl : slots) {
      std::vector<ScheduleKnot> knots;
      for (std::size_t g = 0; g < grid.size(); ++g) {
        const auto& p = par[sl.axis][g][sl.track];
        knots.push_back(ScheduleKnot{grid[g], BiquadParams{p[0], p[1], p[3], p[2]}});
      }
      FilterSlotConfig& fs = out.servo.axes[sl.axis].filters.slots[sl.index];
      fs.enabled = true;
      fs.type = FilterType::Biquad;
      fs.schedule = PostureSchedule::pchip(knots);
    }
  } else {
    // 3. Shape search: one shape per slot for all postures (ωz follows the resonance, so the
    // schedule stays smooth), greedy best improvement over all (slot, shape) changes.
    const std::vector<Shape> shapes = candidate_shapes(opt);
    // Greedy best improvement: each step applies the single (slot, shape) change that lowers the
    // cost most, so a slot is never shaped while another axis is still unstable for another reason.
    double cost = score(robot, out.servo, plant, points, fo).cost();
    const int max_steps = opt.passes * static_cast<int>(slots.size());
    for (int step = 0; step < max_steps; ++step) {
      double best_cost = cost;
      std::size_t best_slot = slots.size();
      FilterSlotConfig best_config;
      for (std::size_t q = 0; q < slots.size(); ++q) {
        FilterSlotConfig& slot = out.servo.axes[slots[q].axis].filters.slots[slots[q].index];
        const FilterSlotConfig current = slot;
        for (const Shape& sh : shapes) {
          set_slot(slot, grid, slots[q].w_res, sh);
          const double c = score(robot, out.servo, plant, points, fo).cost();
          if (c < best_cost - 1e-6) {
            best_cost = c;
            best_slot = q;
            best_config = slot;
          }
        }
        slot = current;
      }
      if (best_slot == slots.size()) break;
      out.servo.axes[slots[best_slot].axis].filters.slots[slots[best_slot].index] = best_config;
      cost = best_cost;
    }
    // Compact the banks: enabled slots first, in their order.
    for (auto& ax : out.servo.axes) {
      FilterBankConfig compact;
      std::size_t j = 0;
      for (const auto& sl : ax.filters.slots)
        if (sl.enabled) compact.slots[j++] = sl;
      ax.filters = compact;
    }
  }
  const GridScore fin = score(robot, out.servo, plant, points, fo);
  out.worst_peak_sensitivity_db = fin.peak_sensitivity_db;
  out.worst_phase_margin_deg = fin.phase_margin_deg;
  out.max_spectral_radius = fin.spectral_radius;
  out.stable = fin.stable;
  out.servo.validate<true>();
  return out;
}

}  // namespace ddscara::sim
