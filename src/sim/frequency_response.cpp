// Frequency response, margins and resonance peaks (include/ddscara/sim/frequency_response.hpp): the
// servo's blocks from ServoLinearModel evaluated at z = exp(jωT), on the plant's H(jω).
#include "analysis_detail.hpp"

#include <Eigen/Dense>

#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>
#include <sstream>

namespace ddscara::sim {

namespace detail {

void check_args(const ServoConfig& servo, double theta2, int axis) {
  servo.validate<true>();
  if (!std::isfinite(theta2))
    throw ConfigError("frequency_response: theta2 = " + std::to_string(theta2) + " is invalid: must be finite");
  if (axis < 0 || axis >= kNumJoints)
    throw ConfigError("frequency_response: axis = " + std::to_string(axis) + " is invalid: must be 0 or 1");
}

OutputMatrix output_matrix(const PlantConfig& p) {
  using I = PlantIndex;
  OutputMatrix C = OutputMatrix::Zero();
  C(0, I::kCurrent) = 1.0;
  C(1, I::kCurrent + 1) = 1.0;
  C(2, p.joints[0].compliant ? I::kRotor0 : I::kLink0) = 1.0;
  if (p.base.enabled) C(2, I::kBase) = -1.0;
  C(3, p.joints[1].compliant ? I::kRotor1 : I::kLink1) = 1.0;
  return C;
}

PlantFrf plant_frf(const PlantLinearization& lin, const OutputMatrix& C, double w) {
  using cd = std::complex<double>;
  const Eigen::Matrix<cd, kPlantStates, kPlantStates> M =
      cd(0.0, w) * Eigen::Matrix<cd, kPlantStates, kPlantStates>::Identity() - lin.A.cast<cd>();
  const Eigen::Matrix<cd, kPlantStates, kNumJoints> X = M.partialPivLu().solve(lin.B.cast<cd>());
  return C.cast<cd>() * X;
}

}  // namespace detail

namespace {

using cd = std::complex<double>;
using detail::kTwoPi;
using detail::OutputMatrix;
using detail::PlantFrf;
constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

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

//! The loop at one frequency: the servo's block responses (ServoLinearModel) and the plant's H(jω),
//! with the zero-order hold and the inverter's command delay (PlantConfig::voltage_delay_ticks),
//! e^-jωdT (1 - e^-jωT) / (jωT) (sampling aliases neglected, valid well below f_cur / 2).
LoopAtFrequency evaluate(const ServoLinearModel& model, const PlantLinearization& lin, const OutputMatrix& C,
                         double w, int delay, const PlantFrf* cached = nullptr) {
  LoopAtFrequency L;
  const double T = model.period();
  const cd jw(0.0, w);
  L.zoh = (1.0 - std::exp(-jw * T)) / (jw * T) * std::exp(-jw * (T * delay));
  for (int a = 0; a < kNumJoints; ++a) {
    const AxisResponse r = model.response(a, w);
    AxisParts& p = L.ax[static_cast<std::size_t>(a)];
    p.Ci = r.current_pi;
    p.D = r.velocity;
    p.Cv = r.velocity_pi;
    p.F = r.filters;
    p.E = r.back_emf;
    p.Ho = r.hold;
    p.Kpp = r.position_gain;
  }
  const PlantFrf H = cached ? *cached : detail::plant_frf(lin, C, w);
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
  r->crossover_phase_deg = kNaN;
  r->crossings.clear();
  r->crossing_phase_margins_deg.clear();
  std::vector<double> crossing_phase_deg;
  double sens = 0.0;
  for (std::size_t k = 0; k < L.size(); ++k) sens = std::max(sens, 1.0 / std::abs(1.0 + L[k]));
  const double sens_db = 20.0 * std::log10(sens);
  const std::vector<double> ph = unwrapped_phase(L);
  constexpr double kDeg = 180.0 / std::numbers::pi;
  r->open_loop_phase_deg.resize(ph.size());
  for (std::size_t k = 0; k < ph.size(); ++k) r->open_loop_phase_deg[k] = ph[k] * kDeg;
  double gm_below = std::numeric_limits<double>::infinity();  // smallest -|L| [dB] of the crossings with |L| < 1
  double lift_above = std::numeric_limits<double>::infinity();  // smallest |L| [dB] of those with |L| > 1
  for (std::size_t k = 0; k + 1 < L.size(); ++k) {
    const double m0 = std::log10(std::abs(L[k])), m1 = std::log10(std::abs(L[k + 1]));
    if ((m0 > 0.0) != (m1 > 0.0)) {
      // Phase margin at this 0 dB crossing on the phase unwrapped from f_min, so a loop that has
      // lagged past -180° (-257°, say) reads -77° (unstable), not the +77° of the principal value.
      const double w = m0 / (m0 - m1);
      r->crossings.push_back(std::pow(10.0, std::log10(f[k]) + w * (std::log10(f[k + 1]) - std::log10(f[k]))));
      crossing_phase_deg.push_back((ph[k] + w * (ph[k + 1] - ph[k])) * kDeg);
      r->crossing_phase_margins_deg.push_back(crossing_margin_deg(crossing_phase_deg.back()));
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
      r->crossover_phase_deg = crossing_phase_deg[c];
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

}  // namespace

FrequencyResponse detail::response_on(const ScaraModel& robot, const ServoConfig& servo, const PlantConfig& plant_cfg,
                                      const PlantLinearization& lin, double theta2, int axis,
                                      const FrequencyResponseOptions& opt, bool closed_loop,
                                      const std::vector<PlantFrf>* cache, bool other_axis_closed,
                                      double* raw_peak_sensitivity_db) {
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
  const ServoLinearModel model(robot, servo, theta2);
  const int b = 1 - axis;
  const bool use_cache = cache != nullptr && cache->size() == r.frequency.size();
  for (std::size_t kf = 0; kf < r.frequency.size(); ++kf) {
    if (kf % kCancelPollPoints == 0) poll_cancel(opt.cancel, "frequency_response");
    const double f = r.frequency[kf];
    const LoopAtFrequency L =
        evaluate(model, lin, C, kTwoPi * f, plant_cfg.voltage_delay_ticks, use_cache ? &(*cache)[kf] : nullptr);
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

FrequencyResponse frequency_response(const ScaraModel& robot, const ServoConfig& servo, const PlantConfig& plant_cfg,
                                     double theta2, int axis, const FrequencyResponseOptions& opt) {
  detail::check_args(servo, theta2, axis);
  Plant plant(robot, plant_cfg);
  const PlantLinearization lin = plant.linearize(JointVec<>(0.0, theta2));
  return detail::response_on(robot, servo, plant_cfg, lin, theta2, axis, opt, true);
}

}  // namespace ddscara::sim


