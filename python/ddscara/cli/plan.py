"""``ddscara plan``: one point-to-point move (DCM or S-curve), its trajectory, PVT and DFF tables."""
from __future__ import annotations

import argparse
import math
import sys
from types import ModuleType
from typing import TYPE_CHECKING, Callable, Union, cast

import numpy as np

from .. import caps
from ..io import json_text, write_csv
from ..units import DEG
from .common import (EXIT_FAILED, EXIT_OK, ROBOT_HELP, UserError, cpp_default, extension, load_robot, number, out_print,
                     parse_point, pos_int, positive, require, to_joint)

if TYPE_CHECKING:
    from .._ddscara import Robot, Trajectory

#: A figure of the ``--json`` output: a number, an array, a name or a list of file names.
InfoValue = Union[float, int, str, np.ndarray, list[str]]


def register(add: Callable[..., argparse.ArgumentParser]) -> None:
    """Adds the ``plan`` sub-command through ``add(name, help, description, examples)``."""
    pp = add("plan", "plan one point-to-point move (DCM or S-curve)",
             """
             Plans a rest-to-rest move from --from to --to in --tm seconds, by the minimum-copper-loss
             planner (--method dcm, eq. 29) or the seed's S-curve (--method scurve). Points are Cartesian
             'X,Y' in metres (suffix mm or cm allowed) or, with --joint, joint angles 'θ1,θ2' in degrees
             (suffix rad allowed). Writes the trajectory CSV (t [s], q [rad], v [rad/s], a [rad/s²], x, y [m],
             dynamics currents [A]) at --rate, optionally a PVT table and the DFF current table, and prints
             the copper loss, peak and RMS currents.
             """,
             ["ddscara plan --from 0.18,0.10 --to 0.275,0.27 --tm 0.4 --out move.csv",
              "ddscara plan --from 180mm,100mm --to 275mm,270mm --tm 0.3 --method scurve --pvt move_pvt.csv",
              "ddscara plan --joint --from -30,118 --to 29,31 --tm 0.4 --dff move_dff.csv",
              "ddscara plan --joint --from -30,118 --to 29,31 --tm 0.4 --front --front-plot front.png"])
    pp.add_argument("--from", dest="start", required=True, metavar="X,Y", help="start point")
    pp.add_argument("--to", dest="end", required=True, metavar="X,Y", help="end point")
    pp.add_argument("--joint", action="store_true", help="points are joint angles (deg) instead of x, y (m)")
    pp.add_argument("--tm", type=positive("--tm"), required=True, metavar="S", help="motion time [s]")
    pp.add_argument("--method", choices=("dcm", "scurve"), default="dcm", help="planner (default dcm)")
    pp.add_argument("--robot", metavar="FILE", help=ROBOT_HELP)
    pp.add_argument("--elbow", type=int, choices=(1, -1), default=1, help="IK branch: +1 θ2 >= 0 (default), -1")
    pp.add_argument("--segments", type=pos_int, default=int(cpp_default("PlanOptions", "segments", 50)), metavar="N",
                    help="collocation segments (dcm; default PlanOptions.segments, %(default)s)")
    pp.add_argument("--alpha", type=number("--alpha"), default=0.2, help="S-curve jerk share α (default 0.2, Table 5)")
    pp.add_argument("--beta", type=number("--beta"), default=0.2, help="S-curve cruise share β (default 0.2, Table 5)")
    pp.add_argument("--rate", type=positive("--rate"), default=1000.0, metavar="HZ",
                    help="sample rate of the trajectory CSV [Hz] (default 1000)")
    pp.add_argument("--out", metavar="FILE", help="trajectory CSV (default: none)")
    pp.add_argument("--pvt", metavar="FILE", help="also write a PVT table (time, position [deg], velocity [deg/s])")
    pp.add_argument("--pvt-period", type=positive("--pvt-period"), default=0.01, metavar="S",
                    help="PVT point spacing [s] (default 0.01)")
    pp.add_argument("--dff", metavar="FILE", help="also write the DFF current table (eq. 25) at --rate")
    pp.add_argument("--json", action="store_true", help="print the figures as JSON instead of text")
    pp.add_argument("--allow-over-limit", action="store_true",
                    help="scurve: write a move that exceeds the torque or peak-current limits (with a warning); "
                         "by default it is an error (exit 1)")
    pp.add_argument("--front", action="store_true",
                    help="instead of one move, the loss-time front: the minimum copper loss over a range of motion "
                         "times (warm-started along tm) beside the S-curve's loss at the same tm (docs/planner-limits.md)")
    pp.add_argument("--front-range", metavar="MIN,MAX", default=None,
                    help="--front: motion-time range [s] (default 0.75·tm to 2·tm)")
    pp.add_argument("--front-points", type=pos_int, default=12, metavar="N",
                    help="--front: motion times in the range (default 12, at most ddscara.MAX_FRONT_POINTS)")
    pp.add_argument("--front-plot", metavar="FILE.png", help="--front: write the plot")
    pp.add_argument("--front-csv", metavar="FILE.csv", help="--front: write the table")
    pp.set_defaults(func=run)


def time_grid(duration: float, rate: float) -> np.ndarray:
    """Uniform samples from 0 to ``duration`` [s] inclusive, spaced at most 1/rate."""
    n = max(int(math.ceil(duration * rate - 1e-9)), 1)
    return np.linspace(0.0, duration, n + 1)


def current_stats(robot: Robot, traj: Trajectory, n: int = 20001) -> dict[str, np.ndarray]:
    """Peak |i| and RMS i over the trajectory's duration, per axis [A], from the dynamics currents
    (eq. 25) on a fine uniform grid (trapezoid rule for the RMS)."""
    t = np.linspace(0.0, float(traj.duration), n)
    q, v, a = traj.sample(t)
    i = np.asarray(robot.feedforward_current(q, v, a))
    rms = np.sqrt(np.trapezoid(i ** 2, t, axis=0) / float(traj.duration))
    return {"peak_A": np.max(np.abs(i), axis=0), "rms_A": rms}


def pvt_table(traj: Trajectory, period: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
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


def limit_excess(robot: Robot, traj: Trajectory, n: int = 20001) -> list[str]:
    """What a trajectory needs beyond the robot's limits, as the planner's torque box (eq. 32) and
    the drives' peak current bound them: motor torque |τ_i| <= ``torque_limit`` [N·m] and dynamics
    current |i_i| (eq. 25) <= ``peak_current`` [A], on a fine uniform grid. Empty when within."""
    t = np.linspace(0.0, float(traj.duration), n)
    q, v, a = (np.asarray(x) for x in traj.sample(t))
    tau = np.max(np.abs(np.asarray(robot.motor_torque(q, v, a))), axis=0)
    cur = np.max(np.abs(np.asarray(robot.feedforward_current(q, v, a))), axis=0)
    out = []
    for k, j in enumerate(robot.params.joints):
        if not tau[k] <= j.torque_limit * (1.0 + 1e-9):
            out.append(f"axis {k} needs {tau[k]:.4g} N·m, above joints[{k}].torque_limit = {j.torque_limit:g} N·m")
        if not cur[k] <= j.peak_current * (1.0 + 1e-9):
            out.append(f"axis {k} needs {cur[k]:.4g} A, above joints[{k}].peak_current = {j.peak_current:g} A")
    return out


def scurve_min_tm(dd: ModuleType, robot: Robot, q0: np.ndarray, q1: np.ndarray, tm: float, alpha: float,
                  beta: float) -> float:
    """Shortest motion time [s] (to 0.1 %) at which the S-curve stays within the limits of
    :func:`limit_excess` (bisection from ``tm``, which exceeds them); NaN if none up to 1e6 x tm.
    ``dd`` is the ``ddscara`` module."""
    def within(x: float) -> bool:
        return not limit_excess(robot, dd.Trajectory(dd.scurve(q0, q1, x, alpha=alpha, beta=beta)), 2001)

    lo, hi = tm, 2.0 * tm
    while not within(hi):
        lo, hi = hi, 2.0 * hi
        if hi > 1e6 * tm:
            return float("nan")
    while hi - lo > 1e-3 * hi:
        mid = 0.5 * (lo + hi)
        lo, hi = (lo, mid) if within(mid) else (mid, hi)
    return hi


def check_plan_sizes(args: argparse.Namespace) -> None:
    """The trajectory/DFF table (tm x rate) and the PVT table (tm / period) against their caps."""
    caps.check(f"--tm {args.tm:g} s at --rate {args.rate:g} Hz", caps.samples(args.tm, args.rate),
               caps.MAX_TRAJECTORY_SAMPLES, "trajectory samples", "lower --rate or --tm")
    if args.pvt:
        caps.check(f"--tm {args.tm:g} s at --pvt-period {args.pvt_period:g} s",
                   caps.samples(args.tm, 1.0 / args.pvt_period), caps.MAX_PVT_POINTS, "PVT points",
                   "raise --pvt-period or lower --tm")
    caps.check(f"--segments {args.segments}", args.segments, caps.MAX_SEGMENTS, "collocation segments")


def _plan_dcm(robot: Robot, q0: np.ndarray, q1: np.ndarray, args: argparse.Namespace,
              info: dict[str, InfoValue]) -> Trajectory | None:
    """The DCM move by the planner; None (after the one-line error) when it finds no trajectory."""
    dd = extension()
    require("plan_ptp")
    if args.segments < 2:
        raise UserError(f"--segments {args.segments}: the planner needs at least 2 segments")
    res = dd.plan_ptp(robot, q0, q1, args.tm, segments=args.segments)
    name = res.status.name
    info["planner_status"] = name
    if not res.ok:
        msg = res.message
        hint = ""
        if res.status == dd.PlanStatus.Infeasible:
            # Bracketing search on the planner's own feasibility (same N), not the optimistic
            # bang-bang estimate.
            t_min = dd.min_motion_time(robot, q0, q1, segments=args.segments, rel_tol=0.02)
            if np.isfinite(t_min):
                hint = (f"; the shortest feasible tm is {t_min:.3g} s (within 2 %, found by a bracketing search "
                        f"on feasibility at N = {args.segments})")
        if not hint:
            est = res.estimated_min_tm
            if np.isfinite(est):
                hint = f"; the shortest feasible tm is estimated at {est:.3g} s (bang-bang estimate, optimistic)"
        print(f"ddscara plan: error: the planner found no trajectory: {name}"
              f"{(' (' + msg + ')') if msg else ''}{hint}", file=sys.stderr)
        return None
    info["planner_objective_J"] = float(np.sum(res.loss_per_axis))
    info["planner_iterations"] = int(res.iterations)
    info["planner_solve_time_s"] = float(res.solve_time)
    return dd.Trajectory(res.trajectory)


def run(args: argparse.Namespace) -> int:
    """``ddscara plan``."""
    if args.front:
        from ..front import front_command  # noqa: PLC0415 (matplotlib only when plotting)

        unused = [o for o, v in (("--method scurve", args.method == "scurve"), ("--out", args.out), ("--pvt", args.pvt),
                                 ("--dff", args.dff), ("--allow-over-limit", args.allow_over_limit)) if v]
        if unused:
            raise UserError(f"--front plans the loss-time front only: {', '.join(unused)} not used with it "
                            "(--front-csv / --front-plot write its table and plot)")
        if args.segments < 2:
            raise UserError(f"--segments {args.segments}: the planner needs at least 2 segments")
        return front_command(args)  # checks --front-points and --segments against their caps itself
    check_plan_sizes(args)
    dd = extension()
    robot, _, _ = load_robot(args.robot)
    p0 = parse_point(args.start, "--from", args.joint)
    p1 = parse_point(args.end, "--to", args.joint)
    q0 = to_joint(robot, p0, args.joint, args.elbow, "--from")
    q1 = to_joint(robot, p1, args.joint, args.elbow, "--to")
    if np.allclose(q0, q1, atol=1e-12):
        raise UserError("--from and --to are the same point: nothing to plan")
    info: dict[str, InfoValue] = {"method": args.method, "tm_s": args.tm, "q_start_rad": q0, "q_end_rad": q1}
    if args.method == "scurve":
        if not (0.0 <= args.beta < 1.0 and 0.0 <= args.alpha <= 1.0 - args.beta):
            raise UserError(f"--alpha {args.alpha} / --beta {args.beta}: need 0 <= beta < 1 and 0 <= alpha <= 1 - beta")
        traj = dd.Trajectory(dd.scurve(q0, q1, args.tm, alpha=args.alpha, beta=args.beta))
        excess = limit_excess(robot, traj)
        if excess:
            info["limits_exceeded"] = excess
            tmin = scurve_min_tm(dd, robot, q0, q1, args.tm, args.alpha, args.beta)
            hint = f"; the S-curve stays within them from tm = {tmin:.3g} s" if np.isfinite(tmin) else ""
            if not args.allow_over_limit:
                print(f"ddscara plan: error: the S-curve exceeds the robot's limits: {'; '.join(excess)}{hint} "
                      "(--allow-over-limit writes it anyway)", file=sys.stderr)
                return EXIT_FAILED
            print(f"ddscara plan: warning: the S-curve exceeds the robot's limits: {'; '.join(excess)}{hint}",
                  file=sys.stderr)
    else:
        planned = _plan_dcm(robot, q0, q1, args, info)
        if planned is None:
            return EXIT_FAILED
        traj = planned
    loss = np.asarray(dd.copper_loss(robot, traj))
    stats = current_stats(robot, traj)
    info.update({"copper_loss_J": loss, "copper_loss_total_J": float(loss.sum()), "peak_current_A": stats["peak_A"],
                 "rms_current_A": stats["rms_A"]})
    written = _write_tables(robot, traj, args, info)
    info["files"] = written
    if args.json:
        sys.stdout.write(json_text(info))
        return EXIT_OK
    out_print(f"method {args.method}, tm = {args.tm:g} s, q {np.degrees(q0).round(3).tolist()}° -> "
              f"{np.degrees(q1).round(3).tolist()}°")
    if "planner_status" in info:
        out_print(f"planner: {info['planner_status']}, {info['planner_iterations']} iterations, "
                  f"{cast(float, info['planner_solve_time_s']) * 1e3:.1f} ms, objective {info['planner_objective_J']:.6g} J")
    out_print(f"copper loss (eq. 29): axis 0 {loss[0]:.6g} J, axis 1 {loss[1]:.6g} J, total {loss.sum():.6g} J")
    out_print(f"peak current: {stats['peak_A'][0]:.4g} A, {stats['peak_A'][1]:.4g} A; "
              f"RMS current: {stats['rms_A'][0]:.4g} A, {stats['rms_A'][1]:.4g} A")
    if args.pvt:
        out_print(f"PVT: {info['pvt_points']} points every {args.pvt_period * 1e3:g} ms, cubic Hermite "
                  f"reconstruction error <= {info['pvt_max_interpolation_error_deg']:.2e} deg")
    for f in written:
        out_print(f"wrote {f}")
    return EXIT_OK


def _write_tables(robot: Robot, traj: Trajectory, args: argparse.Namespace, info: dict[str, InfoValue]) -> list[str]:
    """Writes the trajectory CSV (--out), the PVT table (--pvt) and the DFF table (--dff) that were
    asked for; returns their names."""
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
    return written
