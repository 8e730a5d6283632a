"""What every ``ddscara`` command shares: exit statuses, the two user-facing errors, the robot
loader, component probing, the argparse value types, point parsing and the result printer.

Nothing here imports a command module, so the commands and the parser import this one and never
each other.
"""
from __future__ import annotations

import argparse
import math
import re
import sys
from pathlib import Path
from types import ModuleType
from typing import TYPE_CHECKING, Callable, Optional

import numpy as np

from .. import simtools
from ..units import DEG

if TYPE_CHECKING:
    from .._ddscara import Robot

EXIT_OK = 0
EXIT_FAILED = 1
EXIT_USAGE = 2
EXIT_MISSING = 3

#: Help text of every command's ``--robot`` option.
ROBOT_HELP = "robot file (TOML, docs/config.md); default: data/paper_ddscara.toml, the seed's DDSCARA"


class UserError(Exception):
    """A mistake in the command's input; reported as one line, exit status 2."""


class MissingComponent(Exception):
    """The extension lacks a component the command needs; exit status 3."""


def extension() -> ModuleType:
    """The ``ddscara`` package (the extension's names re-exported), looked up at call time so that a
    build without a component (or a test hiding one) is seen as it is now."""
    import ddscara  # noqa: PLC0415

    return ddscara


def cpp_default(struct: str, field: str, fallback: float) -> float:
    """The default of ``field`` in the C++ struct ``struct`` (e.g. ``PlanOptions.segments``): argparse
    defaults are read from the structs, the one place they live. ``fallback`` only when the component
    holding the struct is not built (then the command itself reports the missing component)."""
    dd = extension()
    if simtools.missing(dd, struct):
        return fallback
    return getattr(getattr(dd, struct)(), field)


def require(*names: str) -> None:
    """Raises MissingComponent naming every ``ddscara`` attribute (dotted) that is absent."""
    missing = simtools.missing(extension(), *names)
    if missing:
        raise MissingComponent(
            "this build of the ddscara extension lacks " + ", ".join(f"ddscara.{m}" for m in missing)
            + " (build it with the servo/simulator/planner components)")


def default_robot_path() -> Optional[Path]:
    """The example robot file ``data/paper_ddscara.toml``: in a source tree, or the copy installed
    with the package (``ddscara/robots/paper_ddscara.toml``, a link to it in the sources)."""
    package = Path(__file__).parent.parent
    for cand in (package.parent.parent / "data" / "paper_ddscara.toml", package / "robots" / "paper_ddscara.toml"):
        if cand.is_file():
            return cand
    return None


def load_robot(path: Optional[str]) -> tuple[Robot, str, str]:
    """(robot, label, source) for ``--robot`` (None: the paper's platform)."""
    dd = extension()
    if path is None:
        p = default_robot_path()
        if p is not None:
            return dd.Robot.load(str(p)), "the seed's DDSCARA (`data/paper_ddscara.toml`)", ""
        return dd.Robot.paper_ddscara(), "the seed's DDSCARA (embedded preset)", "Robot.paper_ddscara()"
    if not Path(path).exists():
        raise UserError(f"--robot: no such file: {path}")
    # A directory, a device or an empty file: Robot.load names the problem (RobotFileError).
    return dd.Robot.load(path), f"`{Path(path).name}`", path


def require_files(*options: tuple[str, Optional[str]]) -> None:
    """UserError for the first (option, path) whose path is given but is not a file."""
    for opt, p in options:
        if p is not None and not Path(p).is_file():
            raise UserError(f"{opt}: no such file: {p}")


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


def to_joint(robot: Robot, point: np.ndarray, joint: bool, elbow: int, option: str) -> np.ndarray:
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


def one_line(text: str) -> str:
    """``text`` with control characters (a newline or carriage return in an echoed value) escaped,
    so that an error stays one line."""
    return "".join(c if c.isprintable() else repr(c)[1:-1] for c in text)
