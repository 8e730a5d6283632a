"""What the sections of one ``ddscara reproduce`` run share: the settings, the run's context
(extension, robot, output folder, cache, summary), the derived arms and configurations, and the
sentences that place a computed figure beside the seed's."""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from types import ModuleType
from typing import TYPE_CHECKING, Any, Optional

import numpy as np

from .. import simtools as st
from ..progress import Progress
from ..report import Note
from .seed import SEED

if TYPE_CHECKING:
    from .._ddscara import PlantConfig, Robot, ServoConfig


@dataclass
class Settings:
    """How much work a run does. ``quick`` is the reduced setting for tests and previews."""

    quick: bool = False
    segments: int = 50  #: collocation segments per move (planner)
    tm_list: tuple[float, ...] = SEED["square_tm"]  #: motion times of the square task [s]
    bode_points: int = 600  #: frequency points of the Bode sweep
    bode_fmin: float = 1.0  #: [Hz]
    bode_fmax: float = 3000.0  #: [Hz]
    coupling_samples: int = 801
    reducer_ratio: float = 100.0
    sections: Optional[tuple[str, ...]] = None  #: run only these section keys (None = all)

    @staticmethod
    def make(quick: bool = False, **overrides: Any) -> "Settings":
        """Full or quick defaults, then any explicit overrides (None values are ignored)."""
        s = Settings(quick=quick)
        if quick:
            s.segments = 20
            s.tm_list = (0.3, 0.4)
            s.bode_points = 200
            s.coupling_samples = 201
        for k, v in overrides.items():
            if v is not None:
                setattr(s, k, v)
        return s


@dataclass
class Context:
    """State shared by the sections of one run."""

    dd: ModuleType  #: the ddscara module
    robot: Robot  #: the robot under study (the "DDSCARA")
    robot_label: str
    out: Path
    settings: Settings
    #: Key figures of the run by section (written to summary.json): JSON values.
    summary: dict[str, Any] = field(default_factory=dict)
    #: Results one section leaves for another (the reducer arm, the S-curve rows, the plant).
    cache: dict[object, Any] = field(default_factory=dict)
    files: list[str] = field(default_factory=list)
    prog: Optional[Progress] = None

    def status(self, text: str) -> None:
        """Shows what is being computed now on the progress bar (if any)."""
        if self.prog is not None:
            self.prog.label(text)

    def path(self, name: str) -> Path:
        """Absolute path of an output file; remembers it for the file list."""
        self.files.append(name)
        return self.out / name

    def require(self, *names: str) -> None:
        """Raises MissingApiError naming every attribute of ddscara that is absent."""
        st.require(self.dd, *names)


# ----------------------------------------------------------------------------- derived arms
def with_ratio(dd: ModuleType, robot: Robot, N: float) -> Robot:
    """A copy of ``robot`` with reduction ratio N on both joints (links and motors unchanged)."""
    p = robot.params
    joints = p.joints
    for j in joints:
        j.ratio = float(N)
    p.joints = joints
    return dd.Robot(p)


MOTOR_FIELDS = ("rotor_inertia", "ratio", "viscous", "coulomb", "torque_constant", "resistance", "inductance",
                "continuous_current", "peak_current", "torque_limit")


def reducer_variant(dd: ModuleType, robot: Robot, N: float) -> Robot:
    """The robot's arm (links, lumped bodies, limits) driven by the reducer preset's motors with
    ratio N (`Robot.paper_reducer(N)`): the seed's "SCARA with reducers" for the same arm. For the
    paper's platform this is exactly `Robot.paper_reducer(N)`."""
    p = robot.params
    ref = dd.Robot.paper_reducer(N).params.joints
    joints = p.joints
    for j, r in zip(joints, ref):
        for f in MOTOR_FIELDS:
            setattr(j, f, getattr(r, f))
    p.joints = joints
    return dd.Robot(p)


def table2_task(ctx: Context) -> tuple[np.ndarray, np.ndarray, Robot]:
    """(q at A, q at B [rad], the reducer arm) of the Table 2 move; the arm is built once per run."""
    qA = np.asarray(ctx.robot.inverse_kinematics(SEED["table2_A"], 1))
    qB = np.asarray(ctx.robot.inverse_kinematics(SEED["table2_B"], 1))
    if "reducer" not in ctx.cache:
        ctx.cache["reducer"] = reducer_variant(ctx.dd, ctx.robot, ctx.settings.reducer_ratio)
    return qA, qB, ctx.cache["reducer"]


def servo_plant(ctx: Context, *, dff: bool = True, filters: bool = True,
                dff_model: Optional[str] = None) -> tuple[ServoConfig, PlantConfig]:
    """Paper-default servo (with the given switches; ``dff_model`` "Rigid"/"Elastic" overrides the preset's
    feedforward model) and plant configurations for the robot."""
    servo = st.paper_servo(ctx.dd, ctx.robot, dff=dff, filters=filters, dff_model=dff_model)
    if "plant" not in ctx.cache:
        ctx.cache["plant"] = st.paper_plant(ctx.dd, ctx.robot)
    return servo, ctx.cache["plant"]


def check_faults(log: st.SimLog, what: str) -> None:
    """RuntimeError naming the faults if the servo latched any during ``what``."""
    txt = st.faults_text(log.faults)
    if txt:
        raise RuntimeError(f"the servo faulted during {what}: {txt}")


def sample(traj: st.AnyTrajectory, n: int = 801) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(t, q, v, a) of a trajectory on n uniform samples over its duration."""
    import ddscara as dd  # noqa: PLC0415

    return st.sample(dd, traj, n)


def currents(robot: Robot, q: np.ndarray, v: np.ndarray, a: np.ndarray) -> np.ndarray:
    """Dynamics currents τ/Kt [A] (eq. 25) at many states, shape (n, 2)."""
    return np.asarray(robot.feedforward_current(q, v, a))


def reach_annulus(robot: Robot) -> tuple[float, float]:
    """(r_min, r_max) of the workspace [m]: the annulus within the elbow's joint limits."""
    r_min, r_max = robot.workspace_annulus()
    return float(r_min), float(r_max)


# ----------------------------------------------------------------------------- comparisons
def pct_change(new: float, old: float) -> float:
    """(new - old) / old in percent."""
    return 100.0 * (new - old) / old if old != 0 else float("nan")


def compare_value(name: str, value: float, seed: float, unit: str, rel_tol: float = 0.25) -> Note:
    """A sentence placing a computed figure beside the seed's, with the relative difference.

    For percentages (unit "%") the difference is in percentage points and ``rel_tol`` × 100 is
    the tolerance in points.
    """
    if unit == "%":
        dp = value - seed
        ok = abs(dp) <= 100.0 * rel_tol * 0.4
        return Note(f"{name}: computed **{value:.1f} %**, seed {seed:.1f} % ({dp:+.1f} percentage points); "
                    + ("the computed figure agrees with the seed's within ±" if ok else "the computed figure differs "
                       "from the seed's by more than ±") + f"{100 * rel_tol * 0.4:.0f} points.",
                    "agree" if ok else "differ")
    d = pct_change(value, seed)
    agree = abs(d) <= 100.0 * rel_tol
    word = "agrees with" if agree else ("is above" if d > 0 else "is below")
    return Note(
        f"{name}: computed **{value:.3g} {unit}**, seed {seed:.3g} {unit} "
        f"({d:+.0f} %); the computed figure {word} the seed's"
        + (f" within ±{100 * rel_tol:.0f} %." if agree else f" by more than ±{100 * rel_tol:.0f} %."),
        "agree" if agree else "differ",
    )


def compare_direction(claim: str, holds: bool, detail: str) -> Note:
    """A sentence on whether a qualitative claim of the seed holds in the computed data."""
    return Note(
        f"Seed: {claim} Here: {detail} — "
        + ("**the same direction as the seed**." if holds else "**the opposite of the seed**."),
        "agree" if holds else "differ",
    )


def fmt(x: Optional[float], digits: int = 3) -> str:
    """Table cell for a number."""
    if x is None or not np.isfinite(x):
        return "–"
    return f"{x:.{digits}g}"


def db_text(x: float) -> str:
    """A margin in dB; ∞ when the phase never reaches −180°."""
    return "∞ (no −180° crossing)" if math.isinf(x) else f"{x:.1f} dB"


def alpha_beta_text() -> str:
    """The seed's S-curve shares as the prose writes them (Table 5)."""
    a, b = SEED["alpha"], SEED["beta"]
    return f"α = β = {a:g}" if a == b else f"α = {a:g}, β = {b:g}"
