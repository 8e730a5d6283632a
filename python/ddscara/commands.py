"""Implementations of ``ddscara plan``, ``simulate``, ``bode`` and ``tune-filters``.

Kept apart from :mod:`ddscara.cli` (argument parsing, error reporting) so they can be used from
Python too: each takes the parsed ``argparse.Namespace`` and returns an exit status.
"""
from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path
from typing import Any

import numpy as np

from . import plotting as pl
from .cli import DEG, EXIT_FAILED, EXIT_OK, UserError, load_robot, out_print, parse_point, require, to_joint
from .io import atomic_write_text, json_text, read_csv, write_csv, write_json


def _dd() -> Any:
    import ddscara  # noqa: PLC0415

    return ddscara


def time_grid(duration: float, rate: float) -> np.ndarray:
    """Uniform samples from 0 to ``duration`` [s] inclusive, spaced at most 1/rate."""
    n = max(int(math.ceil(duration * rate - 1e-9)), 1)
    return np.linspace(0.0, duration, n + 1)


def current_stats(robot: Any, traj: Any, n: int = 20001) -> dict[str, np.ndarray]:
    """Peak |i| and RMS i over the trajectory's duration, per axis [A], from the dynamics currents
    (eq. 25) on a fine uniform grid (trapezoid rule for the RMS)."""
    t = np.linspace(0.0, float(traj.duration), n)
    q, v, a = traj.sample(t)
    i = np.asarray(robot.feedforward_current(q, v, a))
    rms = np.sqrt(np.trapezoid(i ** 2, t, axis=0) / float(traj.duration))
    return {"peak_A": np.max(np.abs(i), axis=0), "rms_A": rms}


def pvt_table(traj: Any, period: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
    """PVT points every ``period`` [s] (plus the end point): (t, position [rad], velocity [rad/s],
    largest deviation [rad] of the cubic Hermite interpolation of the points from the trajectory)."""
    t = time_grid(float(traj.duration), 1.0 / period)
    q, v, _ = traj.sample(t)
    q, v = np.asarray(q), np.asarray(v)
    # Reconstruction error: a controller interpolating the PVT points by cubic Hermite segments.
    tf = np.linspace(0.0, float(traj.duration), 20 * len(t) + 1)
    qf, _, _ = traj.sample(tf)
    k = np.clip(np.searchsorted(t, tf, side="right") - 1, 0, len(t) - 2)
    h = t[k + 1] - t[k]
    s = ((tf - t[k]) / h)[:, None]
    h00, h10, h01, h11 = 2 * s**3 - 3 * s**2 + 1, s**3 - 2 * s**2 + s, -2 * s**3 + 3 * s**2, s**3 - s**2
    qh = h00 * q[k] + h10 * h[:, None] * v[k] + h01 * q[k + 1] + h11 * h[:, None] * v[k + 1]
    err = float(np.max(np.abs(qh - np.asarray(qf))))
    return t, q, v, err


def _ok_status(plan: Any) -> tuple[bool, str]:
    status = getattr(plan, "status", None)
    ok = getattr(plan, "ok", None)
    if callable(ok):
        ok = ok()
    name = str(getattr(status, "name", status))
    if ok is None:
        ok = name.lower().startswith("solved")
    return bool(ok), name


# ----------------------------------------------------------------------------- plan
def plan(args: argparse.Namespace) -> int:
    """``ddscara plan``."""
    dd = _dd()
    robot, _, _ = load_robot(args.robot)
    p0 = parse_point(args.start, "--from", args.joint)
    p1 = parse_point(args.end, "--to", args.joint)
    q0 = to_joint(robot, p0, args.joint, args.elbow, "--from")
    q1 = to_joint(robot, p1, args.joint, args.elbow, "--to")
    if np.allclose(q0, q1, atol=1e-12):
        raise UserError("--from and --to are the same point: nothing to plan")
    info: dict[str, Any] = {"method": args.method, "tm_s": args.tm, "q_start_rad": q0, "q_end_rad": q1}
    if args.method == "scurve":
        if not (0.0 <= args.beta < 1.0 and 0.0 <= args.alpha <= 1.0 - args.beta):
            raise UserError(f"--alpha {args.alpha} / --beta {args.beta}: need 0 <= beta < 1 and 0 <= alpha <= 1 - beta")
        traj = dd.scurve(q0, q1, args.tm, alpha=args.alpha, beta=args.beta)
    else:
        require("plan_ptp")
        if args.segments < 2:
            raise UserError(f"--segments {args.segments}: the planner needs at least 2 segments")
        res = dd.plan_ptp(robot, q0, q1, args.tm, segments=args.segments)
        ok, name = _ok_status(res)
        info["planner_status"] = name
        if not ok:
            msg = getattr(res, "message", "")
            est = getattr(res, "estimated_min_tm", float("nan"))
            hint = f"; the shortest feasible tm is estimated at {est:.3g} s" if est is not None and np.isfinite(est) else ""
            print(f"ddscara plan: error: the planner found no trajectory: {name}"
                  f"{(' (' + msg + ')') if msg else ''}{hint}", file=sys.stderr)
            return EXIT_FAILED
        traj = res.trajectory
        info["planner_objective_J"] = float(np.sum(res.loss_per_axis))
        info["planner_iterations"] = int(getattr(res, "iterations", -1))
        info["planner_solve_time_s"] = float(getattr(res, "solve_time", float("nan")))
    loss = np.asarray(dd.copper_loss(robot, traj))
    stats = current_stats(robot, traj)
    info.update({"copper_loss_J": loss, "copper_loss_total_J": float(loss.sum()), "peak_current_A": stats["peak_A"],
                 "rms_current_A": stats["rms_A"]})
    t = time_grid(float(traj.duration), args.rate)
    q, v, a = (np.asarray(x) for x in traj.sample(t))
    i = np.asarray(robot.feedforward_current(q, v, a))
    written = []
    if args.out:
        xy = np.asarray(robot.forward_kinematics(q))
        write_csv(args.out, ["t_s", "q0_rad", "q1_rad", "v0_rad_s", "v1_rad_s", "a0_rad_s2", "a1_rad_s2",
                             "x_m", "y_m", "i0_A", "i1_A"],
                  [t, q[:, 0], q[:, 1], v[:, 0], v[:, 1], a[:, 0], a[:, 1], xy[:, 0], xy[:, 1], i[:, 0], i[:, 1]])
        written.append(args.out)
    if args.pvt:
        tp, qp, vp, err = pvt_table(traj, args.pvt_period)
        dt_ms = np.diff(np.concatenate([[0.0], tp])) * 1e3
        write_csv(args.pvt, ["point", "t_s", "dt_ms", "p0_deg", "v0_deg_s", "p1_deg", "v1_deg_s"],
                  [np.arange(len(tp)), tp, dt_ms, qp[:, 0] / DEG, vp[:, 0] / DEG, qp[:, 1] / DEG, vp[:, 1] / DEG])
        info["pvt_points"] = len(tp)
        info["pvt_max_interpolation_error_deg"] = err / DEG
        written.append(args.pvt)
    if args.dff:
        write_csv(args.dff, ["t_s", "i_ff0_A", "i_ff1_A"], [t, i[:, 0], i[:, 1]])
        written.append(args.dff)
    info["files"] = written
    if args.json:
        sys.stdout.write(json_text(info))
    else:
        out_print(f"method {args.method}, tm = {args.tm:g} s, q {np.degrees(q0).round(3).tolist()}° -> "
                  f"{np.degrees(q1).round(3).tolist()}°")
        if "planner_status" in info:
            out_print(f"planner: {info['planner_status']}, {info['planner_iterations']} iterations, "
                      f"{info['planner_solve_time_s'] * 1e3:.1f} ms, objective {info['planner_objective_J']:.6g} J")
        out_print(f"copper loss (eq. 29): axis 0 {loss[0]:.6g} J, axis 1 {loss[1]:.6g} J, total {loss.sum():.6g} J")
        out_print(f"peak current: {stats['peak_A'][0]:.4g} A, {stats['peak_A'][1]:.4g} A; "
                  f"RMS current: {stats['rms_A'][0]:.4g} A, {stats['rms_A'][1]:.4g} A")
        if args.pvt:
            out_print(f"PVT: {info['pvt_points']} points every {args.pvt_period * 1e3:g} ms, cubic Hermite "
                      f"reconstruction error <= {info['pvt_max_interpolation_error_deg']:.2e} deg")
        for f in written:
            out_print(f"wrote {f}")
    return EXIT_OK
