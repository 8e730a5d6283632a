"""The loss–time (Pareto) front of one move: ``ddscara plan --front`` (issue 14 item 4).

The minimum copper loss J*(tm) of eq. (29) at each motion time of a grid, planned by
:func:`ddscara.loss_time_front` (C++, warm-started along tm), beside the loss of the seed's S-curve
(Table 5, α = β = 0.2 by default) at the same tm. Printed as a table (or JSON) and optionally written
as a CSV table and a PNG plot (both written to a temporary name and renamed).

The command-line wiring lives in the CLI package; :func:`front_command` takes its parsed arguments
(the ``plan`` command's ``--from/--to/--joint/--elbow/--robot/--segments/--alpha/--beta/--json/--tm``
plus ``--front-range``, ``--front-points``, ``--front-plot`` and ``--front-csv``).
"""
from __future__ import annotations

import argparse
import sys
from dataclasses import dataclass
from typing import Any, Callable, Optional, Sequence

import numpy as np
import numpy.typing as npt

from . import caps
from .io import PathLike, json_text, write_csv

#: Default share of --tm at the short and long ends of the front when --front-range is not given.
DEFAULT_RANGE_FACTORS = (0.75, 2.0)
#: Default number of motion times on the front.
DEFAULT_POINTS = 12


@dataclass(frozen=True)
class FrontTable:
    """The front of one move, arrays over the points in increasing tm (SI units)."""

    tm: np.ndarray                     #: motion times [s], shape (P,)
    loss: np.ndarray                   #: minimum loss J*(tm) [J] (NaN where the plan failed), (P,)
    loss_per_axis: np.ndarray          #: [J], (P, 2)
    scurve_loss: np.ndarray            #: S-curve loss at the same tm [J], (P,)
    scurve_loss_per_axis: np.ndarray   #: [J], (P, 2)
    ok: np.ndarray                     #: plan succeeded, bool (P,)
    paths: tuple[str, ...]             #: the planner path per point (newton_warm, newton_cold, ipopt...)
    solve_time: float                  #: wall time of the whole front [s]

    @property
    def saving(self) -> np.ndarray:
        """Relative saving of the planned move over the S-curve, 1 - J* / J_S [-], (P,)."""
        return 1.0 - self.loss / self.scurve_loss


def compute_front(robot: Any, q_start: npt.ArrayLike, q_end: npt.ArrayLike, tm_range: Sequence[float],
                  points: int = DEFAULT_POINTS, segments: int = 50, alpha: float = 0.2, beta: float = 0.2,
                  options: Any = None) -> FrontTable:
    """The front of q_start -> q_end [rad] over tm_range = (tm_min, tm_max) [s] at `points` motion times.

    Raises ConfigError (a ValueError) for a bad range, points outside [1, dd.MAX_FRONT_POINTS] (checked
    in C++ before anything is allocated) or bad end points / options.
    """
    import ddscara as dd  # noqa: PLC0415 (the compiled extension, loaded on use)

    q0 = np.asarray(q_start, dtype=float).reshape(2)
    q1 = np.asarray(q_end, dtype=float).reshape(2)
    lo, hi = (float(x) for x in tm_range)
    f = dd.loss_time_front(robot, q0, q1, (lo, hi), int(points), segments=segments, options=options,
                           alpha=alpha, beta=beta)
    return FrontTable(tm=np.asarray(f.tm), loss=np.asarray(f.loss), loss_per_axis=np.asarray(f.loss_per_axis),
                      scurve_loss=np.asarray(f.scurve_loss), scurve_loss_per_axis=np.asarray(f.scurve_loss_per_axis),
                      ok=np.asarray(f.ok, dtype=bool), paths=tuple(f.paths), solve_time=float(f.solve_time))


def format_front(table: FrontTable) -> str:
    """The front as a text table: tm, DCM loss per axis and total, S-curve total, saving."""
    lines = ["   tm [s]   DCM axis 0 / 1 / total [J]         S-curve total [J]   saved   path"]
    for k in range(len(table.tm)):
        if table.ok[k]:
            dcm = (f"{table.loss_per_axis[k, 0]:9.4f} / {table.loss_per_axis[k, 1]:8.4f} / {table.loss[k]:9.4f}")
            saved = f"{100.0 * table.saving[k]:5.1f} %"
        else:
            dcm, saved = f"{'no plan':>34s}", "    -  "
        lines.append(f"{table.tm[k]:9.4f}   {dcm}   {table.scurve_loss[k]:17.4f}   {saved}   {table.paths[k]}")
    lines.append(f"({len(table.tm)} motion times, {table.solve_time:.2f} s)")
    return "\n".join(lines)


def write_front_png(table: FrontTable, path: PathLike, title: str = "Loss–time front") -> None:
    """Plots J*(tm) and the S-curve's loss against tm (log loss axis) and writes a PNG atomically."""
    import matplotlib  # noqa: PLC0415

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt  # noqa: PLC0415

    from .plotting import save  # noqa: PLC0415 (atomic PNG write)

    fig, ax = plt.subplots(figsize=(6.4, 4.2))
    ax.plot(table.tm, table.scurve_loss, "o--", label="S-curve (Table 5)")
    ax.plot(table.tm[table.ok], table.loss[table.ok], "o-", label="DCM (minimum loss, eq. 29)")
    ax.set_yscale("log")
    ax.set_xlabel("motion time tm [s]")
    ax.set_ylabel("copper loss [J]")
    ax.set_title(title)
    ax.grid(True, which="both", alpha=0.35)
    ax.legend()
    save(fig, path)


def write_front_csv(table: FrontTable, path: PathLike) -> None:
    """tm, DCM loss per axis and total, S-curve loss per axis and total, ok (1/0); atomic."""
    write_csv(path, ["tm_s", "dcm0_J", "dcm1_J", "dcm_J", "scurve0_J", "scurve1_J", "scurve_J", "ok"],
              [table.tm, table.loss_per_axis[:, 0], table.loss_per_axis[:, 1], table.loss,
               table.scurve_loss_per_axis[:, 0], table.scurve_loss_per_axis[:, 1], table.scurve_loss,
               table.ok.astype(int)])


def parse_range(text: Optional[str], tm: float) -> tuple[float, float]:
    """``"MIN,MAX"`` [s] -> (MIN, MAX); None: DEFAULT_RANGE_FACTORS x tm. ValueError on bad text."""
    if text is None:
        return DEFAULT_RANGE_FACTORS[0] * tm, DEFAULT_RANGE_FACTORS[1] * tm
    parts = text.split(",")
    try:
        lo, hi = (float(p) for p in parts)
    except ValueError:
        raise ValueError(f"--front-range {text!r}: expected MIN,MAX in seconds, e.g. 0.3,0.8") from None
    if not (np.isfinite(lo) and np.isfinite(hi) and 0.0 < lo <= hi):
        raise ValueError(f"--front-range {text!r}: need 0 < MIN <= MAX (finite, seconds)")
    return lo, hi


Resolver = Callable[[argparse.Namespace], tuple[Any, np.ndarray, np.ndarray]]


def _default_resolver(args: argparse.Namespace) -> tuple[Any, np.ndarray, np.ndarray]:
    """Robot and joint end points from the plan command's arguments, by the CLI's own helpers."""
    from .cli import load_robot, parse_point, to_joint  # noqa: PLC0415

    robot, _, _ = load_robot(args.robot)
    q0 = to_joint(robot, parse_point(args.start, "--from", args.joint), args.joint, args.elbow, "--from")
    q1 = to_joint(robot, parse_point(args.end, "--to", args.joint), args.joint, args.elbow, "--to")
    return robot, np.asarray(q0, dtype=float), np.asarray(q1, dtype=float)


def front_command(args: argparse.Namespace, resolve: Optional[Resolver] = None) -> int:
    """``ddscara plan --front``: computes the front, prints it (text or ``--json``), writes
    ``--front-plot`` (PNG) and ``--front-csv`` if given. Returns the exit code (0; 1 when no point of
    the front could be planned). ``resolve`` maps the arguments to (robot, q_start, q_end) [rad]
    (default: the CLI's load_robot / parse_point / to_joint)."""
    import ddscara as dd  # noqa: PLC0415

    points = int(getattr(args, "front_points", DEFAULT_POINTS))
    caps.check(f"--front-points {points}", points, int(dd.MAX_FRONT_POINTS), "motion times")
    segments = int(getattr(args, "segments", 50))
    caps.check(f"--segments {segments}", segments, caps.MAX_SEGMENTS, "collocation segments")
    lo, hi = parse_range(getattr(args, "front_range", None), float(args.tm))
    robot, q0, q1 = (resolve or _default_resolver)(args)
    if np.allclose(q0, q1, atol=1e-12):
        raise ValueError("--from and --to are the same point: no move, no front")
    table = compute_front(robot, q0, q1, (lo, hi), points, segments=segments,
                          alpha=float(getattr(args, "alpha", 0.2)), beta=float(getattr(args, "beta", 0.2)))
    if getattr(args, "front_csv", None):
        write_front_csv(table, args.front_csv)
    if getattr(args, "front_plot", None):
        write_front_png(table, args.front_plot)
    if getattr(args, "json", False):
        sys.stdout.write(json_text({"tm_s": table.tm, "dcm_loss_J": table.loss, "dcm_loss_per_axis_J": table.loss_per_axis,
                         "scurve_loss_J": table.scurve_loss, "scurve_loss_per_axis_J": table.scurve_loss_per_axis,
                         "ok": table.ok, "paths": list(table.paths), "solve_time_s": table.solve_time}))
    else:
        print(format_front(table))
    if not table.ok.any():
        print("ddscara plan --front: error: no motion time of the range could be planned", file=sys.stderr)
        return 1
    return 0
