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

LoopAtFrequency evaluate(const ScaraModel& robot, const ServoConfig& s, const PlantLinearization& lin,
                         const Eigen::Matrix<double, 4, kPlantStates>& C, double theta2, double w) {
  LoopAtFrequency L;
  const double T = 1.0 / s.current_loop_rate;
  const int k = s.outer_loop_divider;
  const double To = T * k;
  const cd jw(0.0, w);
  const cd z1 = std::exp(-jw * T), zk = std::exp(-jw * To);
  L.zoh = (1.0 - z1) / (jw * T);
  for (int a = 0; a < kNumJoints; ++a) {
    const AxisServoConfig& c = s.axes[static_cast<std::size_t>(a)];
    AxisParts& p = L.ax[static_cast<std::size_t>(a)];
    p.Ci = c.current_gain + c.current_integral_gain * T / (1.0 - z1);
    p.D = (1.0 - zk) / To;
    if (c.velocity_filter_cutoff > 0.0) {
      const double alpha = 1.0 - std::exp(-kTwoPi * c.velocity_filter_cutoff * To);
      p.D *= alpha / (1.0 - (1.0 - alpha) * zk);
    }
    p.Cv = c.velocity_gain + c.velocity_integral_gain * To / (1.0 - zk);
    p.F = s.filters_enabled ? c.filters.response(w, theta2, s.current_loop_rate / k) : cd(1.0, 0.0);
    p.E = s.back_emf_decoupling ? c.back_emf_constant * robot.ratio()(a) * p.D : cd(0.0, 0.0);
    p.Ho = k == 1 ? cd(1.0, 0.0) : (1.0 - zk) / (static_cast<double>(k) * (1.0 - z1));
    p.Kpp = c.position_gain;
  }
  // H(jω) = C (jωI - A)^-1 B
  const Eigen::Matrix<cd, kPlantStates, kPlantStates> M =
      jw * Eigen::Matrix<cd, kPlantStates, kPlantStates>::Identity() - lin.A.cast<cd>();
  const Eigen::Matrix<cd, kPlantStates, kNumJoints> X = M.partialPivLu().solve(lin.B.cast<cd>());
  const Eigen::Matrix<cd, 4, kNumJoints> H = C.cast<cd>() * X;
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

void margins(const std::vector<double>& f, const std::vector<cd>& L, FrequencyResponse* r) {
  r->crossover_frequency = kNaN;
  r->phase_margin_deg = kNaN;
  r->gain_margin_db = std::numeric_limits<double>::infinity();
  double pm = std::numeric_limits<double>::infinity();
  double sens = 0.0;
  for (std::size_t k = 0; k < L.size(); ++k) sens = std::max(sens, 1.0 / std::abs(1.0 + L[k]));
  r->peak_sensitivity_db = 20.0 * std::log10(sens);
  for (std::size_t k = 0; k + 1 < L.size(); ++k) {
    const double m0 = std::log10(std::abs(L[k])), m1 = std::log10(std::abs(L[k + 1]));
    if ((m0 > 0.0) != (m1 > 0.0)) {
      const double w = m0 / (m0 - m1);
      const cd Lc = L[k] + w * (L[k + 1] - L[k]);
      // Angular distance of L from -1 at this crossing, 180° - |∠L| with ∠L the principal value: the
      // usual 180° + ∠L for a lagging loop, and never the wrapped -175° of a crossing near L = +1.
      const double phm = 180.0 - std::abs(std::arg(Lc)) * 180.0 / std::numbers::pi;
      pm = std::min(pm, phm);
      r->crossover_frequency = std::pow(10.0, std::log10(f[k]) + w * (std::log10(f[k + 1]) - std::log10(f[k])));
    }
    // -180° crossing: Im L changes sign with Re L < 0.
    if ((L[k].imag() > 0.0) != (L[k + 1].imag() > 0.0)) {
      const double w = L[k].imag() / (L[k].imag() - L[k + 1].imag());
      const cd Lc = L[k] + w * (L[k + 1] - L[k]);
      if (Lc.real() < 0.0 && std::abs(Lc) < 1.0) r->gain_margin_db = std::min(r->gain_margin_db, -20.0 * std::log10(std::abs(Lc)));
    }
  }
  if (std::isfinite(pm)) r->phase_margin_deg = pm;
}

}  // namespace

FrequencyResponse frequency_response(const ScaraModel& robot, const ServoConfig& servo, const PlantConfig& plant_cfg,
                                     double theta2, int axis, const FrequencyResponseOptions& opt) {
  check_args(servo, theta2, axis);
  Plant plant(robot, plant_cfg);
  const PlantLinearization lin = plant.linearize(JointVec<>(0.0, theta2));
  const auto C = output_matrix(plant_cfg);
  FrequencyResponse r;
  r.theta2 = theta2;
  r.axis = axis;
  r.mode_frequencies.assign(lin.mode_frequencies.data(), lin.mode_frequencies.data() + lin.mode_frequencies.size());
  if (!opt.frequencies.empty()) {
    for (double f : opt.frequencies)
      if (!(std::isfinite(f) && f > 0.0))
        throw ConfigError("frequency_response: frequencies contains " + std::to_string(f) + ": must be > 0 Hz");
    r.frequency = opt.frequencies;
  } else {
    const double fmax = opt.f_max > 0.0 ? opt.f_max : 0.45 * servo.current_loop_rate;
    if (!(opt.f_min > 0.0 && fmax > opt.f_min && opt.points >= 2))
      throw ConfigError("frequency_response: f_min = " + std::to_string(opt.f_min) + ", f_max = " + std::to_string(fmax) +
                        ", points = " + std::to_string(opt.points) + ": need 0 < f_min < f_max and points >= 2");
    for (int k = 0; k < opt.points; ++k)
      r.frequency.push_back(opt.f_min * std::pow(fmax / opt.f_min, static_cast<double>(k) / (opt.points - 1)));
  }
  const int b = 1 - axis;
  for (double f : r.frequency) {
    const LoopAtFrequency L = evaluate(robot, servo, lin, C, theta2, kTwoPi * f);
    const AxisParts& pa = L.ax[static_cast<std::size_t>(axis)];
    // Open loop: axis b closed, axis a's velocity loop broken at its current reference.
    Eigen::Matrix<cd, 2, 2> K = Eigen::Matrix<cd, 2, 2>::Zero();
    K(b, b) = closed_axis_gain(L.ax[static_cast<std::size_t>(b)]);
    Eigen::Matrix<cd, 2, 1> g = Eigen::Matrix<cd, 2, 1>::Zero();
    g(axis) = 1.0;
    const Eigen::Matrix<cd, 2, 1> v = solve_voltage(L, K, g);
    const cd theta_a = (L.Ht * v)(axis);
    const cd P = pa.D * theta_a;
    r.plant.push_back(P);
    r.open_loop.push_back(pa.Ho * pa.F * pa.Cv * P);
    r.filters.push_back(pa.F);
    // Closed loop: both axes closed, reference on axis a.
    K(axis, axis) = closed_axis_gain(pa);
    Eigen::Matrix<cd, 2, 1> gr = Eigen::Matrix<cd, 2, 1>::Zero();
    gr(axis) = pa.Ho * pa.F * pa.Cv * pa.Kpp;
    const Eigen::Matrix<cd, 2, 1> vr = solve_voltage(L, K, gr);
    r.closed_loop.push_back((L.Ht * vr)(axis));
  }
  margins(r.frequency, r.open_loop, &r);
  r.peaks = find_peaks(r.frequency, r.plant, r.open_loop, opt.min_prominence_db);
  return r;
}

// ---- sampled-data stability --------------------------------------------------------------------

StabilityResult closed_loop_stability(const ScaraModel& robot, const ServoConfig& s, const PlantConfig& plant_cfg,
                                      double theta2) {
  check_args(s, theta2, 0);
  if (s.outer_loop_divider != 1)
    throw ConfigError("closed_loop_stability: ServoConfig.outer_loop_divider = " + std::to_string(s.outer_loop_divider) +
                      " is invalid: must be 1 for this analysis");
  Plant plant(robot, plant_cfg);
  const PlantLinearization lin = plant.linearize(JointVec<>(0.0, theta2));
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
  constexpr int kPerAxis = 4 + 2 * kMaxFilters;
  constexpr int n = kPlantStates + 2 * kPerAxis;
  const double fo = s.current_loop_rate;
  std::array<std::array<DigitalBiquad, kMaxFilters>, kNumJoints> coeffs{};
  std::array<std::array<bool, kMaxFilters>, kNumJoints> on{};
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
      zn(o + 3) = z(o + 3) + c.velocity_integral_gain * e_v * T;
      double xin = c.velocity_gain * e_v + zn(o + 3);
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
    zn.head<kPlantStates>() = Ad * x + Bd * u;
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
  Eigen::MatrixXd P(keep.size(), keep.size());
  for (std::size_t r = 0; r < keep.size(); ++r)
    for (std::size_t c = 0; c < keep.size(); ++c) P(static_cast<Eigen::Index>(r), static_cast<Eigen::Index>(c)) = Phi(keep[r], keep[c]);
  const Eigen::VectorXcd ev = P.eigenvalues();
  StabilityResult res;
  Eigen::Index imax = 0;
  res.spectral_radius = ev.cwiseAbs().maxCoeff(&imax);
  res.stable = res.spectral_radius < 1.0;
  res.dominant_frequency = std::abs(std::arg(ev(imax))) / (kTwoPi * T);
  return res;
}

// ---- filter placement ----------------------------------------------------------------------------

TunedFilters tune_filters(const ScaraModel& robot, const ServoConfig& base, const PlantConfig& plant,
                          const TuneFiltersOptions& opt) {
  base.validate<true>();
  if (opt.max_filters < 1 || opt.max_filters > kMaxFilters - 1)
    throw ConfigError("tune_filters: max_filters = " + std::to_string(opt.max_filters) + " is invalid: must be in [1, " +
                      std::to_string(kMaxFilters - 1) + "]");
  if (!(std::isfinite(opt.depth_db) && opt.depth_db > 0.0))
    throw ConfigError("tune_filters: depth_db = " + std::to_string(opt.depth_db) + " is invalid: must be > 0 dB");
  if (!(std::isfinite(opt.min_width) && opt.min_width > 0.0))
    throw ConfigError("tune_filters: min_width = " + std::to_string(opt.min_width) + " is invalid: must be > 0");
  TunedFilters out;
  out.servo = base;
  std::vector<double> grid = opt.theta2_grid;
  if (grid.empty()) {
    const double lo = robot.params().joints[1].position_min, hi = robot.params().joints[1].position_max;
    for (int k = 0; k < 9; ++k) grid.push_back(lo + (hi - lo) * k / 8.0);
  }
  std::sort(grid.begin(), grid.end());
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
  ServoConfig probe = base;
  probe.filters_enabled = false;
  const std::size_t nf = static_cast<std::size_t>(opt.max_filters);
  out.peak_frequencies.assign(kNumJoints, std::vector<std::vector<double>>(grid.size(), std::vector<double>(nf, kNaN)));
  for (int a = 0; a < kNumJoints; ++a) {
    // params[g][slot] = (ωz, ξz, ξp, ωp)
    std::vector<std::vector<std::array<double, 4>>> par(grid.size(), std::vector<std::array<double, 4>>(nf, {kNaN, kNaN, kNaN, kNaN}));
    for (std::size_t g = 0; g < grid.size(); ++g) {
      const FrequencyResponse fr = frequency_response(robot, probe, plant, grid[g], a, fo);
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
        par[g][r] = {kTwoPi * f0, xz, xp, kTwoPi * f0};
        if (opt.compensate_antiresonance) {
          // Anti-resonance: the minimum of |P| ω within half a decade below the peak.
          std::size_t kmin = k0;
          for (std::size_t j = k0; j-- > 0 && std::log10(f0 / fr.frequency[j]) <= 0.5;)
            if (gdb(j) < gdb(kmin)) kmin = j;
          if (kmin < k0 && top - gdb(kmin) >= 3.0 && fr.frequency[kmin] < f0)
            par[g][r] = {kTwoPi * f0, std::max(2.0 * zeta, 0.05), opt.antiresonance_damping, kTwoPi * fr.frequency[kmin]};
        }
        out.peak_frequencies[static_cast<std::size_t>(a)][g][r] = f0;
      }
      // Fewer peaks than slots: shift found ones so that ranks follow the previous posture.
      if (pk.size() < nf && g > 0) {
        std::vector<std::array<double, 4>> re(nf, {kNaN, kNaN, kNaN, kNaN});
        std::vector<bool> used(nf, false);
        for (std::size_t r = 0; r < pk.size(); ++r) {
          std::size_t best = 0;
          double bd = std::numeric_limits<double>::infinity();
          for (std::size_t q = 0; q < nf; ++q) {
            const double prev = par[g - 1][q][0];
            const double d = std::isfinite(prev) ? std::abs(std::log(par[g][r][0] / prev)) : 1e3 + q;
            if (!used[q] && d < bd) {
              bd = d;
              best = q;
            }
          }
          used[best] = true;
          re[best] = par[g][r];
        }
        par[g] = re;
        for (std::size_t q = 0; q < nf; ++q) out.peak_frequencies[static_cast<std::size_t>(a)][g][q] = par[g][q][0] / kTwoPi;
      }
    }
    FilterBankConfig& bank = out.servo.axes[static_cast<std::size_t>(a)].filters;
    FilterBankConfig fresh;
    int slot = 0;
    if (opt.keep_low_pass && bank.slots[0].enabled && bank.slots[0].type == FilterType::LowPass) {
      fresh.slots[0] = bank.slots[0];
      slot = 1;
    }
    for (std::size_t r = 0; r < nf && slot < kMaxFilters; ++r) {
      std::vector<ScheduleKnot> knots;
      for (std::size_t g = 0; g < grid.size(); ++g) {
        std::array<double, 4> p = par[g][r];
        if (!std::isfinite(p[0])) {  // not found here: nearest posture where it was
          double bd = std::numeric_limits<double>::infinity();
          for (std::size_t h = 0; h < grid.size(); ++h)
            if (std::isfinite(par[h][r][0]) && std::abs(grid[h] - grid[g]) < bd) {
              bd = std::abs(grid[h] - grid[g]);
              p = par[h][r];
            }
        }
        if (std::isfinite(p[0])) knots.push_back(ScheduleKnot{grid[g], BiquadParams{p[0], p[1], p[3], p[2]}});
      }
      if (knots.empty()) continue;
      fresh.slots[static_cast<std::size_t>(slot)].enabled = true;
      fresh.slots[static_cast<std::size_t>(slot)].type = FilterType::Biquad;
      fresh.slots[static_cast<std::size_t>(slot)].schedule = PostureSchedule::pchip(knots);
      ++slot;
    }
    bank = fresh;
  }
  out.servo.filters_enabled = true;
  out.servo.validate<true>();
  return out;
}

}  // namespace ddscara::sim
