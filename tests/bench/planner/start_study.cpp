// planner_start_study: what one solve costs from which start (issue 14, "Why the total stays above 1/3").
//
// Not a ctest: a measuring tool behind docs/planner.md, driven by start_study.py (which makes the random
// moves, runs this tool and adds CasADi's objective). For each move read from stdin it solves the
// transcription of eqs. (26)-(33) (N segments, tol 1e-9, PlanOptions' default Coulomb width and bounds:
// eq. 30 fixed, eq. 31 box q_start ± 2|Δ| ∩ joint limits containing both ends, eq. 32 torque box) with
//   - the planner's interior-point iteration (src/planner/interior_point.cpp; at most 100 iterations from a
//     motion start, 300 from eq. 33, the planner's caps; without the planner's active-set polish and inertia
//     certificate) from several starts: eq. (33) (linear positions, zero rates and torques), the S-curve of Table 5 with
//     (α, β) = (0.2, 0.2) (the planner's second start), (0.5, 0.5), (0.05, 0.05), (0.1, 0.4), and cubic and
//     quintic rest-to-rest polynomials, each with inverse-dynamics torques (eq. 25);
//   - Ipopt alone from eq. (33) (PlanOptions with cold_newton = second_start = false; the band solver),
//     the start and algorithm of the CasADi reference;
//   - the default planner (PlanOptions{} but N and the tolerances), with the path it took.
// Process CPU time per solve (std::clock): the interior point's from a fresh iteration object and buffers, without
// building the transcription (once per move); Ipopt's is a whole plan_ptp call (planner and transcription built,
// certificate, result), as the default planner's. Output: one line per move, "start objective iterations cpu_ms"
// fields separated by '|' (the last, "default", with the path as a fifth), objective < 0 meaning "not converged"
// (-1 - NewtonStop; -1 for a plan that did not succeed).
//
// Usage: planner_start_study [--robot ddscara|reducer] [--segments N] < moves.txt
//        (moves.txt: one move per line, "q0_1 q0_2 q1_1 q1_2 tm" in rad and s)
#include "planner/default_problem.hpp"
#include "planner/interior_point.hpp"

#include <ddscara/core/presets.hpp>
#include <ddscara/core/scurve.hpp>
#include <ddscara/core/trajectory.hpp>
#include <ddscara/planner/planner.hpp>

#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <ctime>
#include <iostream>
#include <string>
#include <utility>
#include <vector>

namespace {

using ddscara::JointVec;
using ddscara::ScaraModel;
using ddscara::planner::HermiteSimpson;
using ddscara::planner::testing::Move;
namespace pd = ddscara::planner::detail;
namespace pt = ddscara::planner::testing;

// Cubic or quintic rest-to-rest polynomial in time along the straight joint-space line.
struct Polynomial {
  Move mv;
  int order;
  ddscara::TrajectorySample sample(double t) const {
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
    ddscara::TrajectorySample x;
    x.q = mv.a + s * d;
    x.v = ds / T * d;
    x.a = dds / (T * T) * d;
    return x;
  }
};

double cpu_ms(std::clock_t c0) { return 1e3 * static_cast<double>(std::clock() - c0) / CLOCKS_PER_SEC; }

int usage(const char* argv0, int rc) {
  std::fprintf(rc ? stderr : stdout,
               "usage: %s [--robot ddscara|reducer] [--segments N] < moves.txt\n"
               "  moves.txt: one move per line, \"q0_1 q0_2 q1_1 q1_2 tm\" [rad, s]. Per move prints\n"
               "  \"start J iterations cpu_ms\" fields separated by '|' (J < 0: not converged, -1 - NewtonStop)\n"
               "  for the interior point from eq33 S.2 S.5 S.05 S.1/.4 cubic quintic, then Ipopt from eq. (33)\n"
               "  and the default planner (\"default J iterations cpu_ms path\").\n",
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
    const pd::Bounds bounds = pt::default_bounds(m, tr, mv);
    const std::vector<std::pair<const char*, std::vector<double>>> starts = {
        {"eq33", pt::eq33_start(tr, mv)},
        {"S.2", pt::scurve_start(m, tr, mv, 0.2, 0.2)},
        {"S.5", pt::scurve_start(m, tr, mv, 0.5, 0.5)},
        {"S.05", pt::scurve_start(m, tr, mv, 0.05, 0.05)},
        {"S.1/.4", pt::scurve_start(m, tr, mv, 0.1, 0.4)},
        {"cubic", pt::start_from(m, tr, Polynomial{mv, 3})},
        {"quintic", pt::start_from(m, tr, Polynomial{mv, 5})}};
    std::string line;
    for (const auto& [name, z0] : starts) {
      // The planner's caps: kInteriorCheckIter from eq. (33), kInteriorIter from the S-curve (planner.cpp).
      const int max_iter = std::strcmp(name, "eq33") == 0 ? 300 : 100;
      const std::clock_t c0 = std::clock();
      pd::KktBuffers buf;
      pd::InteriorPointKkt ip;
      const pd::NewtonOutcome o = ip.solve(tr, bounds, buf, z0, max_iter, 1e-9, 1e-9);
      const double ms = cpu_ms(c0);
      const double j = o.ok() ? tr.objective(o.z.data()) : -1.0 - static_cast<double>(static_cast<int>(o.stop));
      char f[160];
      std::snprintf(f, sizeof f, "%s %.12g %d %.3f|", name, j, o.iterations, ms);
      line += f;
    }
    // Ipopt alone from eq. (33), then the default planner (both plan_ptp calls, construction included).
    for (const bool ipopt_only : {true, false}) {
      ddscara::planner::PlanOptions po;
      po.segments = segments;
      po.tol = po.constr_viol_tol = 1e-9;
      if (ipopt_only) {
        po.cold_newton = false;
        po.second_start = false;
      }
      const std::clock_t c0 = std::clock();
      const ddscara::planner::PlanResult r = ddscara::planner::plan_ptp(m, mv.a, mv.b, mv.tm, po);
      const double ms = cpu_ms(c0);
      char f[200];
      std::snprintf(f, sizeof f, ipopt_only ? "ipopt %.12g %d %.3f|" : "default %.12g %d %.3f %s", r.ok() ? r.objective : -1.0,
                    r.iterations, ms, r.path.c_str());
      line += f;
    }
    std::printf("%s\n", line.c_str());
    std::fflush(stdout);
  }
  return 0;
}
