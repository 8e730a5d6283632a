"""What each new planner limit costs in solve time, and the loss-time front of the Table-2 move
(issues 13 item 3 and 14 items 4-5), in one run.

Moves (paper_ddscara, elbow +1, tm = 0.4 s, N = --segments): the Table-2 move A (0.18, 0.10) m ->
B (0.275, 0.27) m and the first three moves of the square task (Fig. 15). Variants per move:
- default: the seed's formulation;
- zero_boundary_current;
- rate (active): zero_boundary_current + max_current_rate = 0.6 x the largest |di/dt| of the
  zero-boundary plan's interpolant;
- rate (inactive): max_current_rate = 10 x the default plan's largest |di/dt|;
- rms (inactive): rms_current_limit with the preset's Ic = 15 A (rest 0.1 s);
- rms (active): the same with the shoulder's Ic cut to sqrt(0.8) x the RMS the default plan needs;
- peak (active): peak_current_limit with the shoulder's peak current cut to 0.8 x the default plan's peak.
Each variant is solved --repeats times, interleaved (variant order rotated per repeat), with a fresh
plan_ptp call (planner construction included); reported: median wall time (plan.solve_time), median
ratio to the default of the same repeat, the path, the loss relative to the default.
Then the front: dd.loss_time_front of the Table-2 move over --front-range with --front-points.
Writes JSON (--out).
"""
from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import tempfile

import numpy as np

import ddscara as dd


def max_rate(robot, plan):
    """Largest |di/dt| [A/s] of the torque interpolant, central differences inside each segment."""
    tr = plan.trajectory
    h = plan.tm / plan.segments
    d = 1e-7 * h
    kt = np.array([j.torque_constant for j in robot.params.joints])
    worst = 0.0
    for k in range(plan.segments):
        for f in np.linspace(0.001, 0.999, 9):
            t = (k + f) * h
            s = (np.asarray(tr.torque(t + d)) - np.asarray(tr.torque(t - d))) / (2 * d)
            worst = max(worst, float(np.max(np.abs(s) / kt)))
    return worst


def robot_with(base, **joint0):
    p = base.params
    j = p.joints
    for k, v in joint0.items():
        setattr(j[0], k, v)
    p.joints = j
    return dd.Robot(p)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--out", default=None)
    ap.add_argument("--segments", type=int, default=50)
    ap.add_argument("--repeats", type=int, default=7)
    ap.add_argument("--front-range", default="0.15,0.8")
    ap.add_argument("--front-points", type=int, default=14)
    args = ap.parse_args()
    robot = dd.Robot.paper_ddscara()
    n, tm, rest = args.segments, 0.4, 0.1
    ik = lambda p: robot.inverse_kinematics(p, 1)  # noqa: E731
    sq = [(0.10, 0.05), (0.30, 0.05), (0.30, 0.25), (0.10, 0.25)]
    moves = {"table2": (ik((0.18, 0.10)), ik((0.275, 0.27)))}
    for k in range(3):
        moves[f"square{k}"] = (ik(sq[k]), ik(sq[k + 1]))
    rows = []
    for name, (qa, qb) in moves.items():
        base = dd.plan_ptp(robot, qa, qb, tm, segments=n)
        zb_opt = dd.PlanOptions()
        zb_opt.segments, zb_opt.zero_boundary_current = n, True
        zb = dd.plan_ptp(robot, qa, qb, tm, options=zb_opt)
        isq0 = base.loss_per_axis[0] / robot.params.joints[0].resistance
        peak0 = float(np.max(np.abs(base.tau[:, 0]))) / robot.params.joints[0].torque_constant
        variants = {}

        def opts(**kw):
            o = dd.PlanOptions()
            o.segments = n
            for k2, v in kw.items():
                setattr(o, k2, v)
            return o

        variants["default"] = (robot, opts())
        variants["zero_boundary_current"] = (robot, opts(zero_boundary_current=True))
        variants["rate_active"] = (robot, opts(zero_boundary_current=True, max_current_rate=0.6 * max_rate(robot, zb)))
        variants["rate_inactive"] = (robot, opts(max_current_rate=10.0 * max_rate(robot, base)))
        variants["rms_inactive"] = (robot, opts(rms_current_limit=True, duty_cycle_rest=rest))
        ic = float(np.sqrt(0.8 * isq0 / (tm + rest)))
        variants["rms_active"] = (robot_with(robot, continuous_current=ic),
                                  opts(rms_current_limit=True, duty_cycle_rest=rest))
        pk = 0.8 * peak0
        variants["peak_active"] = (robot_with(robot, peak_current=pk, continuous_current=min(ic, 0.5 * pk)),
                                   opts(peak_current_limit=True))
        times = {v: [] for v in variants}
        ratios = {v: [] for v in variants}
        info = {}
        names = list(variants)
        for r in range(args.repeats):
            order = names[r % len(names):] + names[:r % len(names)]
            this = {}
            for v in order:
                rb, o = variants[v]
                p = dd.plan_ptp(rb, qa, qb, tm, options=o)
                if not p.ok:
                    print(f"{name} {v}: FAILED {p.message}", file=sys.stderr)
                    return 1
                this[v] = p.solve_time
                times[v].append(p.solve_time)
                info[v] = {"path": p.path, "loss": p.loss, "certified": p.inertia_certified,
                           "max_limit_violation": p.max_limit_violation}
            for v in names:
                ratios[v].append(this[v] / this["default"])
        for v in names:
            row = {"move": name, "variant": v, "median_ms": 1e3 * statistics.median(times[v]),
                   "median_ratio_to_default": statistics.median(ratios[v]),
                   "loss_ratio_to_default": info[v]["loss"] / info["default"]["loss"], **info[v]}
            rows.append(row)
            print(f"{name:8s} {v:22s} {row['median_ms']:8.2f} ms  x{row['median_ratio_to_default']:5.2f}  "
                  f"loss x{row['loss_ratio_to_default']:.4f}  {row['path']}  certified={row['certified']}")
    lo, hi = (float(x) for x in args.front_range.split(","))
    qa, qb = moves["table2"]
    f = dd.loss_time_front(robot, qa, qb, (lo, hi), args.front_points, segments=n)
    front = {"tm_s": list(f.tm), "dcm_J": list(f.loss), "scurve_J": list(f.scurve_loss), "paths": list(f.paths),
             "solve_times_s": list(f.solve_times), "solve_time_s": f.solve_time}
    print("\nTable-2 move, loss-time front (N = %d):" % n)
    print("| tm [s] | DCM [J] | S-curve [J] | saved | path | solve [ms] |")
    print("|---|---|---|---|---|---|")
    for k in range(len(f.tm)):
        print(f"| {f.tm[k]:.3f} | {f.loss[k]:.4f} | {f.scurve_loss[k]:.4f} | "
              f"{100 * (1 - f.loss[k] / f.scurve_loss[k]):.1f} % | {f.paths[k]} | {1e3 * f.solve_times[k]:.1f} |")
    print(f"whole front {1e3 * f.solve_time:.0f} ms; sum of cold plan_ptp at the same tm for comparison:")
    cold = [dd.plan_ptp(robot, qa, qb, float(t), segments=n) for t in f.tm]
    print(f"  {1e3 * sum(c.solve_time for c in cold):.0f} ms; max |warm - cold| / cold = "
          f"{max(abs(a - c.loss) / c.loss for a, c in zip(f.loss, cold) if c.ok):.2e}")
    front["cold_sum_s"] = sum(c.solve_time for c in cold)
    if args.out:
        os.makedirs(os.path.dirname(os.path.abspath(args.out)), exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=os.path.dirname(os.path.abspath(args.out)), suffix=".tmp")
        with os.fdopen(fd, "w") as fh:
            json.dump({"segments": n, "repeats": args.repeats, "rows": rows, "front": front}, fh, indent=1)
        os.replace(tmp, args.out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
