"""Implementations of ``ddscara plan``, ``simulate``, ``bode`` and ``tune-filters``.

Kept apart from :mod:`ddscara.cli` (argument parsing, error reporting) so they can be used from
Python too: each takes the parsed ``argparse.Namespace`` and returns an exit status.
"""
from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path
from typing import Any

import numpy as np

from . import caps
from . import plotting as pl
from .cli import DEG, EXIT_FAILED, EXIT_OK, UserError, load_robot, out_print, parse_point, require, to_joint
from .io import json_text, read_csv, write_csv, write_json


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


def limit_excess(robot: Any, traj: Any, n: int = 20001) -> list[str]:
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


def scurve_min_tm(dd: Any, robot: Any, q0: np.ndarray, q1: np.ndarray, tm: float, alpha: float,
                  beta: float) -> float:
    """Shortest motion time [s] (to 0.1 %) at which the S-curve stays within the limits of
    :func:`limit_excess` (bisection from ``tm``, which exceeds them); NaN if none up to 1e6 x tm."""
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
def check_plan_sizes(args: argparse.Namespace) -> None:
    """The trajectory/DFF table (tm x rate) and the PVT table (tm / period) against their caps."""
    caps.check(f"--tm {args.tm:g} s at --rate {args.rate:g} Hz", caps.samples(args.tm, args.rate),
               caps.MAX_TRAJECTORY_SAMPLES, "trajectory samples", "lower --rate or --tm")
    if args.pvt:
        caps.check(f"--tm {args.tm:g} s at --pvt-period {args.pvt_period:g} s",
                   caps.samples(args.tm, 1.0 / args.pvt_period), caps.MAX_PVT_POINTS, "PVT points",
                   "raise --pvt-period or lower --tm")
    caps.check(f"--segments {args.segments}", args.segments, caps.MAX_SEGMENTS, "collocation segments")


def plan(args: argparse.Namespace) -> int:
    """``ddscara plan``."""
    check_plan_sizes(args)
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
        excess = limit_excess(robot, dd.Trajectory(traj))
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
        require("plan_ptp")
        if args.segments < 2:
            raise UserError(f"--segments {args.segments}: the planner needs at least 2 segments")
        res = dd.plan_ptp(robot, q0, q1, args.tm, segments=args.segments)
        ok, name = _ok_status(res)
        info["planner_status"] = name
        if not ok:
            msg = getattr(res, "message", "")
            hint = ""
            if res.status == dd.PlanStatus.Infeasible and hasattr(dd, "min_motion_time"):
                # Bracketing search on the planner's own feasibility (same N), not the optimistic
                # bang-bang estimate.
                t_min = dd.min_motion_time(robot, q0, q1, segments=args.segments, rel_tol=0.02)
                if np.isfinite(t_min):
                    hint = (f"; the shortest feasible tm is {t_min:.3g} s (within 2 %, found by a bracketing search "
                            f"on feasibility at N = {args.segments})")
            if not hint:
                est = getattr(res, "estimated_min_tm", float("nan"))
                if est is not None and np.isfinite(est):
                    hint = f"; the shortest feasible tm is estimated at {est:.3g} s (bang-bang estimate, optimistic)"
            print(f"ddscara plan: error: the planner found no trajectory: {name}"
                  f"{(' (' + msg + ')') if msg else ''}{hint}", file=sys.stderr)
            return EXIT_FAILED
        traj = dd.Trajectory(res.trajectory)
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


# ----------------------------------------------------------------------------- simulate
TRAJ_COLUMNS = ("t_s", "q0_rad", "q1_rad", "v0_rad_s", "v1_rad_s", "a0_rad_s2", "a1_rad_s2")


def read_trajectory_csv(path: str) -> dict[str, np.ndarray]:
    """Reads and checks a trajectory CSV (as written by ``ddscara plan --out``)."""
    if not Path(path).is_file():
        raise UserError(f"--trajectory: no such file: {path}")
    size = Path(path).stat().st_size
    caps.check(f"--trajectory {path}", size, caps.MAX_TRAJECTORY_FILE_BYTES, "bytes")
    cols = read_csv(path)
    missing = [c for c in TRAJ_COLUMNS if c not in cols]
    if missing:
        raise UserError(f"{path}: missing column(s) {', '.join(missing)} (write it with `ddscara plan --out`)")
    t = cols["t_s"]
    if len(t) < 3:
        raise UserError(f"{path}: needs at least 3 samples, has {len(t)}")
    dt = np.diff(t)
    if t[0] != 0.0 or np.any(dt <= 0) or np.max(np.abs(dt - dt.mean())) > 1e-6 * max(dt.mean(), 1e-12) + 1e-9:
        raise UserError(f"{path}: t_s must start at 0 and be uniformly spaced (as `ddscara plan` writes it)")
    for c in TRAJ_COLUMNS:
        if not np.all(np.isfinite(cols[c])):
            raise UserError(f"{path}: column {c} has non-finite values")
    return cols


def trajectory_from_samples(dd: Any, robot: Any, cols: dict[str, np.ndarray]) -> Any:
    """A Trajectory through the samples: cubic Hermite positions and rates on the uniform knots
    (the planner's interpolant class, built from the file's q, v, a)."""
    require("CollocationTrajectory")
    t = cols["t_s"]
    x = np.c_[cols["q0_rad"], cols["q1_rad"], cols["v0_rad_s"], cols["v1_rad_s"]]
    a = np.c_[cols["a0_rad_s2"], cols["a1_rad_s2"]]
    tau = np.asarray(robot.motor_torque(x[:, :2], x[:, 2:], a))
    tau_mid = 0.5 * (tau[:-1] + tau[1:])
    try:
        tr = dd.CollocationTrajectory(float(t[-1]), x, a, tau, tau_mid)
    except TypeError:
        from .cli import MissingComponent  # noqa: PLC0415

        raise MissingComponent("this build of the ddscara extension cannot build a trajectory from samples "
                               "(ddscara.CollocationTrajectory(tm, x_knot, a_knot, u_knot, u_mid) is not bound)") from None
    return dd.Trajectory(tr)


def simulate(args: argparse.Namespace) -> int:
    """``ddscara simulate``."""
    from . import config as cfgmod  # noqa: PLC0415
    from . import simtools as st  # noqa: PLC0415

    dd = _dd()
    caps.check(f"--segments {args.segments}", args.segments, caps.MAX_SEGMENTS, "collocation segments")
    settle = float(getattr(dd.SimOptions(), "settle_time", 0.2)) if hasattr(dd, "SimOptions") else 0.2
    if not args.trajectory:  # the square task: four moves of tm, each followed by a 0.1 s rest
        caps.check(f"--tm {args.tm:g} s", 4 * (args.tm + 0.1) + settle, caps.MAX_SIMULATED_TIME,
                   "s of simulated time (4 moves, 4 rests of 0.1 s, settle time)")
    robot, label, _ = load_robot(args.robot)
    cols = read_trajectory_csv(args.trajectory) if args.trajectory else None
    if cols is not None:
        caps.check(f"--trajectory {args.trajectory}", float(cols["t_s"][-1]) + settle, caps.MAX_SIMULATED_TIME,
                   "s of simulated time (its duration and the settle time)")
    for opt, p in (("--servo", args.servo), ("--plant", args.plant)):
        if p is not None and not Path(p).is_file():
            raise UserError(f"{opt}: no such file: {p}")
    require("simulate", "ServoConfig.paper_default", "PlantConfig.paper_default")
    servo = cfgmod.load_servo(robot, args.servo)
    if args.no_dff:
        st.set_switch(servo, False, "dff_enabled")
    plant = cfgmod.load_plant(robot, args.plant)
    if cols is not None:
        traj = trajectory_from_samples(dd, robot, cols)
        what = f"trajectory {args.trajectory}"
    elif args.method == "scurve":
        _, wq = st.square_waypoints(dd, robot)
        traj = st.scurve_sequence(dd, list(wq), args.tm)
        what = f"square task, S-curve moves, tm = {args.tm:g} s"
    else:
        require("plan_sequence")
        try:
            traj = st.square_trajectories(dd, robot, args.tm, args.segments)["dcm"]
        except RuntimeError as e:  # no trajectory (tm too short): the work ran but failed, one line
            print(f"ddscara simulate: error: {e}", file=sys.stderr)
            return EXIT_FAILED
        what = f"square task, DCM moves ({args.segments} segments), tm = {args.tm:g} s"
    log = st.run_simulation(dd, robot, traj, servo, plant)
    out = Path(args.out)
    head = ["t_s", "q_ref0_rad", "q_ref1_rad", "q0_rad", "q1_rad", "v0_rad_s", "v1_rad_s", "i0_A", "i1_A"]
    cols_out = [log.t, log.q_ref[:, 0], log.q_ref[:, 1], log.q[:, 0], log.q[:, 1], log.v[:, 0], log.v[:, 1],
                log.current[:, 0], log.current[:, 1]]
    if log.current_ff is not None:
        head += ["i_ff0_A", "i_ff1_A"]
        cols_out += [log.current_ff[:, 0], log.current_ff[:, 1]]
    write_csv(out / "log.csv", head, cols_out)
    faults = st.faults_text(log.faults)
    metrics = {"input": what, "robot": label, "dff": not args.no_dff, "mae_deg": log.mae_deg,
               "max_error_deg": log.max_error_deg, "copper_loss_J": log.copper_loss,
               "copper_loss_total_J": float(np.sum(log.copper_loss)), "peak_current_A": log.peak_current,
               "rms_current_A": log.rms_current, "faults": faults, "duration_s": float(log.t[-1]),
               "trajectory_duration_s": float(traj.duration),
               "settle_s": float(log.t[-1]) - float(traj.duration), "logged_samples": len(log.t)}
    write_json(out / "metrics.json", metrics)
    grid = []
    for k in (0, 1):
        grid.append([
            (f"axis {k}: position", "joint angle [deg]",
             [pl.Series(log.t, np.degrees(log.q_ref[:, k]), "reference", "ref", "--"),
              pl.Series(log.t, np.degrees(log.q[:, k]), "measured", "scurve")]),
            (f"axis {k}: following error", "q_ref − q [deg]", [pl.Series(log.t, np.degrees(log.error[:, k]), "", "dcm")]),
            (f"axis {k}: current", "current [A]",
             [pl.Series(log.t, log.current[:, k], "q-axis current", "scurve", width=1.0)]
             + ([pl.Series(log.t, log.current_ff[:, k], "DFF part", "dcm", "--", 1.0)] if log.current_ff is not None else [])),
        ])
    notes = [["", f"MAE {log.mae_deg[k]:.3g}°, max {log.max_error_deg[k]:.3g}°", ""] for k in (0, 1)]
    pl.panels(out / "simulate.png", f"Closed-loop simulation: {what}", grid, width=15.0, notes=notes)
    if not args.quiet:
        n_in = f"{len(cols['t_s'])} samples, " if cols is not None else ""
        settle = float(log.t[-1]) - float(traj.duration)
        step = float(log.t[1] - log.t[0]) if len(log.t) > 1 else float("nan")
        out_print(f"{what}: input {n_in}{float(traj.duration):.3f} s; simulated {float(traj.duration):.3f} s + "
                  f"{settle:.3f} s settle (the reference holds the end point at rest, the DFF current falls to "
                  f"its value there); logged {len(log.t)} samples, every {step * 1e3:.3g} ms, over {log.t[-1]:.3f} s")
        out_print(f"MAE: axis 0 {log.mae_deg[0]:.4g}°, axis 1 {log.mae_deg[1]:.4g}°; max error "
                  f"{log.max_error_deg[0]:.4g}°, {log.max_error_deg[1]:.4g}°")
        out_print(f"copper loss: {log.copper_loss[0]:.5g} J + {log.copper_loss[1]:.5g} J = "
                  f"{np.sum(log.copper_loss):.5g} J; peak current {log.peak_current[0]:.4g} A, {log.peak_current[1]:.4g} A")
        out_print(f"wrote {out / 'log.csv'}, {out / 'metrics.json'}, {out / 'simulate.png'}")
    if faults:
        print(f"ddscara simulate: error: the servo faulted: {faults}", file=sys.stderr)
        return EXIT_FAILED
    return EXIT_OK


# ----------------------------------------------------------------------------- bode
def bode(args: argparse.Namespace) -> int:
    """``ddscara bode``."""
    from . import config as cfgmod  # noqa: PLC0415
    from . import simtools as st  # noqa: PLC0415

    dd = _dd()
    caps.check(f"--points {args.points}", args.points, caps.MAX_FREQUENCY_POINTS, "frequency points")
    robot, _, _ = load_robot(args.robot)
    j1 = robot.params.joints[1]
    th2 = args.theta2 * DEG
    if not (j1.position_min <= th2 <= j1.position_max):
        raise UserError(f"--theta2 {args.theta2:g}° is outside the elbow's joint limits "
                        f"[{j1.position_min / DEG:.1f}°, {j1.position_max / DEG:.1f}°]")
    if args.fmin >= args.fmax:
        raise UserError(f"--fmin {args.fmin:g} Hz must be below --fmax {args.fmax:g} Hz")
    for opt, p in (("--servo", args.servo), ("--plant", args.plant)):
        if p is not None and not Path(p).is_file():
            raise UserError(f"{opt}: no such file: {p}")
    require("frequency_response", "ServoConfig.paper_default", "PlantConfig.paper_default")
    servo_on = cfgmod.load_servo(robot, args.servo)
    servo_off = cfgmod.load_servo(robot, args.servo)
    st.set_switch(servo_off, False, "filters_enabled")
    plant = cfgmod.load_plant(robot, args.plant)
    f = np.logspace(np.log10(args.fmin), np.log10(args.fmax), args.points)
    on = st.frequency_response(dd, robot, servo_on, plant, th2, args.axis, f)
    off = st.frequency_response(dd, robot, servo_off, plant, th2, args.axis, f)
    peaks = st.peaks_of(off)
    out = Path(args.out)
    write_csv(out / "bode.csv", ["f_Hz", "mag_no_filters_dB", "phase_no_filters_deg", "mag_filters_dB",
                                 "phase_filters_deg"],
              [off.f, off.mag_db, off.phase_deg, np.interp(off.f, on.f, on.mag_db), np.interp(off.f, on.f, on.phase_deg)])
    def entry(b: Any, servo: Any) -> dict[str, Any]:
        e = st.margins_entry(b)
        if hasattr(dd, "closed_loop_stability") and servo.outer_loop_divider == 1:
            sr = dd.closed_loop_stability(robot, servo, plant, th2)  # exact, both axes closed
            e.update(stable=bool(sr.stable), spectral_radius=float(sr.spectral_radius),
                     dominant_Hz=float(sr.dominant_frequency),
                     slowest_mode_Hz=float(sr.slowest_mode_frequency),
                     slowest_mode_damping_ratio=float(sr.slowest_mode_damping_ratio))
        return e

    m = {"theta2_deg": args.theta2, "axis": args.axis, "without_filters": entry(off, servo_off),
         "with_filters": entry(on, servo_on), "resonance_peaks_Hz_dB": peaks}
    write_json(out / "margins.json", m)
    pl.bode(out / "bode.png", f"Open loop of axis {args.axis} at θ2 = {args.theta2:g}°",
            [("without filters", off.f, off.mag_db, off.phase_deg, "off"),
             ("with filters", on.f, on.mag_db, on.phase_deg, "on")],
            margins={"without filters": st.margin_mark(off), "with filters": st.margin_mark(on)})
    for name, b, key in (("without filters", off, "without_filters"), ("with filters", on, "with_filters")):
        e = m[key]
        stab = (f"; sampled-data loop {'stable' if e['stable'] else 'UNSTABLE'} (spectral radius "
                f"{e['spectral_radius']:.5f}, {e['dominant_Hz']:.0f} Hz; slowest mode {e['slowest_mode_Hz']:.3g} Hz, "
                f"ζ = {e['slowest_mode_damping_ratio']:.3f})") if "stable" in e else ""
        xs = ", ".join(f"{fx:.4g} Hz ({px:.3g}°)" for fx, px in zip(e["crossings_Hz"], e["crossing_phase_margins_deg"]))
        out_print(f"{name}: phase margin {b.phase_margin_deg:.3g}° at the crossover {b.crossover_hz:.4g} Hz "
                  f"(0 dB crossings: {xs or 'none'}), gain margin {b.gain_margin_db:.3g} dB{stab}")
    out_print("resonance peaks (no filters): " + (", ".join(f"{fp:.4g} Hz ({mp:+.1f} dB)" for fp, mp in peaks) or "none"))
    out_print(f"wrote {out / 'bode.csv'}, {out / 'margins.json'}, {out / 'bode.png'}")
    return EXIT_OK


# ----------------------------------------------------------------------------- tune-filters
def parse_grid(text: str) -> np.ndarray:
    """'A:B:N' [deg] -> N angles [rad] from A to B."""
    parts = text.split(":")
    try:
        if len(parts) != 3:
            raise ValueError
        a, b, n = float(parts[0]), float(parts[1]), int(parts[2])
    except ValueError:
        raise UserError(f"--theta2 '{text}': expected A:B:N (degrees, degrees, count), e.g. 0:150:11") from None
    if n < 2 or not (math.isfinite(a) and math.isfinite(b)) or b <= a:
        raise UserError(f"--theta2 '{text}': need B > A and N >= 2")
    caps.check(f"--theta2 '{text}'", n, caps.MAX_TUNE_POSTURES, "postures",
               "the posture schedule holds at most this many knots")
    return np.linspace(a, b, n) * DEG


def tune_filters(args: argparse.Namespace) -> int:
    """``ddscara tune-filters``."""
    from . import config as cfgmod  # noqa: PLC0415

    dd = _dd()
    robot, _, _ = load_robot(args.robot)
    j1 = robot.params.joints[1]
    grid = (parse_grid(args.theta2) if args.theta2 is not None
            else np.linspace(j1.position_min, j1.position_max, 9))
    if grid[0] < j1.position_min - 1e-12 or grid[-1] > j1.position_max + 1e-12:
        raise UserError(f"--theta2 {args.theta2}: the grid leaves the elbow's joint limits "
                        f"[{j1.position_min / DEG:.1f}°, {j1.position_max / DEG:.1f}°]")
    if args.min_frequency < 0:
        raise UserError(f"--min-frequency {args.min_frequency:g} Hz must be >= 0")
    if args.plant is not None and not Path(args.plant).is_file():
        raise UserError(f"--plant: no such file: {args.plant}")
    require("tune_filters_detailed", "ServoConfig.paper_default", "PlantConfig.paper_default")
    plant = cfgmod.load_plant(robot, args.plant)
    from . import simtools as st  # noqa: PLC0415

    base = cfgmod.load_servo(robot, args.servo if Path(args.servo).is_file() else None)
    st.set_switch(base, False, "filters_enabled")
    res = dd.tune_filters_detailed(robot, base, plant, theta2_grid=[float(x) for x in grid],
                                   max_filters=args.max_filters, min_frequency=args.min_frequency,
                                   keep_low_pass=not args.no_low_pass, optimize_shape=args.heuristic is None,
                                   compensate_antiresonance=args.heuristic == "compensate")
    tuned = res.servo
    st.set_switch(tuned, True, "filters_enabled")
    target = Path(args.output or args.servo)
    if not res.stable and not args.force:
        raise UserError(f"the tuned loop is NOT stable at every grid posture (largest spectral radius "
                        f"{res.max_spectral_radius:.5f}); not writing {target} (--force writes it anyway)")
    how = "model-based shape search" if args.heuristic is None else f"{args.heuristic} heuristic"
    cfgmod.dump_config(tuned, target, header=(
        "ddscara servo configuration (SI units; field reference: docs/config.md).\n"
        f"Filters placed by `ddscara tune-filters` ({how}) on {len(grid)} postures θ2 from "
        f"{np.degrees(grid[0]):g} to {np.degrees(grid[-1]):g} deg."))
    pm, ms = res.worst_phase_margin_deg, res.worst_peak_sensitivity_db
    stable = "stable" if res.stable else "NOT stable"
    out_print(f"tuned filter schedules ({how}) on {len(grid)} postures from {np.degrees(grid[0]):g}° to "
              f"{np.degrees(grid[-1]):g}°: loop {stable} at every grid posture, worst phase margin "
              f"{pm[0]:.1f}° / {pm[1]:.1f}°, worst peak sensitivity {ms[0]:.2f} / {ms[1]:.2f} dB (axis 0 / 1); "
              f"wrote {target}")
    return EXIT_OK
