// The inertia certificate of a plan (src/planner/kkt_linear_algebra.hpp): the banded LDLᵀ verdict (no lock)
// against MUMPS' symmetric indefinite LDLᵀ, the independent reference it replaced, on the KKT matrices of
// random moves at their optima and at multiplier scalings that make the matrix indefinite on the null space.
#include "planner/kkt_linear_algebra.hpp"

#include <ddscara/core/presets.hpp>
#include <ddscara/planner/planner.hpp>

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <cstddef>
#include <random>
#include <vector>

namespace pd = ddscara::planner::detail;
using ddscara::JointVec;
using ddscara::ScaraModel;
using ddscara::planner::HermiteSimpson;
using ddscara::planner::PlanOptions;
using ddscara::planner::Planner;
using ddscara::planner::PlanResult;

namespace {

constexpr int kN = 50;
constexpr int kV = HermiteSimpson::kVarsPerPoint;

// The certificate's system of plan_result.cpp for PlanOptions' defaults: the boundary states (eq. 30) are
// fixed, variables with an active bound (multiplier > 1e-6) removed, every defect row kept, a limit row
// only when active (multiplier > 1e-6).
int certificate_layout(const HermiteSimpson& tr, const PlanResult& r, std::vector<int>& pos_var,
                       std::vector<int>& pos_con) {
  const auto un = static_cast<std::size_t>(tr.num_vars());
  pos_var.assign(un, -1);
  pos_con.assign(static_cast<std::size_t>(tr.num_constraints()), -1);
  const int last = kV * (tr.num_points() - 1);
  int dim = 0;
  for (std::size_t j = 0; j < un; ++j) {
    const int p = static_cast<int>(j) % kV;
    const bool boundary = (static_cast<int>(j) < kV || static_cast<int>(j) >= last) && p < 4;  // q, v
    const bool active = r.z_lower[j] > 1e-6 || r.z_upper[j] > 1e-6;
    if (!boundary && !active) pos_var[j] = dim++;
  }
  for (int i = 0; i < tr.num_constraints(); ++i)
    if (i < tr.num_defects() || std::abs(r.lambda[static_cast<std::size_t>(i)]) > 1e-6)
      pos_con[static_cast<std::size_t>(i)] = dim++;
  return dim;
}

}  // namespace

TEST(PlannerKktCertificate, BandVerdictMatchesMumpsAtOptimaAndAtIndefiniteMatrices) {
  const ScaraModel model(ddscara::paper_ddscara());
  const auto& jp = model.params().joints;
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  PlanOptions opt;
  opt.segments = kN;
  opt.linear_solver = "band";
  Planner planner(model, opt);
  int solved = 0, by_band = 0, minimum = 0, not_minimum = 0;
  for (int k = 0; k < 12; ++k) {
    JointVec<> a, b;
    for (int i = 0; i < 2; ++i) {
      const auto si = static_cast<std::size_t>(i);
      const double lo = 0.9 * jp[si].position_min, hi = 0.9 * jp[si].position_max;
      a(i) = lo + (hi - lo) * u(rng);
      b(i) = lo + (hi - lo) * u(rng);
    }
    const double tm = 0.3 + 0.3 * u(rng);
    const PlanResult r = planner.solve(a, b, tm);
    if (!r.ok()) continue;
    ++solved;
    HermiteSimpson tr(model, kN, tm, opt.coulomb_width);
    pd::KktBuffers buf;
    buf.load(tr);
    std::vector<int> pos_var, pos_con;
    const int dim = certificate_layout(tr, r, pos_var, pos_con);
    // At the optimum, then with λ scaled: the constraint curvature Σ λ_i ∇²g_i then dominates and the
    // reduced Hessian is indefinite (both verdicts must still agree).
    for (const double s : {1.0, -1.0, 30.0, -30.0}) {
      std::vector<double> lam = r.lambda;
      for (double& l : lam) l *= s;
      pd::InertiaMethod decided = pd::InertiaMethod::Auto;
      const bool band = pd::inertia_is_minimum(tr, buf, r.z, lam, pos_var, pos_con, dim, pd::InertiaMethod::Band,
                                               &decided);
      const bool mumps = pd::inertia_is_minimum(tr, buf, r.z, lam, pos_var, pos_con, dim, pd::InertiaMethod::Mumps);
      const bool automatic = pd::inertia_is_minimum(tr, buf, r.z, lam, pos_var, pos_con, dim);
      if (decided == pd::InertiaMethod::Band) {
        ++by_band;
        EXPECT_EQ(band, mumps) << "move " << k << ", lambda x " << s;
      }
      EXPECT_EQ(automatic, mumps) << "move " << k << ", lambda x " << s;
      (mumps ? minimum : not_minimum) += 1;
      if (s == 1.0) {
        EXPECT_EQ(mumps, r.inertia_certified) << "move " << k;  // the plan's own certificate
      }
    }
  }
  std::printf("solved %d, band decided %d of %d, minimum %d, not a minimum %d\n", solved, by_band, 4 * solved, minimum,
              not_minimum);
  ASSERT_GE(solved, 8);
  // Both verdicts occur (the comparison is not one-sided), and the band decides nearly every case itself.
  EXPECT_GT(minimum, solved / 2);
  EXPECT_GT(not_minimum, 0);
  EXPECT_GE(by_band, 4 * solved - 2);
}

TEST(PlannerKktCertificate, AnActiveRmsRowLeavesTheDecisionToMumps) {
  // An active RMS row (issue 14 item 5) couples every point: after the ordering the band is wider than the
  // banded LDLᵀ takes (64), so the automatic certificate asks MUMPS - and agrees with it.
  ddscara::RobotParams p = ddscara::paper_ddscara();
  const ScaraModel free_model(p);
  const JointVec<> a(0.2, 1.2), b(1.0, 0.6);
  const double tm = 0.4, rest = 0.1;
  PlanOptions opt;
  opt.segments = 30;
  const PlanResult unlimited = ddscara::planner::plan_ptp(free_model, a, b, tm, opt);
  ASSERT_TRUE(unlimited.ok()) << unlimited.message;
  const double isq0 = unlimited.loss_per_axis(0) / free_model.resistance()(0) / p.copper_loss_phase_factor;
  p.joints[0].continuous_current = std::sqrt(0.8 * isq0 / (tm + rest));  // the move needs more: active
  const ScaraModel model(p);
  opt.rms_current_limit = true;
  opt.duty_cycle_rest = rest;
  const PlanResult r = ddscara::planner::plan_ptp(model, a, b, tm, opt);
  ASSERT_TRUE(r.ok()) << r.message;
  ddscara::planner::TranscriptionLimits lim;
  lim.rms_rows = true;
  for (int i = 0; i < 2; ++i) lim.rms_current(i) = p.joints[static_cast<std::size_t>(i)].continuous_current;
  lim.rms_rest = rest;
  HermiteSimpson tr(model, opt.segments, tm, opt.coulomb_width, lim);
  pd::KktBuffers buf;
  buf.load(tr);
  std::vector<int> pos_var, pos_con;
  const int dim = certificate_layout(tr, r, pos_var, pos_con);
  ASSERT_GT(std::abs(r.lambda[static_cast<std::size_t>(tr.num_defects())]), 1e-6) << "the axis-0 RMS row is active";
  pd::InertiaMethod decided = pd::InertiaMethod::Band;
  const bool automatic = pd::inertia_is_minimum(tr, buf, r.z, r.lambda, pos_var, pos_con, dim,
                                                pd::InertiaMethod::Auto, &decided);
  EXPECT_EQ(decided, pd::InertiaMethod::Mumps);
  const bool mumps = pd::inertia_is_minimum(tr, buf, r.z, r.lambda, pos_var, pos_con, dim, pd::InertiaMethod::Mumps);
  EXPECT_TRUE(mumps);
  EXPECT_EQ(automatic, mumps);
  EXPECT_EQ(r.inertia_certified, mumps);
  pd::InertiaMethod band_only = pd::InertiaMethod::Auto;
  pd::inertia_is_minimum(tr, buf, r.z, r.lambda, pos_var, pos_con, dim, pd::InertiaMethod::Band, &band_only);
  EXPECT_EQ(band_only, pd::InertiaMethod::Auto);  // undecided
}
