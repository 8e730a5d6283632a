"""Warm re-solve from Python with a reusable dd.Planner (issue 14 item 3), in one run.

Table-2 task (paper_ddscara, A (0.18, 0.10) m -> B (0.275, 0.27) m, 0.4 s); the previous plan is the
one for B; each call re-plans to a neighbouring end point (B moved 5 mm, alternating between two
such points so that no call repeats the previous one). Reports per N the median over --calls calls of
- the wall time of `planner.solve_warm(...)` seen from Python (time.perf_counter around the call),
- the C++ figure beside it: `plan.solve_time`, the wall time measured inside Planner::solve_warm,
- the same from `dd.plan_ptp(..., warm_start=...)` (builds its planner per call), for comparison.
Writes JSON (--out).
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


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--out", default=None)
    ap.add_argument("--segments", default="25,50")
    ap.add_argument("--calls", type=int, default=200)
    args = ap.parse_args()
    robot = dd.Robot.paper_ddscara()
    qa = robot.inverse_kinematics((0.18, 0.10), 1)
    qb = robot.inverse_kinematics((0.275, 0.27), 1)
    targets = [robot.inverse_kinematics(p, 1) for p in ((0.278, 0.266), (0.272, 0.274))]
    rows = []
    for n in [int(s) for s in args.segments.split(",")]:
        planner = dd.Planner(robot, segments=n)
        first = planner.solve(qa, qb, 0.4)
        py_wall, cpp_wall, oneshot, paths = [], [], [], set()
        for k in range(args.calls):
            q1 = targets[k % 2]
            t0 = time.perf_counter()
            plan = planner.solve_warm(qa, q1, 0.4, first)
            py_wall.append(time.perf_counter() - t0)
            cpp_wall.append(plan.solve_time)
            paths.add(plan.path)
            if not plan.ok:
                print("FAILED warm solve", plan.message, file=sys.stderr)
                return 1
        for k in range(max(10, args.calls // 4)):
            t0 = time.perf_counter()
            dd.plan_ptp(robot, qa, targets[k % 2], 0.4, segments=n, warm_start=first)
            oneshot.append(time.perf_counter() - t0)
        row = {"segments": n, "calls": args.calls, "paths": sorted(paths),
               "python_planner_warm_median_s": statistics.median(py_wall),
               "cpp_solve_time_median_s": statistics.median(cpp_wall),
               "python_plan_ptp_warm_median_s": statistics.median(oneshot)}
        rows.append(row)
        print(f"N = {n}: Planner.solve_warm {1e3 * row['python_planner_warm_median_s']:.3f} ms (Python wall, median of "
              f"{args.calls}), C++ solve_time {1e3 * row['cpp_solve_time_median_s']:.3f} ms, plan_ptp(warm_start=) "
              f"{1e3 * row['python_plan_ptp_warm_median_s']:.3f} ms; paths {row['paths']}")
    if args.out:
        os.makedirs(os.path.dirname(os.path.abspath(args.out)), exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=os.path.dirname(os.path.abspath(args.out)), suffix=".tmp")
        with os.fdopen(fd, "w") as f:
            json.dump({"task": "Table 2 warm re-solve, paper_ddscara, tm = 0.4 s", "rows": rows}, f, indent=1)
        os.replace(tmp, args.out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
