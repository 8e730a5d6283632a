// Filter placement (include/ddscara/sim/frequency_response.hpp, tune_filters): resonance peaks tracked
// over a θ2 grid, notch / Bi-Quad schedules (eq. 24), shapes scored by the margins and the sampled-data
// stability of the same linear servo model (analysis_detail.hpp).
#include "analysis_detail.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <string>
#include <vector>

namespace ddscara::sim {

namespace {

using detail::kTwoPi;
using detail::PlantFrf;
constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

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
      const StabilityResult st = detail::stability_on(robot, servo, plant, g.lin, g.theta2, fo.cancel);
      sc.spectral_radius = std::max(sc.spectral_radius, st.spectral_radius);
      if (!st.stable) sc.stable = false;
    }
    for (int a = 0; a < kNumJoints; ++a) {
      double sens_db = 0.0;  // scored for unstable candidates too (ranks them among themselves)
      const FrequencyResponse fr = detail::response_on(robot, servo, plant, g.lin, g.theta2, a, fo, false, &g.frf, true, &sens_db);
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
      const FrequencyResponse fr = detail::response_on(robot, probe, plant, points[g].lin, grid[g], a, fo, false, nullptr, false);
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
    const auto C = detail::output_matrix(plant);
    for (GridPoint& g : points) {
      poll_cancel(opt.cancel, "tune_filters");
      for (double f : fo.frequencies) g.frf.push_back(detail::plant_frf(g.lin, C, kTwoPi * f));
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
