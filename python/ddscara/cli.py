"""The ``ddscara`` command line: ``reproduce``, ``plan``, ``simulate``, ``bode``, ``tune-filters``, ``sweep``.

Every user mistake (bad file, unreachable point, wrong units, missing option) ends in ONE line on
standard error, ``ddscara <command>: error: ...``, and a non-zero exit status; tracebacks are
reserved for bugs (set ``DDSCARA_DEBUG=1`` to see them for user errors too).

Exit status: 0 success, 1 the work ran but failed (a report section, a solver), 2 usage or input
error, 3 this build of the extension lacks a needed component.
"""
from __future__ import annotations

import argparse
import math
import os
import re
import sys
import textwrap
from pathlib import Path
from typing import Any, Callable, NoReturn, Optional, Sequence

import numpy as np

EXIT_OK = 0
EXIT_FAILED = 1
EXIT_USAGE = 2
EXIT_MISSING = 3

DEG = math.pi / 180.0


class UserError(Exception):
    """A mistake in the command's input; reported as one line, exit status 2."""


class MissingComponent(Exception):
    """The extension lacks a component the command needs; exit status 3."""


# ----------------------------------------------------------------------------- helpers
def _dd() -> Any:
    import ddscara  # noqa: PLC0415

    return ddscara


def default_robot_path() -> Optional[Path]:
    """The example robot file ``data/paper_ddscara.toml``: in a source tree, or the copy installed
    with the package (``ddscara/robots/paper_ddscara.toml``, a link to it in the sources)."""
    here = Path(__file__).parent
    for cand in (here.parent.parent / "data" / "paper_ddscara.toml", here / "robots" / "paper_ddscara.toml"):
        if cand.is_file():
            return cand
    return None


def load_robot(path: Optional[str]) -> tuple[Any, str, str]:
    """(robot, label, source) for ``--robot`` (None: the paper's platform)."""
    dd = _dd()
    if path is None:
        p = default_robot_path()
        if p is not None:
            return dd.Robot.load(str(p)), "the seed's DDSCARA (`data/paper_ddscara.toml`)", ""
        return dd.Robot.paper_ddscara(), "the seed's DDSCARA (embedded preset)", "Robot.paper_ddscara()"
    if not Path(path).exists():
        raise UserError(f"--robot: no such file: {path}")
    # A directory, a device or an empty file: Robot.load names the problem (RobotFileError).
    return dd.Robot.load(path), f"`{Path(path).name}`", path


def require(*names: str) -> None:
    """Raises MissingComponent naming every ``ddscara`` attribute (dotted) that is absent."""
    dd = _dd()
    missing = []
    for n in names:
        obj: Any = dd
        for part in n.split("."):
            obj = getattr(obj, part, None)
            if obj is None:
                break
        if obj is None:
            missing.append(n)
    if missing:
        raise MissingComponent(
            "this build of the ddscara extension lacks " + ", ".join(f"ddscara.{m}" for m in missing)
            + " (build it with the servo/simulator/planner components)")


_LEN = {"m": 1.0, "mm": 1e-3, "cm": 1e-2}
_ANG = {"deg": DEG, "°": DEG, "rad": 1.0}
_NUM = re.compile(r"^\s*([-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?)\s*([a-zA-Z°]*)\s*$")


def parse_point(text: str, option: str, joint: bool) -> np.ndarray:
    """Parses ``"X,Y"`` into SI units: metres (Cartesian; unit suffix m, mm or cm, default m) or
    radians (joint; suffix deg or rad, default deg). Raises UserError with the reason."""
    parts = [p for p in re.split(r"[,;\s]+", text.strip()) if p]
    if len(parts) != 2:
        raise UserError(f"{option}: expected two comma-separated values 'X,Y', got '{text}'")
    out = []
    for p in parts:
        m = _NUM.match(p)
        if not m:
            raise UserError(f"{option}: '{p}' is not a number with an optional unit")
        val, unit = float(m.group(1)), m.group(2).lower()
        if not math.isfinite(val):
            raise UserError(f"{option}: '{p}' is not finite")
        if joint:
            if unit in _LEN:
                raise UserError(f"{option}: '{p}' is a length, but --joint coordinates are angles (deg or rad)")
            if unit and unit not in _ANG:
                raise UserError(f"{option}: unknown angle unit '{unit}' in '{p}' (use deg or rad)")
            out.append(val * _ANG.get(unit or "deg", DEG))
        else:
            if unit in _ANG:
                raise UserError(f"{option}: '{p}' is an angle, but Cartesian coordinates are lengths "
                                "(m, mm or cm); add --joint for joint angles")
            if unit and unit not in _LEN:
                raise UserError(f"{option}: unknown length unit '{unit}' in '{p}' (use m, mm or cm)")
            out.append(val * _LEN.get(unit or "m", 1.0))
    return np.asarray(out, dtype=float)


def to_joint(robot: Any, point: np.ndarray, joint: bool, elbow: int, option: str) -> np.ndarray:
    """Joint angles [rad] of a parsed point; unreachable Cartesian targets become UserError."""
    if joint:
        lim = [(j.position_min, j.position_max) for j in robot.params.joints]
        for k in range(2):
            if not lim[k][0] <= point[k] <= lim[k][1]:
                raise UserError(
                    f"{option}: joint {k} angle {point[k] / DEG:.2f}° is outside the joint limits "
                    f"[{lim[k][0] / DEG:.1f}°, {lim[k][1] / DEG:.1f}°]")
        return point
    try:
        return np.asarray(robot.inverse_kinematics(point, elbow), dtype=float)
    except ValueError as e:
        hint = ""
        if float(np.hypot(*point)) > 10.0 * float(np.sum(robot.link_length)):
            hint = " (Cartesian values are in metres; write e.g. 180mm for millimetres)"
        raise UserError(f"{option}: {e}{hint}") from None


def positive(name: str) -> Callable[[str], float]:
    """argparse type: a finite number > 0."""

    def conv(s: str) -> float:
        try:
            v = float(s)
        except ValueError:
            raise argparse.ArgumentTypeError(f"'{s}' is not a number") from None
        if not math.isfinite(v) or v <= 0:
            raise argparse.ArgumentTypeError(f"{name} must be > 0, got {s}")
        return v

    return conv


def number(name: str) -> Callable[[str], float]:
    """argparse type: a finite number (NaN and inf are refused)."""

    def conv(s: str) -> float:
        try:
            v = float(s)
        except ValueError:
            raise argparse.ArgumentTypeError(f"'{s}' is not a number") from None
        if not math.isfinite(v):
            raise argparse.ArgumentTypeError(f"{name} must be finite, got {s}")
        return v

    return conv


def pos_int(s: str) -> int:
    """argparse type: an integer >= 1."""
    try:
        v = int(s)
    except ValueError:
        raise argparse.ArgumentTypeError(f"'{s}' is not an integer") from None
    if v < 1:
        raise argparse.ArgumentTypeError(f"must be >= 1, got {s}")
    return v


def out_print(*a: object) -> None:
    """Result lines go to stdout."""
    print(*a, file=sys.stdout)


# ----------------------------------------------------------------------------- reproduce
def cmd_reproduce(args: argparse.Namespace) -> int:
    """Runs the seed's study and writes the report."""
    from . import reproduce as rp  # noqa: PLC0415

    robot, label, source = load_robot(args.robot)
    sections = None
    if args.only:
        bad = [s for s in args.only if s not in rp.SECTION_KEYS]
        if bad:
            raise UserError(f"--only: unknown section(s) {', '.join(bad)} (choose from {', '.join(rp.SECTION_KEYS)})")
        sections = tuple(args.only)
    from . import caps  # noqa: PLC0415

    if args.segments is not None:
        caps.check(f"--segments {args.segments}", args.segments, caps.MAX_SEGMENTS, "collocation segments")
    if args.tm:
        caps.check(f"--tm ({len(args.tm)} values)", len(args.tm), caps.MAX_TM_VALUES, "motion times")
        for tm in args.tm:  # the square task: four moves of tm, each followed by a 0.1 s rest, + settle
            caps.check(f"--tm {tm:g} s", 4 * (tm + 0.1) + 0.2, caps.MAX_SIMULATED_TIME, "s of simulated time "
                       "(square task: 4 moves, 4 rests of 0.1 s, settle time)")
    settings = rp.Settings.make(quick=args.quick, segments=args.segments, sections=sections,
                                tm_list=tuple(args.tm) if args.tm else None)
    res = rp.run(robot, Path(args.out), settings, robot_label=label, robot_source=source, quiet=args.quiet)
    if not args.quiet:
        out_print(f"report: {res.report_md} and {res.report_html} ({res.seconds:.1f} s)")
    if res.errors:
        for k, m in res.errors:
            print(f"ddscara reproduce: error: section {k} failed: {m}", file=sys.stderr)
        return EXIT_FAILED
    return EXIT_OK


# ----------------------------------------------------------------------------- plan
def cmd_plan(args: argparse.Namespace) -> int:
    """Plans one move and writes the trajectory (and PVT / DFF tables)."""
    from . import commands  # noqa: PLC0415

    return commands.plan(args)


def cmd_simulate(args: argparse.Namespace) -> int:
    """Closed-loop simulation of a trajectory file or a task."""
    from . import commands  # noqa: PLC0415

    return commands.simulate(args)


def cmd_bode(args: argparse.Namespace) -> int:
    """Frequency response at a posture, with and without filters."""
    from . import commands  # noqa: PLC0415

    return commands.bode(args)


def cmd_defaults(args: argparse.Namespace) -> int:
    """Writes a complete default configuration file."""
    from . import config as cfgmod  # noqa: PLC0415

    dd = _dd()
    robot, label, _ = load_robot(args.robot)
    if args.kind == "robot":
        text = robot.to_toml()
    elif args.kind == "servo":
        require("ServoConfig.paper_default")
        text = cfgmod.config_toml(dd.ServoConfig.paper_default(robot), header=(
            f"ddscara servo configuration: ServoConfig.paper_default for {label}.\n"
            "SI units (angles rad, rates rad/s, currents A, voltages V, frequencies Hz unless the comment says rad/s).\n"
            "Use with --servo FILE; a file may also give only the keys it changes. Field reference: docs/config.md."))
    else:
        require("PlantConfig.paper_default")
        text = cfgmod.config_toml(dd.PlantConfig.paper_default(robot), header=(
            f"ddscara plant configuration: PlantConfig.paper_default for {label}.\n"
            "SI units. Use with --plant FILE; a file may also give only the keys it changes. Field reference: docs/config.md."))
    if args.out:
        from .io import atomic_write_text  # noqa: PLC0415

        atomic_write_text(args.out, text)
        out_print(f"wrote {args.out}")
    else:
        sys.stdout.write(text)
    return EXIT_OK


def cmd_tune_filters(args: argparse.Namespace) -> int:
    """Places filters at the resonances and writes the θ2 schedule into the servo file."""
    from . import commands  # noqa: PLC0415

    return commands.tune_filters(args)


def cmd_sweep(args: argparse.Namespace) -> int:
    """Design sweep (robot variants x moves x tm) from a file, serial or on Dask workers."""
    from . import sweep_cmd  # noqa: PLC0415

    return sweep_cmd.run(args)


# ----------------------------------------------------------------------------- parser
class _Parser(argparse.ArgumentParser):
    """ArgumentParser whose errors are one line and exit status 2."""

    def error(self, message: str) -> NoReturn:
        self.exit(EXIT_USAGE, f"{self.prog}: error: {one_line(message)} (see {self.prog} --help)\n")


def one_line(text: str) -> str:
    """``text`` with control characters (a newline or carriage return in an echoed value) escaped,
    so that an error stays one line."""
    return "".join(c if c.isprintable() else repr(c)[1:-1] for c in text)


def _fmt(prog: str) -> argparse.HelpFormatter:
    return argparse.RawDescriptionHelpFormatter(prog, max_help_position=32, width=100)


def _examples(*lines: str) -> str:
    return "examples:\n" + "\n".join("  " + ln for ln in lines)


def build_parser() -> argparse.ArgumentParser:
    """The full argument parser (exposed for documentation and tests)."""
    p = _Parser(prog="ddscara", formatter_class=_fmt,
                description="Motion-control core for direct-drive SCARA arms (Liu et al., IEEE Access 2024).",
                epilog=_examples("ddscara reproduce --out out/",
                                 "ddscara plan --from 0.18,0.10 --to 0.275,0.27 --tm 0.4 --out move.csv",
                                 "ddscara <command> --help"))
    from . import __version__ as version  # type: ignore[attr-defined]  # noqa: PLC0415

    p.add_argument("--version", action="version", version=f"ddscara {version}")
    sub = p.add_subparsers(dest="command", metavar="<command>", parser_class=_Parser)

    def add(name: str, help_: str, desc: str, examples: Sequence[str]) -> argparse.ArgumentParser:
        sp = sub.add_parser(name, help=help_, description=textwrap.dedent(desc).strip(), formatter_class=_fmt,
                            epilog=_examples(*examples))
        return sp

    robot_help = "robot file (TOML, docs/config.md); default: data/paper_ddscara.toml, the seed's DDSCARA"

    # reproduce
    r = add("reproduce", "run the seed's whole study and write a report",
            """
            Runs the study of Liu et al. (2024) on a robot and writes DIR/report.md, DIR/report.html,
            PNG figures and the data behind each figure (CSV/JSON): coupling (Figs. 3-4), Table 2 with
            Figs. 9-10, Bode plot and filters (Fig. 13), DFF on/off (Fig. 14) and the square task
            (Figs. 16-20, Table 6). Exit status 1 if any section failed (the report says which and why).
            """,
            ["ddscara reproduce --out out/", "ddscara reproduce --robot my_arm.toml --out my_report/",
             "ddscara reproduce --quick --out /tmp/preview   # fewer segments, two motion times"])
    r.add_argument("--robot", metavar="FILE", help=robot_help)
    r.add_argument("--out", metavar="DIR", default="out", help="output directory (default: out)")
    r.add_argument("--quick", action="store_true",
                   help="reduced setting: 20 collocation segments, tm = 0.3 and 0.4 s, shorter Bode sweep")
    r.add_argument("--segments", type=pos_int, metavar="N", help="collocation segments per move (default 50)")
    r.add_argument("--tm", type=positive("--tm"), nargs="+", metavar="S", help="motion times of the square task [s]")
    r.add_argument("--only", nargs="+", metavar="SECTION",
                   help="run only these sections (and those they need: table2_dcm needs table2_scurve): "
                        "coupling table2_scurve table2_dcm bode dff square")
    r.add_argument("--quiet", action="store_true", help="no progress bar, no summary line")
    r.set_defaults(func=cmd_reproduce)

    # plan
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
              "ddscara plan --joint --from -30,118 --to 29,31 --tm 0.4 --dff move_dff.csv"])
    pp.add_argument("--from", dest="start", required=True, metavar="X,Y", help="start point")
    pp.add_argument("--to", dest="end", required=True, metavar="X,Y", help="end point")
    pp.add_argument("--joint", action="store_true", help="points are joint angles (deg) instead of x, y (m)")
    pp.add_argument("--tm", type=positive("--tm"), required=True, metavar="S", help="motion time [s]")
    pp.add_argument("--method", choices=("dcm", "scurve"), default="dcm", help="planner (default dcm)")
    pp.add_argument("--robot", metavar="FILE", help=robot_help)
    pp.add_argument("--elbow", type=int, choices=(1, -1), default=1, help="IK branch: +1 θ2 >= 0 (default), -1")
    pp.add_argument("--segments", type=pos_int, default=50, metavar="N", help="collocation segments (dcm)")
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
    pp.set_defaults(func=cmd_plan)

    # simulate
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
    sm.add_argument("--segments", type=pos_int, default=50, metavar="N", help="collocation segments (dcm)")
    sm.add_argument("--robot", metavar="FILE", help=robot_help)
    sm.add_argument("--servo", metavar="FILE", help="servo configuration (TOML); default: the paper's")
    sm.add_argument("--plant", metavar="FILE", help="plant configuration (TOML); default: the paper's")
    sm.add_argument("--no-dff", action="store_true", help="switch the dynamics feedforward off")
    sm.add_argument("--out", metavar="DIR", default="sim_out", help="output directory (default sim_out)")
    sm.add_argument("--quiet", action="store_true", help="no progress output")
    sm.set_defaults(func=cmd_simulate)

    # bode
    bd = add("bode", "frequency response of an axis at a posture, with and without filters",
             """
             Computes the open-loop frequency response of the velocity loop of one axis at the posture θ2,
             without and with the servo's scheduled filters, its resonance peaks and margins, and writes
             a CSV and a PNG Bode plot into --out.
             """,
             ["ddscara bode --theta2 47 --out bode47/", "ddscara bode --theta2 90 --axis 0 --fmax 2000"])
    bd.add_argument("--theta2", type=number("--theta2"), default=47.0, metavar="DEG", help="elbow angle θ2 [deg] (default 47)")
    bd.add_argument("--axis", type=int, choices=(0, 1), default=1, help="axis (default 1, the elbow)")
    bd.add_argument("--robot", metavar="FILE", help=robot_help)
    bd.add_argument("--servo", metavar="FILE", help="servo configuration (TOML); default: the paper's")
    bd.add_argument("--plant", metavar="FILE", help="plant configuration (TOML); default: the paper's")
    bd.add_argument("--fmin", type=positive("--fmin"), default=1.0, metavar="HZ", help="lowest frequency [Hz]")
    bd.add_argument("--fmax", type=positive("--fmax"), default=3000.0, metavar="HZ",
                    help="highest frequency [Hz] (default 3000)")
    bd.add_argument("--points", type=pos_int, default=600, metavar="N", help="frequency points (log spaced)")
    bd.add_argument("--out", metavar="DIR", default="bode_out", help="output directory (default bode_out)")
    bd.set_defaults(func=cmd_bode)

    # tune-filters
    tf = add("tune-filters", "place filters at the resonances and write the θ2 schedule",
             """
             Finds the resonance peaks of each axis over a grid of postures θ2 (filters off), places
             Bi-Quad filters (eq. 24) on them and writes the resulting θ2 schedules into the servo
             configuration file (--servo, updated in place atomically, or --output). By default the
             model chooses each filter's shape (notch, gain-lowering Bi-Quad or none) for the smallest
             worst-case peak sensitivity of both axes over the grid, keeping the sampled-data loop
             stable at every grid posture; --heuristic uses shapes from the peak widths instead.
             """,
             ["ddscara tune-filters --servo servo.toml", "ddscara tune-filters --servo servo.toml --output tuned.toml"
              " --theta2 -150:150:13", "ddscara bode --servo servo.toml --theta2 47"])
    tf.add_argument("--servo", metavar="FILE", required=True,
                    help="servo configuration (TOML) to update; created from the paper's defaults if absent")
    tf.add_argument("--output", metavar="FILE", help="write the tuned configuration here instead of --servo")
    tf.add_argument("--robot", metavar="FILE", help=robot_help)
    tf.add_argument("--plant", metavar="FILE", help="plant configuration (TOML); default: the paper's")
    tf.add_argument("--theta2", metavar="A:B:N", default=None,
                    help="posture grid: N points from A to B degrees (default: 9 over the elbow's joint range)")
    tf.add_argument("--min-frequency", type=number("--min-frequency"), default=0.0, metavar="HZ",
                    help="ignore resonance peaks below this frequency [Hz] (default 0: none)")
    try:  # the bank's capacity is a build option (DDSCARA_MAX_FILTERS); slot 0 is the low-pass
        max_filters = int(getattr(_dd(), "MAX_FILTERS", 6)) - 1
    except Exception:  # noqa: BLE001 (--help must work without the extension)
        max_filters = 5
    tf.add_argument("--max-filters", type=int, choices=range(1, max_filters + 1), default=3, metavar="N",
                    help=f"resonances treated per axis, 1 … {max_filters} (default 3)")
    tf.add_argument("--heuristic", choices=("notch", "compensate"), default=None,
                    help="shapes from the peak widths instead of the model-based search: notches, or two-mass "
                         "compensating Bi-Quads (zero at the resonance, pole at the anti-resonance)")
    tf.add_argument("--no-low-pass", action="store_true", help="drop the low-pass of slot 0 (default: keep it)")
    tf.add_argument("--force", action="store_true",
                    help="write the configuration even if the tuned loop is not stable at every grid posture")
    tf.set_defaults(func=cmd_tune_filters)

    # sweep
    sw = add("sweep", "design sweep: robot variants x moves x tm, serial or on Dask workers",
             """
             Plans every case of a sweep file (robot variants x moves x motion times; format in
             docs/batch.md) and writes into --out: sweep.csv (one row per case: parameters, status,
             copper loss, peak currents), sweep.parquet (with pyarrow), task_loss.csv, loss_vs_tm.png
             and best_variant.png, and prints the task loss per variant and tm. Runs in this process,
             on a LocalCluster of N worker processes (--workers) or on a running Dask scheduler
             (--scheduler); needs `pip install 'ddscara[dask]'` (pandas; dask for the cluster).
             Exit status 1 if some cases failed (the table says which and why).
             """,
             ["ddscara sweep docs/examples/motor_sizing.toml --workers 2 --out sizing/",
              "ddscara sweep sweep.toml --scheduler tcp://10.0.0.5:8786 --out big_sweep/"])
    sw.add_argument("config", metavar="CONFIG.toml", help="sweep file (docs/batch.md)")
    where = sw.add_mutually_exclusive_group()
    where.add_argument("--scheduler", metavar="ADDRESS", help="address of a running Dask scheduler")
    where.add_argument("--workers", type=pos_int, metavar="N",
                       help="start a LocalCluster of N worker processes (one thread each)")
    sw.add_argument("--out", metavar="DIR", default="sweep_out", help="output directory (default sweep_out)")
    sw.add_argument("--quiet", action="store_true", help="no progress bar, no summary")
    sw.set_defaults(func=cmd_sweep)

    # defaults
    df = add("defaults", "write a complete default robot, servo or plant file to start from",
             """
             Prints (or writes with --out) every field of the default configuration for the robot:
             the robot file itself, ServoConfig.paper_default or PlantConfig.paper_default, as TOML with
             the unit of each field in a comment. Edit the copy and pass it with --robot / --servo / --plant.
             """,
             ["ddscara defaults servo --out my_servo.toml", "ddscara defaults plant --robot my_arm.toml",
              "ddscara defaults robot > my_arm.toml"])
    df.add_argument("kind", choices=("robot", "servo", "plant"), help="which configuration")
    df.add_argument("--robot", metavar="FILE", help=robot_help)
    df.add_argument("--out", metavar="FILE", help="output file (default: standard output)")
    df.set_defaults(func=cmd_defaults)
    return p


_VALUE_OPTIONS = ("--from", "--to", "--tm", "--theta2", "--alpha", "--beta")


def _join_negative_values(argv: list[str]) -> list[str]:
    """``--from -30,118`` -> ``--from=-30,118``: argparse would take "-30,118" for an option."""
    out: list[str] = []
    i = 0
    while i < len(argv):
        a = argv[i]
        if a in _VALUE_OPTIONS and i + 1 < len(argv) and re.match(r"^-[\d.]", argv[i + 1]):
            out.append(f"{a}={argv[i + 1]}")
            i += 2
            continue
        out.append(a)
        i += 1
    return out


def main(argv: Optional[list[str]] = None) -> int:
    """Entry point of the ``ddscara`` console script; returns the exit status (130 after Ctrl-C,
    also when it comes inside a long call into the extension: :mod:`ddscara.interrupt`)."""
    try:
        from .interrupt import cli_guard  # noqa: PLC0415

        with cli_guard():
            return _main(argv)
    except KeyboardInterrupt:  # before the command started (imports, parsing) or as it ended
        print("ddscara: interrupted", file=sys.stderr)
        return 130


def _main(argv: Optional[list[str]]) -> int:
    parser = build_parser()
    argv = _join_negative_values(list(sys.argv[1:] if argv is None else argv))
    try:
        args = parser.parse_args(argv)
    except SystemExit as e:  # --help, --version, usage errors (already printed)
        return int(e.code) if isinstance(e.code, int) else EXIT_USAGE
    if getattr(args, "func", None) is None:
        parser.print_help(sys.stderr)
        return EXIT_USAGE
    prog = f"ddscara {args.command}"
    from .interrupt import set_label  # noqa: PLC0415

    set_label(prog)
    debug = os.environ.get("DDSCARA_DEBUG", "") not in ("", "0")
    try:
        return int(args.func(args))
    except MissingComponent as e:
        print(f"{prog}: error: {one_line(str(e))}", file=sys.stderr)
        return EXIT_MISSING
    except UserError as e:
        if debug:
            raise
        print(f"{prog}: error: {one_line(str(e))}", file=sys.stderr)
        return EXIT_USAGE
    except (ValueError, OSError) as e:
        # ConfigError / RobotFileError derive from ValueError: bad configuration files, bad values.
        if debug:
            raise
        msg = str(e).strip().splitlines()[0] if str(e).strip() else type(e).__name__
        print(f"{prog}: error: {one_line(msg)}", file=sys.stderr)
        return EXIT_USAGE
    except KeyboardInterrupt:
        print(f"{prog}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
