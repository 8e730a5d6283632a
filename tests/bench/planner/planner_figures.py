"""Figures of the planner for docs/planner.md (Table 2, Figs. 9-10 summary, Fig. 20 tm sweep,
convergence in N). Run as a ctest test (label bench); prints tables and writes JSON (--out) and,
with --plot DIR and matplotlib, PNG figures of the Table-2 task (paths and currents).

Loss model: eq. (29) with i = τ / Kt, k_phase = robot.params.copper_loss_phase_factor (1 here).
S-curve: ddscara.scurve(α = β = 0.2, Table 5), loss by ddscara.copper_loss (exact Coulomb sign).
DCM: ddscara.plan_ptp (Coulomb smoothed, width 0.1 rad/s motor side), loss = transcription's
Simpson sum; also re-evaluated on the interpolant by ddscara.copper_loss.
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

A_XY, B_XY = (0.18, 0.10), (0.275, 0.27)
SQUARE = [(0.10, 0.05), (0.30, 0.05), (0.30, 0.25), (0.10, 0.25), (0.10, 0.05)]


def path_deviation(robot, traj, a, b, n=401):
    """Largest distance [m] of the tool path from the straight segment A-B."""
    t = np.linspace(0.0, traj.duration, n)
    q, _, _ = dd.Trajectory(traj).sample(t)
    xy = robot.forward_kinematics(q)
    a, b = np.asarray(a), np.asarray(b)
    d = b - a
    s = np.clip(((xy - a) @ d) / (d @ d), 0.0, 1.0)
    return float(np.max(np.linalg.norm(xy - (a + s[:, None] * d), axis=1)))


def peak_currents(robot, traj, n=801):
    t = np.linspace(0.0, traj.duration, n)
    q, v, a = dd.Trajectory(traj).sample(t)
    i = robot.feedforward_current(q, v, a)
    return np.max(np.abs(i), axis=0)


def table2(robot, n):
    qa, qb = robot.inverse_kinematics(A_XY, 1), robot.inverse_kinematics(B_XY, 1)
    s = dd.scurve(qa, qb, 0.4, 0.2, 0.2)
    ls = np.asarray(dd.copper_loss(robot, s))
    plan = dd.plan_ptp(robot, qa, qb, 0.4, segments=n)
    lp = np.asarray(plan.loss_per_axis)
    lc = np.asarray(dd.copper_loss(robot, plan.trajectory))
    return {"scurve_per_axis": ls.tolist(), "scurve_total": float(ls.sum()),
            "dcm_per_axis": lp.tolist(), "dcm_total": float(lp.sum()), "dcm_copper_loss_of_interpolant": float(lc.sum()),
            "saved_percent": float(100 * (1 - lp.sum() / ls.sum())), "status": str(plan.status),
            "iterations": plan.iterations,
            "scurve_path_deviation_m": path_deviation(robot, s, A_XY, B_XY),
            "dcm_path_deviation_m": path_deviation(robot, plan.trajectory, A_XY, B_XY),
            "scurve_peak_current_A": peak_currents(robot, s).tolist(),
            "dcm_peak_current_A": peak_currents(robot, plan.trajectory).tolist()}, (qa, qb, s, plan)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--out", default=None)
    ap.add_argument("--plot", default=None)
    args = ap.parse_args()
    out = {"table2": {}, "square_sweep": {}, "convergence": {}}
    robots = {"paper_ddscara": dd.Robot.paper_ddscara(), "paper_reducer(100)": dd.Robot.paper_reducer(100.0)}
    cases = {}
    print("Table 2 task, tm = 0.4 s, N = 100: loss [J] axis 0 / axis 1 / total")
    for name, robot in robots.items():
        r, case = table2(robot, 100)
        out["table2"][name] = r
        cases[name] = case
        print(f"  {name:20s} S-curve {r['scurve_per_axis'][0]:.4f} / {r['scurve_per_axis'][1]:.4f} / {r['scurve_total']:.4f}"
              f"   DCM {r['dcm_per_axis'][0]:.4f} / {r['dcm_per_axis'][1]:.4f} / {r['dcm_total']:.4f}"
              f"   saved {r['saved_percent']:.1f} %   (copper_loss of the DCM interpolant {r['dcm_copper_loss_of_interpolant']:.4f})")
        print(f"  {'':20s} path deviation from the line A-B: S-curve {1e3 * r['scurve_path_deviation_m']:.2f} mm,"
              f" DCM {1e3 * r['dcm_path_deviation_m']:.2f} mm; peak |i| S-curve {np.round(r['scurve_peak_current_A'], 2)} A,"
              f" DCM {np.round(r['dcm_peak_current_A'], 2)} A")
    print("Square task (corners %s m), 100 ms rests, N = 50: loss [J]" % (SQUARE,))
    for name, robot in robots.items():
        wq = [robot.inverse_kinematics(c, 1) for c in SQUARE]
        rows = []
        for tm in (0.30, 0.35, 0.40, 0.45):
            seq = dd.plan_sequence(robot, wq, tm, rest=0.1, segments=50)
            rows.append({"tm": tm, "dcm": seq.loss, "scurve": seq.scurve_loss, "status": str(seq.status),
                         "saved_percent": 100 * (1 - seq.loss / seq.scurve_loss)})
            print(f"  {name:20s} tm = {tm:.2f} s: S-curve {seq.scurve_loss:.4f}  DCM {seq.loss:.4f}"
                  f"  saved {rows[-1]['saved_percent']:.1f} %  ({seq.status})")
        out["square_sweep"][name] = rows
    print("Convergence in N (Table 2 task): objective [J], solve time [ms] (median of 3, incl. construction)")
    for name, robot in robots.items():
        qa, qb = robot.inverse_kinematics(A_XY, 1), robot.inverse_kinematics(B_XY, 1)
        rows = []
        for n in (25, 50, 100, 200):
            ts = []
            for _ in range(3):
                t0 = time.perf_counter()
                p = dd.plan_ptp(robot, qa, qb, 0.4, segments=n)
                ts.append(time.perf_counter() - t0)
            rows.append({"segments": n, "objective": p.loss, "solve_time_s": float(np.median(ts)),
                         "iterations": p.iterations, "copper_loss_of_interpolant": float(np.sum(dd.copper_loss(robot, p.trajectory)))})
            print(f"  {name:20s} N = {n:3d}: J = {p.loss:.8f}  ({p.iterations} it, {1e3 * rows[-1]['solve_time_s']:.1f} ms)"
                  f"  copper_loss(interpolant) = {rows[-1]['copper_loss_of_interpolant']:.8f}")
        out["convergence"][name] = rows
    if args.plot:
        try:
            import matplotlib
            matplotlib.use("Agg")
            import matplotlib.pyplot as plt
        except ImportError:
            plt = None
        if plt is not None:
            os.makedirs(args.plot, exist_ok=True)
            fig, ax = plt.subplots(2, 3, figsize=(13, 7))
            for row, (name, robot) in enumerate(robots.items()):
                qa, qb, s, plan = cases[name]
                t = np.linspace(0, 0.4, 401)
                for lab, tr in (("S-curve", s), ("DCM", plan.trajectory)):
                    q, v, a = dd.Trajectory(tr).sample(t)
                    i = robot.feedforward_current(q, v, a)
                    xy = robot.forward_kinematics(q)
                    ax[row, 0].plot(xy[:, 0], xy[:, 1], label=lab)
                    ax[row, 1].plot(t, i[:, 0], label=lab)
                    ax[row, 2].plot(t, i[:, 1], label=lab)
                ax[row, 0].set_title(f"{name}: tool path [m]")
                ax[row, 1].set_title("axis 0 current [A]")
                ax[row, 2].set_title("axis 1 current [A]")
                ax[row, 0].legend()
            fig.tight_layout()
            fd, tmp = tempfile.mkstemp(dir=args.plot, suffix=".png")
            os.close(fd)
            fig.savefig(tmp, dpi=90)
            os.replace(tmp, os.path.join(args.plot, "planner_table2.png"))
    if args.out:
        d = os.path.dirname(os.path.abspath(args.out))
        os.makedirs(d, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=d, suffix=".tmp")
        with os.fdopen(fd, "w") as f:
            json.dump(out, f, indent=1)
        os.replace(tmp, args.out)
    ok = all(r["status"] == "solved" for r in out["table2"].values())
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
