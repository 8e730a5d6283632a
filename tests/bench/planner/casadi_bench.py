"""Side-by-side timing, in one run, of ddscara's planner and the same transcription in CasADi
(tests/python/casadi_hs_reference.py, CasADi 3.8.2 + its bundled Ipopt 3.14 + MUMPS).

Table-2 task: A (0.18, 0.10) m -> B (0.275, 0.27) m, 400 ms, elbow +1, paper_ddscara().
Warm: end point B' = (0.278, 0.266) m (5 mm away), started from the solution for B (CasADi gets
x0, lam_x0, lam_g0 and the same warm_start_* options as ddscara's Ipopt warm start). ddscara's
default warm path is Newton on the KKT conditions (no Ipopt call when no inequality is active);
"dd warm ipopt" is ddscara's Ipopt warm start (warm_newton = False) for comparison.
Medians of repeated runs; ddscara "cold" includes building the planner (plan_ptp does it per call);
"dd cold" is the default path (certified Newton-KKT from eq. 33 when it applies, else Ipopt) and
"dd cold ipopt" Ipopt only (cold_newton = second_start = False: one Ipopt solve from eq. 33, as CasADi's)
with linear_solver = "mumps", the like-for-like comparison with CasADi; "dd cold band" / "dd warm ipopt band"
the same two Ipopt solves with linear_solver = "band" (our banded LDLᵀ behind Ipopt's MA27 interface,
PlanOptions' default, also of "dd cold" / "dd warm") instead of MUMPS.
Run as a ctest test (label bench); prints a table and writes JSON (--out).
"""
from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import tempfile
import time


import ddscara as dd

try:
    import casadi_hs_reference as ref
except ImportError as e:  # casadi is a test-only dependency
    print(f"skipped: {e}", file=sys.stderr)
    sys.exit(77)

TUNED = {"accept_after_max_steps": 2, "mumps_scaling": 0, "mumps_permuting_scaling": 0}
WARM = {"warm_start_init_point": "yes", "warm_start_bound_push": 1e-9, "warm_start_bound_frac": 1e-9,
        "warm_start_slack_bound_push": 1e-9, "warm_start_slack_bound_frac": 1e-9,
        "warm_start_mult_bound_push": 1e-9, "mu_init": 1e-6}


CLOCK = time.perf_counter  # --clock cpu: time.process_time (steadier on a loaded machine)


def median_time(fn, repeats):
    ts = []
    out = None
    for _ in range(repeats):
        t0 = CLOCK()
        out = fn()
        ts.append(CLOCK() - t0)
    return statistics.median(ts), out


def dd_options(n, tuned, tol):
    o = dd.PlanOptions()
    o.segments = n
    o.tol = tol
    o.constr_viol_tol = tol
    if tuned:
        o.ipopt_int_options = dict(TUNED)
    return o


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--out", default=None)
    ap.add_argument("--segments", default="25,50,100,200")
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--clock", choices=("wall", "cpu"), default="wall",
                    help="wall: time.perf_counter (default); cpu: process CPU time (time.process_time)")
    args = ap.parse_args()
    global CLOCK
    CLOCK = time.process_time if args.clock == "cpu" else time.perf_counter
    robot = dd.Robot.paper_ddscara()
    qa = robot.inverse_kinematics((0.18, 0.10), 1)
    qb = robot.inverse_kinematics((0.275, 0.27), 1)
    qb2 = robot.inverse_kinematics((0.278, 0.266), 1)
    tol = 1e-9
    rows = []
    for tuned in (False, True):
        for n in [int(s) for s in args.segments.split(",")]:
            reps = args.repeats if n <= 100 else max(2, args.repeats // 2)
            ipo = dict(TUNED) if tuned else {}
            # CasADi: construction once (timed), then cold solves on the built solver.
            t0 = time.perf_counter()
            prob = ref.build(robot, qa, qb, 0.4, n, width=0.1, tol=tol, ipopt_options=ipo)
            t_build = time.perf_counter() - t0
            c_solve, c = median_time(lambda: ref.run(prob), reps)
            # CasADi warm: a problem for B' with warm-start options, started from the B solution.
            prob2 = ref.build(robot, qa, qb2, 0.4, n, width=0.1, tol=tol, ipopt_options={**ipo, **WARM})
            c_warm, cw = median_time(lambda: ref.run(prob2, x0=c["z"], lam_x0=c["lam_x"], lam_g0=c["lam_g"]), reps)
            # ddscara: cold incl. planner construction; warm from the plan for B.
            o = dd_options(n, tuned, tol)
            d_cold, d = median_time(lambda: dd.plan_ptp(robot, qa, qb, 0.4, options=o), reps)
            oc = dd_options(n, tuned, tol)
            oc.cold_newton = False
            oc.second_start = False  # else best_of_two_starts solves Ipopt twice (the reported iterations are one solve's)
            oc.linear_solver = "mumps"  # the *_ipopt columns: Ipopt with MUMPS (the *_band ones: PlanOptions' default)
            d_cold_ip, dci = median_time(lambda: dd.plan_ptp(robot, qa, qb, 0.4, options=oc), reps)
            ob = dd_options(n, tuned, tol)
            ob.cold_newton = False
            ob.second_start = False
            ob.linear_solver = "band"
            d_cold_band, dcb = median_time(lambda: dd.plan_ptp(robot, qa, qb, 0.4, options=ob), reps)
            obw = dd_options(n, tuned, tol)
            obw.warm_newton = False
            obw.linear_solver = "band"
            d_warm_band, dwb = median_time(lambda: dd.plan_ptp(robot, qa, qb2, 0.4, options=obw, warm_start=d), reps)
            d_warm, dw = median_time(lambda: dd.plan_ptp(robot, qa, qb2, 0.4, options=o, warm_start=d), reps)
            oi = dd_options(n, tuned, tol)
            oi.warm_newton = False
            oi.linear_solver = "mumps"
            d_warm_ip, dwi = median_time(lambda: dd.plan_ptp(robot, qa, qb2, 0.4, options=oi, warm_start=d), reps)
            row = {"segments": n, "tuned": tuned,
                   "casadi_build_s": t_build, "casadi_solve_s": c_solve, "casadi_iterations": c["iterations"],
                   "casadi_warm_s": c_warm, "casadi_warm_iterations": cw["iterations"],
                   "ddscara_cold_s": d_cold, "ddscara_cold_iterations": d.iterations,
                   "ddscara_cold_newton_path": d.newton_kkt,
                   "ddscara_cold_ipopt_s": d_cold_ip, "ddscara_cold_ipopt_iterations": dci.iterations,
                   "ratio_cold_ipopt_vs_casadi_solve": d_cold_ip / c_solve,
                   "ddscara_warm_s": d_warm, "ddscara_warm_iterations": dw.iterations,
                   "ddscara_warm_solve_time_s": dw.solve_time, "ddscara_warm_newton_path": dw.newton_kkt,
                   "ddscara_warm_ipopt_s": d_warm_ip, "ddscara_warm_ipopt_iterations": dwi.iterations,
                   "objective_casadi": c["objective"], "objective_ddscara": d.loss,
                   "objective_rel_diff": abs(c["objective"] - d.loss) / c["objective"],
                   "ratio_cold_vs_casadi_solve": d_cold / c_solve,
                   "ratio_cold_vs_casadi_build_plus_solve": d_cold / (t_build + c_solve),
                   "ratio_warm_vs_casadi_warm": d_warm / c_warm,
                   "ddscara_cold_band_s": d_cold_band, "ddscara_cold_band_iterations": dcb.iterations,
                   "ratio_cold_band_vs_casadi_solve": d_cold_band / c_solve,
                   "ratio_cold_band_vs_cold_ipopt": d_cold_band / d_cold_ip,
                   "band_objective_rel_diff": abs(dcb.loss - dci.loss) / dci.loss,
                   "ddscara_warm_band_s": d_warm_band, "ddscara_warm_band_iterations": dwb.iterations,
                   "ratio_warm_band_vs_warm_ipopt": d_warm_band / d_warm_ip,
                   "ratio_warm_band_vs_casadi_warm": d_warm_band / c_warm}
            if not (d.ok and dw.ok and dwi.ok and dci.ok and dcb.ok and dwb.ok and c["status"] == "Solve_Succeeded"
                    and abs(dw.loss - cw["objective"]) <= 1e-7 * cw["objective"]):
                print("FAILED solve", row, file=sys.stderr)
                return 1
            rows.append(row)
    hdr = ("N", "opts", "cas build", "cas solve", "it", "cas warm", "it", "dd cold", "it", "dd warm", "it",
           "cold/cas solve", "cold/(build+solve)", "warm/cas warm", "rel dJ", "dd warm ipopt", "it",
           "dd cold ipopt", "it", "ipopt/cas", "dd cold band", "it", "band/cas", "band/ipopt", "warm band",
           "band/warm ip")
    print(("{:>4} {:>7} " + "{:>10} " * 24).format(*hdr))
    for r in rows:
        print("{:>4} {:>7} {:>8.1f}ms {:>8.2f}ms {:>10} {:>8.2f}ms {:>10} {:>8.2f}ms {:>10} {:>8.2f}ms {:>10} "
              "{:>10.2f} {:>10.3f} {:>10.2f} {:>10.1e} {:>8.2f}ms {:>10} {:>8.2f}ms {:>10} {:>10.2f} "
              "{:>8.2f}ms {:>10} {:>10.2f} {:>10.2f} {:>8.2f}ms {:>10.2f}".format(
                  r["segments"], "tuned" if r["tuned"] else "default", 1e3 * r["casadi_build_s"],
                  1e3 * r["casadi_solve_s"], r["casadi_iterations"], 1e3 * r["casadi_warm_s"],
                  r["casadi_warm_iterations"], 1e3 * r["ddscara_cold_s"], r["ddscara_cold_iterations"],
                  1e3 * r["ddscara_warm_s"], r["ddscara_warm_iterations"], r["ratio_cold_vs_casadi_solve"],
                  r["ratio_cold_vs_casadi_build_plus_solve"], r["ratio_warm_vs_casadi_warm"], r["objective_rel_diff"],
                  1e3 * r["ddscara_warm_ipopt_s"], r["ddscara_warm_ipopt_iterations"],
                  1e3 * r["ddscara_cold_ipopt_s"], r["ddscara_cold_ipopt_iterations"], r["ratio_cold_ipopt_vs_casadi_solve"],
                  1e3 * r["ddscara_cold_band_s"], r["ddscara_cold_band_iterations"], r["ratio_cold_band_vs_casadi_solve"],
                  r["ratio_cold_band_vs_cold_ipopt"], 1e3 * r["ddscara_warm_band_s"], r["ratio_warm_band_vs_warm_ipopt"]))
    if args.out:
        os.makedirs(os.path.dirname(os.path.abspath(args.out)), exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=os.path.dirname(os.path.abspath(args.out)), suffix=".tmp")
        with os.fdopen(fd, "w") as f:
            json.dump({"task": "Table 2, paper_ddscara, tm = 0.4 s", "clock": args.clock, "rows": rows}, f, indent=1)
        os.replace(tmp, args.out)
    return 0


if __name__ == "__main__":
    import warnings
    warnings.simplefilter("ignore", FutureWarning)
    sys.exit(main())
