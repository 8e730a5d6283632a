"""``ddscara simulate``: a trajectory file or the square task in closed loop; log, metrics, plot."""
from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import TYPE_CHECKING, Callable, Optional

import numpy as np

from .. import caps
from ..io import read_csv, write_csv, write_json
from .common import (EXIT_FAILED, EXIT_OK, ROBOT_HELP, MissingComponent, UserError, cpp_default, extension, load_robot,
                     out_print, pos_int, positive, require, require_files)

if TYPE_CHECKING:
    from .._ddscara import Robot, Trajectory
    from ..simtools import SimLog

#: Columns a trajectory CSV must have (as ``ddscara plan --out`` writes them).
TRAJ_COLUMNS = ("t_s", "q0_rad", "q1_rad", "v0_rad_s", "v1_rad_s", "a0_rad_s2", "a1_rad_s2")


def register(add: Callable[..., argparse.ArgumentParser]) -> None:
    """Adds the ``simulate`` sub-command through ``add(name, help, description, examples)``."""
    sm = add("simulate", "closed-loop simulation: a trajectory file or the square task",
             """
             Runs the servo (position P, velocity PI with the scheduled filters, current PI, DFF) against
             the simulated plant and writes the log (CSV), the metrics (JSON) and plots into --out.
             The input is a trajectory CSV written by `ddscara plan --out` (columns t_s, q0_rad, q1_rad,
             ...) or the square task of Fig. 15 (--task square) with --tm and --method.
             """,
             ["ddscara simulate --task square --tm 0.4 --method scurve --out sim_square/",
              "ddscara plan --from 0.18,0.10 --to 0.275,0.27 --tm 0.4 --out move.csv && "
              "ddscara simulate --trajectory move.csv --out sim_move/",
              "ddscara simulate --task square --tm 0.3 --no-dff --out sim_nodff/"])
    src = sm.add_mutually_exclusive_group(required=True)
    src.add_argument("--trajectory", metavar="FILE", help="trajectory CSV (from ddscara plan --out)")
    src.add_argument("--task", choices=("square",), help="built-in task (Fig. 15)")
    sm.add_argument("--tm", type=positive("--tm"), default=0.4, metavar="S", help="motion time per move [s]")
    sm.add_argument("--method", choices=("dcm", "scurve"), default="scurve", help="moves of the task")
    sm.add_argument("--segments", type=pos_int, default=int(cpp_default("PlanOptions", "segments", 50)), metavar="N",
                    help="collocation segments (dcm; default PlanOptions.segments, %(default)s)")
    sm.add_argument("--robot", metavar="FILE", help=ROBOT_HELP)
    sm.add_argument("--servo", metavar="FILE", help="servo configuration (TOML); default: the paper's")
    sm.add_argument("--plant", metavar="FILE", help="plant configuration (TOML); default: the paper's")
    sm.add_argument("--no-dff", action="store_true", help="switch the dynamics feedforward off")
    sm.add_argument("--out", metavar="DIR", default="sim_out", help="output directory (default sim_out)")
    sm.add_argument("--quiet", action="store_true", help="no progress output")
    sm.set_defaults(func=run)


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


def trajectory_from_samples(dd: object, robot: Robot, cols: dict[str, np.ndarray]) -> Trajectory:
    """A Trajectory through the samples: cubic Hermite positions and rates on the uniform knots
    (the planner's interpolant class, built from the file's q, v, a). ``dd`` is unused (kept for
    the callers of the former ``ddscara.commands.trajectory_from_samples``)."""
    ext = extension()
    require("CollocationTrajectory")
    t = cols["t_s"]
    x = np.c_[cols["q0_rad"], cols["q1_rad"], cols["v0_rad_s"], cols["v1_rad_s"]]
    a = np.c_[cols["a0_rad_s2"], cols["a1_rad_s2"]]
    tau = np.asarray(robot.motor_torque(x[:, :2], x[:, 2:], a))
    tau_mid = 0.5 * (tau[:-1] + tau[1:])
    try:
        tr = ext.CollocationTrajectory(float(t[-1]), x, a, tau, tau_mid)
    except TypeError:
        raise MissingComponent("this build of the ddscara extension cannot build a trajectory from samples "
                               "(ddscara.CollocationTrajectory(tm, x_knot, a_knot, u_knot, u_mid) is not bound)") from None
    return ext.Trajectory(tr)


def _plot(log: SimLog, what: str, path: Path) -> None:
    """Position, following error and current of both axes against time."""
    from .. import plotting as pl  # noqa: PLC0415 (matplotlib: only when a command plots)

    grid = []
    for k in (0, 1):
        grid.append([
            (f"axis {k}: position", "joint angle [deg]",
             [pl.Series(log.t, np.degrees(log.q_ref[:, k]), "reference", "ref", "--"),
              pl.Series(log.t, np.degrees(log.q[:, k]), "measured", "scurve")]),
            (f"axis {k}: position error", "error [deg]",
             [pl.Series(log.t, np.degrees(log.link_error[:, k]), "link q_ref − θL", "scurve"),
              pl.Series(log.t, np.degrees(log.error[:, k]), "encoder (vs position reference)", "dcm", width=1.0)]),
            (f"axis {k}: current", "current [A]",
             [pl.Series(log.t, log.current[:, k], "q-axis current", "scurve", width=1.0)]
             + ([pl.Series(log.t, log.current_ff[:, k], "DFF part", "dcm", "--", 1.0)] if log.current_ff is not None else [])),
        ])
    notes = [["", f"MAE link {log.mae_link_deg[k]:.3g}°, encoder {log.mae_deg[k]:.3g}° (max {log.max_error_deg[k]:.3g}°)",
              ""] for k in (0, 1)]
    pl.panels(path, f"Closed-loop simulation: {what}", grid, width=15.0, notes=notes)


def run(args: argparse.Namespace) -> int:
    """``ddscara simulate``."""
    from .. import config as cfgmod  # noqa: PLC0415
    from .. import simtools as st  # noqa: PLC0415

    dd = extension()
    caps.check(f"--segments {args.segments}", args.segments, caps.MAX_SEGMENTS, "collocation segments")
    settle = 0.2 if st.missing(dd, "SimOptions") else float(dd.SimOptions().settle_time)
    if not args.trajectory:  # the square task: four moves of tm, each followed by a 0.1 s rest
        caps.check(f"--tm {args.tm:g} s", 4 * (args.tm + 0.1) + settle, caps.MAX_SIMULATED_TIME,
                   "s of simulated time (4 moves, 4 rests of 0.1 s, settle time)")
    robot, label, _ = load_robot(args.robot)
    cols: Optional[dict[str, np.ndarray]] = read_trajectory_csv(args.trajectory) if args.trajectory else None
    if cols is not None:
        caps.check(f"--trajectory {args.trajectory}", float(cols["t_s"][-1]) + settle, caps.MAX_SIMULATED_TIME,
                   "s of simulated time (its duration and the settle time)")
    require_files(("--servo", args.servo), ("--plant", args.plant))
    require("simulate", "ServoConfig.paper_default", "PlantConfig.paper_default")
    servo = cfgmod.load_servo(robot, args.servo)
    if args.no_dff:
        servo.dff_enabled = False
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
    head += ["pos_ref0_rad", "pos_ref1_rad", "q_link0_rad", "q_link1_rad"]
    cols_out += [log.position_reference[:, 0], log.position_reference[:, 1], log.q_link[:, 0], log.q_link[:, 1]]
    if log.current_ff is not None:
        head += ["i_ff0_A", "i_ff1_A"]
        cols_out += [log.current_ff[:, 0], log.current_ff[:, 1]]
    write_csv(out / "log.csv", head, cols_out)
    faults = st.faults_text(log.faults)
    metrics = {"input": what, "robot": label, "dff": not args.no_dff, "mae_deg": log.mae_deg,
               "mae_link_deg": log.mae_link_deg, "max_error_deg": log.max_error_deg, "copper_loss_J": log.copper_loss,
               "copper_loss_total_J": float(np.sum(log.copper_loss)), "peak_current_A": log.peak_current,
               "rms_current_A": log.rms_current, "faults": faults, "duration_s": float(log.t[-1]),
               "trajectory_duration_s": float(traj.duration),
               "settle_s": float(log.t[-1]) - float(traj.duration), "logged_samples": len(log.t)}
    write_json(out / "metrics.json", metrics)
    _plot(log, what, out / "simulate.png")
    if not args.quiet:
        n_in = f"{len(cols['t_s'])} samples, " if cols is not None else ""
        settle = float(log.t[-1]) - float(traj.duration)
        step = float(log.t[1] - log.t[0]) if len(log.t) > 1 else float("nan")
        out_print(f"{what}: input {n_in}{float(traj.duration):.3f} s; simulated {float(traj.duration):.3f} s + "
                  f"{settle:.3f} s settle (the reference holds the end point at rest; the DFF current is its rest "
                  f"value there, with the elastic feedforward plus its model's base ringing); logged {len(log.t)} samples, every {step * 1e3:.3g} ms, over {log.t[-1]:.3f} s")
        out_print(f"MAE link side (q_ref − θL): axis 0 {log.mae_link_deg[0]:.4g}°, axis 1 {log.mae_link_deg[1]:.4g}°; "
                  f"encoder side (vs the position reference): axis 0 {log.mae_deg[0]:.4g}°, axis 1 "
                  f"{log.mae_deg[1]:.4g}°; max error {log.max_error_deg[0]:.4g}°, {log.max_error_deg[1]:.4g}°")
        out_print(f"copper loss: {log.copper_loss[0]:.5g} J + {log.copper_loss[1]:.5g} J = "
                  f"{np.sum(log.copper_loss):.5g} J; peak current {log.peak_current[0]:.4g} A, {log.peak_current[1]:.4g} A")
        out_print(f"wrote {out / 'log.csv'}, {out / 'metrics.json'}, {out / 'simulate.png'}")
    if faults:
        print(f"ddscara simulate: error: the servo faulted: {faults}", file=sys.stderr)
        return EXIT_FAILED
    return EXIT_OK
