"""Random-move benchmark of the planner against the CasADi reference, in one run (issue 14).

Moves: paper_ddscara(), start and end angles uniform in 0.9 x the joint limits (seeded), tm uniform
in [0.25, 0.6] s, N = 50, tol 1e-9. Per move, in the same process:
- CasADi 3.8 + its Ipopt 3.14 (tests/python/casadi_hs_reference.py) from eq. (33): solve time only
  (its graph construction is reported apart), objective, status;
- ddscara's default planner (`plan_ptp`, planner construction included): path taken, time, objective;
- ddscara Ipopt only (cold_newton = False, second_start = False): the like-for-like Ipopt comparison;
- each with linear_solver = "mumps" (keys dd_*, ipopt_*; the summary's "default" gaps) and with "band" (our
  banded LDLᵀ behind Ipopt's MA27 interface, PlanOptions' default; keys band_*, ipband_*, *_band).
Times are process CPU time (time.process_time; OPENBLAS_NUM_THREADS=1), as in the issue, with wall
time beside them. Prints a table and a summary (fast-path share, time ratios, objective gaps vs
CasADi) and writes JSON (--out). Exit 77 without casadi.
"""
from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import time

import numpy as np

import ddscara as dd

try:
    import casadi_hs_reference as ref
except ImportError as e:  # casadi is a test-only dependency
    print(f"skipped: {e}", file=sys.stderr)
    sys.exit(77)


def random_moves(robot, count, seed, tm_range=(0.25, 0.6), limit_fraction=0.9):
    rng = np.random.default_rng(seed)
    lo = limit_fraction * np.array([robot.params.joints[i].position_min for i in range(2)])
    hi = limit_fraction * np.array([robot.params.joints[i].position_max for i in range(2)])
    return [(rng.uniform(lo, hi), rng.uniform(lo, hi), float(rng.uniform(*tm_range))) for _ in range(count)]


def timed(fn):
    c0, w0 = time.process_time(), time.perf_counter()
    out = fn()
    return out, time.process_time() - c0, time.perf_counter() - w0


def run_moves(robot, moves, segments=50, tol=1e-9, default_options=None):
    rows = []
    for k, (a, b, tm) in enumerate(moves):
        prob = ref.build(robot, a, b, tm, segments, width=0.1, tol=tol)
        c, c_cpu, c_wall = timed(lambda: ref.run(prob))

        def options(solver, ipopt_only):
            o = dd.PlanOptions()
            o.segments = segments
            o.tol = o.constr_viol_tol = tol
            o.linear_solver = solver
            if ipopt_only:
                o.cold_newton = False
                o.second_start = False
            else:
                for name, value in (default_options or {}).items():
                    setattr(o, name, value)
            return o

        o, oi = options("mumps", False), options("mumps", True)
        d, d_cpu, d_wall = timed(lambda: dd.plan_ptp(robot, a, b, tm, options=o))
        di, di_cpu, di_wall = timed(lambda: dd.plan_ptp(robot, a, b, tm, options=oi))
        ob, obi = options("band", False), options("band", True)
        db, db_cpu, db_wall = timed(lambda: dd.plan_ptp(robot, a, b, tm, options=ob))
        dbi, dbi_cpu, dbi_wall = timed(lambda: dd.plan_ptp(robot, a, b, tm, options=obi))
        c_ok = c["status"] in ("Solve_Succeeded", "Solved_To_Acceptable_Level")
        gap = (d.loss - c["objective"]) / c["objective"] if (c_ok and d.ok) else float("nan")
        gap_i = (di.loss - c["objective"]) / c["objective"] if (c_ok and di.ok) else float("nan")
        rows.append({"move": k, "q_start": list(map(float, a)), "q_end": list(map(float, b)), "tm": tm,
                     "dq": [float(abs(b[i] - a[i])) for i in range(2)],
                     "casadi_status": c["status"], "casadi_iterations": c["iterations"],
                     "casadi_objective": c["objective"], "casadi_cpu_s": c_cpu, "casadi_wall_s": c_wall,
                     "dd_status": str(d.status), "dd_path": d.path, "dd_message": d.message, "dd_iterations": d.iterations,
                     "dd_objective": d.loss, "dd_cpu_s": d_cpu, "dd_wall_s": d_wall, "dd_gap": gap,
                     "ipopt_status": str(di.status), "ipopt_iterations": di.iterations, "ipopt_objective": di.loss,
                     "ipopt_cpu_s": di_cpu, "ipopt_wall_s": di_wall, "ipopt_gap": gap_i,
                     "band_status": str(db.status), "band_path": db.path, "band_iterations": db.iterations,
                     "band_objective": db.loss, "band_cpu_s": db_cpu, "band_wall_s": db_wall,
                     "ipband_status": str(dbi.status), "ipband_iterations": dbi.iterations,
                     "ipband_objective": dbi.loss, "ipband_cpu_s": dbi_cpu, "ipband_wall_s": dbi_wall})
    return rows


#: The paths of the default planner that solve a move without Ipopt from eq. (33) unless a second start asks for it.
NEWTON_PATHS = ("newton_cold", "newton_active_set")


def floor_vs_casadi(rows, path, default_cost, ipopt_cost, casadi_total):
    """(Ipopt alone on the moves off the Newton path, floor) as fractions of casadi_total: the floor counts the
    moves the default planner solved on a Newton path (NEWTON_PATHS) at their own cost, every other move at the
    cost of one Ipopt solve from eq. (33). path, default_cost, ipopt_cost: accessors of a row."""
    newton = [r for r in rows if path(r) in NEWTON_PATHS]
    others = [r for r in rows if path(r) not in NEWTON_PATHS]
    off = sum(ipopt_cost(r) for r in others)
    return off / casadi_total, (sum(default_cost(r) for r in newton) + off) / casadi_total


def summary(rows):
    both = [r for r in rows if r["casadi_status"] == "Solve_Succeeded" and r["dd_status"].startswith("solved")]
    fast = [r for r in rows if r["dd_path"].startswith("newton")]
    s = {"moves": len(rows), "solved_by_both": len(both),
         "casadi_failed": sum(r["casadi_status"] != "Solve_Succeeded" for r in rows),
         "dd_failed": sum(not r["dd_status"].startswith("solved") for r in rows),
         "fast_path_share": len(fast) / max(1, len(rows)),
         "paths": {p: sum(r["dd_path"] == p for r in rows) for p in sorted({r["dd_path"] for r in rows})}}
    for key in ("cpu", "wall"):
        cas = sum(r[f"casadi_{key}_s"] for r in rows)
        s[f"casadi_total_{key}_s"] = cas
        s[f"dd_total_{key}_s"] = sum(r[f"dd_{key}_s"] for r in rows)
        s[f"ipopt_total_{key}_s"] = sum(r[f"ipopt_{key}_s"] for r in rows)
        s[f"ratio_dd_total_vs_casadi_{key}"] = s[f"dd_total_{key}_s"] / cas
        s[f"ratio_ipopt_total_vs_casadi_{key}"] = s[f"ipopt_total_{key}_s"] / cas
        # Over the moves both solved (an infeasible move costs ddscara its second start and continuation).
        cas_b = sum(r[f"casadi_{key}_s"] for r in both)
        s[f"solved_casadi_total_{key}_s"] = cas_b
        s[f"solved_ratio_dd_total_vs_casadi_{key}"] = sum(r[f"dd_{key}_s"] for r in both) / cas_b
        s[f"solved_ratio_ipopt_total_vs_casadi_{key}"] = sum(r[f"ipopt_{key}_s"] for r in both) / cas_b
        ip = [r for r in both if not r["dd_path"].startswith("newton")]
        if ip:
            s[f"ipopt_path_moves_ratio_dd_vs_casadi_{key}"] = (sum(r[f"dd_{key}_s"] for r in ip) /
                                                               sum(r[f"casadi_{key}_s"] for r in ip))
        for pre, base in (("band", "dd"), ("ipband", "ipopt")):
            s[f"{pre}_total_{key}_s"] = sum(r[f"{pre}_{key}_s"] for r in rows)
            s[f"ratio_{pre}_vs_{base}_{key}"] = s[f"{pre}_total_{key}_s"] / s[f"{base}_total_{key}_s"]
            s[f"ratio_{pre}_total_vs_casadi_{key}"] = s[f"{pre}_total_{key}_s"] / cas
            s[f"solved_ratio_{pre}_total_vs_casadi_{key}"] = sum(r[f"{pre}_{key}_s"] for r in both) / cas_b
    # "band" against "mumps": same status, objective difference, same iteration count (per planner).
    for pre, base in (("band", "dd"), ("ipband", "ipopt")):
        st = [r for r in rows if r[f"{pre}_status"] == r[f"{base}_status"]]
        s[f"{pre}_same_status"] = len(st)
        s[f"{pre}_same_iterations"] = sum(r[f"{pre}_iterations"] == r[f"{base}_iterations"] for r in rows)
        ok = [r for r in st if r[f"{base}_status"].startswith("solved")]
        rel = [(r[f"{pre}_objective"] - r[f"{base}_objective"]) / r[f"{base}_objective"] for r in ok]
        s[f"{pre}_max_rel_objective_diff"] = max(map(abs, rel)) if rel else float("nan")
        s[f"{pre}_moves_objective_within_1e9"] = sum(abs(x) <= 1e-9 for x in rel)
        s[f"{pre}_moves_lower_by_1e6"] = sum(x < -1e-6 for x in rel)
        s[f"{pre}_moves_higher_by_1e6"] = sum(x > 1e-6 for x in rel)
    gaps = [r["dd_gap"] for r in both]
    s["max_gap_default"] = max(gaps) if gaps else float("nan")  # the default planner with "mumps"
    s["min_gap_default"] = min(gaps) if gaps else float("nan")
    # The default planner with "band" (PlanOptions' default linear solver): its paths and gaps to CasADi.
    s["band_paths"] = {p: sum(r["band_path"] == p for r in rows) for p in sorted({r["band_path"] for r in rows})}
    s["band_fast_path_share"] = sum(r["band_path"].startswith("newton") for r in rows) / max(1, len(rows))
    gb = [(r["band_objective"] - r["casadi_objective"]) / r["casadi_objective"] for r in rows
          if r["casadi_status"] == "Solve_Succeeded" and r["band_status"].startswith("solved")]
    s["max_gap_band"] = max(gb) if gb else float("nan")
    s["min_gap_band"] = min(gb) if gb else float("nan")
    s["band_worse_than_casadi_1e6"] = sum(g > 1e-6 for g in gb)
    # Ipopt alone with "band" (from eq. 33, the reference's start) against CasADi.
    gib = [(r["ipband_objective"] - r["casadi_objective"]) / r["casadi_objective"] for r in rows
           if r["casadi_status"] == "Solve_Succeeded" and r["ipband_status"].startswith("solved")]
    s["max_gap_ipband"] = max(gib) if gib else float("nan")
    s["ipband_worse_than_casadi_1e6"] = sum(g > 1e-6 for g in gib)
    # The floor of docs/planner.md, "Why the total stays above 1/3": the moves the default ("band") solved on a
    # Newton path (cold, active set) at their own cost (a Newton result only the S-curve start reached includes
    # its Ipopt second start), every other move at the cost of one Ipopt solve from eq. (33) (the Ipopt-only
    # "band" planner's), against CasADi's total; and that Ipopt part alone.
    s["off_newton_ipband_vs_casadi_cpu"], s["floor_vs_casadi_cpu"] = floor_vs_casadi(
        rows, lambda r: r["band_path"], lambda r: r["band_cpu_s"], lambda r: r["ipband_cpu_s"], s["casadi_total_cpu_s"])
    gi = [r["ipopt_gap"] for r in rows if np.isfinite(r["ipopt_gap"])]
    s["max_gap_ipopt_only"] = max(gi) if gi else float("nan")
    s["worse_than_casadi_1e6"] = sum(g > 1e-6 for g in gaps)
    return s


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--out", default=None)
    ap.add_argument("--moves", type=int, default=30)
    ap.add_argument("--seed", type=int, default=14)
    ap.add_argument("--segments", type=int, default=50)
    ap.add_argument("--robot", choices=("ddscara", "reducer"), default="ddscara",
                    help="paper_ddscara() (default) or paper_reducer(100)")
    ap.add_argument("--no-interior-point", action="store_true",
                    help="ddscara default with cold_interior_point = False (the fast path before issue 14's interior point)")
    args = ap.parse_args()
    robot = dd.Robot.paper_ddscara() if args.robot == "ddscara" else dd.Robot.paper_reducer(100.0)
    extra = {"cold_interior_point": False} if args.no_interior_point else None
    rows = run_moves(robot, random_moves(robot, args.moves, args.seed), args.segments, default_options=extra)
    print("{:>3} {:>6} {:>6} {:>5} {:>18} {:>9} {:>9} {:>8} {:>9} {:>9} {:>9} {:>9} {:>9} {:>9} {:>9} {:>9}".format(
        "k", "dq0", "dq1", "tm", "dd path", "J cas", "J dd", "gap", "cas ms", "dd ms", "ipopt ms", "cas it",
        "ipopt it", "band ms", "ipband ms", "ipband it"))
    for r in rows:
        print("{:>3} {:>6.2f} {:>6.2f} {:>5.2f} {:>18} {:>9.4g} {:>9.4g} {:>8.1e} {:>9.1f} {:>9.1f} {:>9.1f} "
              "{:>9} {:>9} {:>9.1f} {:>9.1f} {:>9}".format(r["move"], r["dq"][0], r["dq"][1], r["tm"],
                                   r["dd_path"] if r["dd_status"].startswith("solved") else r["dd_status"],
                                   r["casadi_objective"], r["dd_objective"], r["dd_gap"], 1e3 * r["casadi_cpu_s"],
                                   1e3 * r["dd_cpu_s"], 1e3 * r["ipopt_cpu_s"], r["casadi_iterations"],
                                   r["ipopt_iterations"], 1e3 * r["band_cpu_s"], 1e3 * r["ipband_cpu_s"],
                                   r["ipband_iterations"]))
    s = summary(rows)
    print(json.dumps(s, indent=1))
    if args.out:
        os.makedirs(os.path.dirname(os.path.abspath(args.out)), exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=os.path.dirname(os.path.abspath(args.out)), suffix=".tmp")
        with os.fdopen(fd, "w") as f:
            json.dump({"summary": s, "rows": rows}, f, indent=1)
        os.replace(tmp, args.out)
    return 0


if __name__ == "__main__":
    import warnings
    warnings.simplefilter("ignore", FutureWarning)
    sys.exit(main())
