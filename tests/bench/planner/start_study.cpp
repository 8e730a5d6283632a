// planner_start_study: what one solve costs from which start (issue 14, "Why the total stays above 1/3").
//
// Not a ctest: a measuring tool behind docs/planner.md, driven by start_study.py (which makes the random
// moves, runs this tool and adds CasADi's objective). For each move read from stdin it solves the
// transcription of eqs. (26)-(33) (N segments, tol 1e-9, PlanOptions' default Coulomb width and bounds:
// eq. 30 fixed, eq. 31 box q_start ± 2|Δ| ∩ joint limits containing both ends, eq. 32 torque box) with
//   - the planner's interior-point iteration (src/planner/interior_point.cpp, at most 300 iterations) from
//     several starts: eq. (33) (linear positions, zero rates and torques), the S-curve of Table 5 with
//     (α, β) = (0.2, 0.2) (the planner's second start), (0.5, 0.5), (0.05, 0.05), (0.1, 0.4), and cubic and
//     quintic rest-to-rest polynomials, each with inverse-dynamics torques (eq. 25);
//   - Ipopt alone from eq. (33) (PlanOptions with cold_newton = second_start = false; the band solver),
//     the start and algorithm of the CasADi reference.
// Process CPU time per solve (std::clock; the interior point's excludes building the transcription, Ipopt's
// includes building its planner). Output: one line per move, "start objective iterations cpu_ms" fields
// separated by '|', objective < 0 meaning "not converged" (-1 - NewtonStop).
//
// Usage: planner_start_study [--robot ddscara|reducer] [--segments N] < moves.txt
//        (moves.txt: one move per line, "q0_1 q0_2 q1_1 q1_2 tm" in rad and s)
#include "planner/interior_point.hpp"

#include <ddscara/core/dynamics.hpp>
#include <ddscara/core/presets.hpp>
#include <ddscara/core/scurve.hpp>
#include <ddscara/planner/planner.hpp>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <ctime>
#include <cstring>
#include <functional>
#include <iostream>
#include <string>
#include <vector>

namespace {

using ddscara::JointVec;
using ddscara::ScaraModel;
using ddscara::planner::HermiteSimpson;
namespace pd = ddscara::planner::detail;

constexpr int kV = HermiteSimpson::kVarsPerPoint;

struct Move {
  JointVec<> a, b;
  double tm;
};

// PlanOptions' default bounds (docs/planner.md, "Problem"), written out: the planner keeps its own private.
pd::Bounds default_bounds(const ScaraModel& m, const HermiteSimpson& tr, const Move& mv) {
  pd::Bounds b;
  const auto n = static_cast<std::size_t>(tr.num_vars());
  b.x_l.assign(n, 0.0);
  b.x_u.assign(n, 0.0);
  for (int p = 0; p < tr.num_points(); ++p)
    for (int i = 0; i < 2; ++i) {
      const auto j = static_cast<std::size_t>(kV * p + i);
      const ddscara::JointParams& jp = m.params().joints[static_cast<std::size_t>(i)];
      const double d = std::abs(mv.b(i) - mv.a(i));
      b.x_l[j] = std::min({std::max(mv.a(i) - 2.0 * d, jp.position_min), mv.a(i), mv.b(i)});
      b.x_u[j] = std::max({std::min(mv.a(i) + 2.0 * d, jp.position_max), mv.a(i), mv.b(i)});
      b.x_l[j + 2] = -1e20;
      b.x_u[j + 2] = 1e20;
      b.x_l[j + 4] = -m.torque_limit()(i);
      b.x_u[j + 4] = m.torque_limit()(i);
    }
  const auto e = static_cast<std::size_t>(kV * (tr.num_points() - 1));
  for (std::size_t i = 0; i < 2; ++i) {
    b.x_l[i] = b.x_u[i] = mv.a(static_cast<int>(i));
    b.x_l[i + 2] = b.x_u[i + 2] = 0.0;
    b.x_l[e + i] = b.x_u[e + i] = mv.b(static_cast<int>(i));
    b.x_l[e + i + 2] = b.x_u[e + i + 2] = 0.0;
  }
  return b;
}

// A start from a rest-to-rest reference (q, q̇, q̈)(t) with inverse-dynamics torques (eq. 25's τ).
using Reference = std::function<void(double t, JointVec<>& q, JointVec<>& v, JointVec<>& a)>;
std::vector<double> start_from(const ScaraModel& m, const HermiteSimpson& tr, const Reference& ref) {
  std::vector<double> z(static_cast<std::size_t>(tr.num_vars()), 0.0);
  for (int p = 0; p < tr.num_points(); ++p) {
    JointVec<> q, v, a;
    ref(tr.time(p), q, v, a);
    const JointVec<> tau = ddscara::motor_torque<double>(m, q, v, a, tr.coulomb_width());
    for (int i = 0; i < 2; ++i) {
      z[static_cast<std::size_t>(kV * p + i)] = q(i);
      z[static_cast<std::size_t>(kV * p + 2 + i)] = v(i);
      z[static_cast<std::size_t>(kV * p + 4 + i)] = tau(i);
    }
  }
  return z;
}

Reference scurve(const Move& mv, double alpha, double beta) {
  const ddscara::ScurveTrajectory s(mv.a, mv.b, mv.tm, alpha, beta);
  return [s](double t, JointVec<>& q, JointVec<>& v, JointVec<>& a) {
    const ddscara::TrajectorySample x = s.sample(t);
    q = x.q;
    v = x.v;
    a = x.a;
  };
}

Reference polynomial(const Move& mv, int order) {
  return [mv, order](double t, JointVec<>& q, JointVec<>& v, JointVec<>& a) {
    const double u = t / mv.tm, T = mv.tm;
    double s, ds, dds;
    if (order == 3) {
      s = u * u * (3.0 - 2.0 * u);
      ds = 6.0 * u * (1.0 - u);
      dds = 6.0 - 12.0 * u;
    } else {
      s = u * u * u * (10.0 - 15.0 * u + 6.0 * u * u);
      ds = 30.0 * u * u * (1.0 - u) * (1.0 - u);
      dds = 60.0 * u * (1.0 - u) * (1.0 - 2.0 * u);
    }
    const JointVec<> d = mv.b - mv.a;
    q = mv.a + s * d;
    v = ds / T * d;
    a = dds / (T * T) * d;
  };
}

// Eq. (33): linear positions, zero rates and torques.
std::vector<double> eq33_start(const HermiteSimpson& tr, const Move& mv) {
  std::vector<double> z(static_cast<std::size_t>(tr.num_vars()), 0.0);
  for (int p = 0; p < tr.num_points(); ++p) {
    const double s = static_cast<double>(p) / (tr.num_points() - 1);
    for (int i = 0; i < 2; ++i) z[static_cast<std::size_t>(kV * p + i)] = mv.a(i) + s * (mv.b(i) - mv.a(i));
  }
  return z;
}

double cpu_ms(std::clock_t c0) { return 1e3 * static_cast<double>(std::clock() - c0) / CLOCKS_PER_SEC; }

int usage(const char* argv0, int rc) {
  std::fprintf(rc ? stderr : stdout,
               "usage: %s [--robot ddscara|reducer] [--segments N] < moves.txt\n"
               "  moves.txt: one move per line, \"q0_1 q0_2 q1_1 q1_2 tm\" [rad, s]. Per move prints\n"
               "  \"start J iterations cpu_ms\" fields separated by '|' (J < 0: not converged, -1 - NewtonStop)\n"
               "  for the interior point from eq33 S.2 S.5 S.05 S.1/.4 cubic quintic, then Ipopt from eq. (33).\n",
               argv0);
  return rc;
}

}  // namespace

int main(int argc, char** argv) {
  std::string robot = "ddscara";
  int segments = 50;
  for (int k = 1; k < argc; ++k) {
    if (!std::strcmp(argv[k], "--help") || !std::strcmp(argv[k], "-h")) return usage(argv[0], 0);
    if (!std::strcmp(argv[k], "--robot") && k + 1 < argc) {
      robot = argv[++k];
    } else if (!std::strcmp(argv[k], "--segments") && k + 1 < argc) {
      segments = std::atoi(argv[++k]);
    } else {
      return usage(argv[0], 2);
    }
  }
  if ((robot != "ddscara" && robot != "reducer") || segments < 2 || segments > 400) return usage(argv[0], 2);
  const ScaraModel m(robot == "ddscara" ? ddscara::paper_ddscara() : ddscara::paper_reducer(100.0));
  const double width = ddscara::planner::PlanOptions{}.coulomb_width;
  Move mv;
  double a0, a1, b0, b1;
  while (std::cin >> a0 >> a1 >> b0 >> b1 >> mv.tm) {
    mv.a = JointVec<>(a0, a1);
    mv.b = JointVec<>(b0, b1);
    HermiteSimpson tr(m, segments, mv.tm, width);
    const pd::Bounds bounds = default_bounds(m, tr, mv);
    const std::vector<std::pair<const char*, std::vector<double>>> starts = {
        {"eq33", eq33_start(tr, mv)},
        {"S.2", start_from(m, tr, scurve(mv, 0.2, 0.2))},
        {"S.5", start_from(m, tr, scurve(mv, 0.5, 0.5))},
        {"S.05", start_from(m, tr, scurve(mv, 0.05, 0.05))},
        {"S.1/.4", start_from(m, tr, scurve(mv, 0.1, 0.4))},
        {"cubic", start_from(m, tr, polynomial(mv, 3))},
        {"quintic", start_from(m, tr, polynomial(mv, 5))}};
    pd::KktBuffers buf;
    pd::InteriorPointKkt ip;
    std::string line;
    for (const auto& [name, z0] : starts) {
      const std::clock_t c0 = std::clock();
      const pd::NewtonOutcome o = ip.solve(tr, bounds, buf, z0, 300, 1e-9, 1e-9);
      const double ms = cpu_ms(c0);
      const double j = o.ok() ? tr.objective(o.z.data()) : -1.0 - static_cast<double>(static_cast<int>(o.stop));
      char f[160];
      std::snprintf(f, sizeof f, "%s %.12g %d %.3f|", name, j, o.iterations, ms);
      line += f;
    }
    ddscara::planner::PlanOptions po;
    po.segments = segments;
    po.cold_newton = false;
    po.second_start = false;
    po.tol = po.constr_viol_tol = 1e-9;
    const std::clock_t c0 = std::clock();
    const ddscara::planner::PlanResult r = ddscara::planner::plan_ptp(m, mv.a, mv.b, mv.tm, po);
    const double ms = cpu_ms(c0);
    char f[160];
    std::snprintf(f, sizeof f, "ipopt %.12g %d %.3f", r.ok() ? r.objective : -1.0, r.iterations, ms);
    std::printf("%s%s\n", line.c_str(), f);
    std::fflush(stdout);
  }
  return 0;
}
