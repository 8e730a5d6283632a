"""Adapters between the command line / report and the compiled servo, simulator and planner.

They turn the extension's result objects into plain numpy arrays (:class:`SimLog`, :class:`Bode`)
and build the tasks of the seed's study. The extension's names, as its stub ``_ddscara.pyi``
spells them, are the contract: they are used as they are, never guessed. A component the build
lacks (the servo, planner and simulator are CMake options) is found by :func:`missing`, the one
probe of the package, and reported by :class:`MissingApiError` naming it — never a silent default.
"""
from __future__ import annotations

from dataclasses import dataclass
from dataclasses import field as dc_field
from types import ModuleType
from typing import TYPE_CHECKING, Optional, Sequence, TypedDict, Union

import numpy as np

from .units import DEG  # noqa: F401  (re-exported: ddscara.simtools.DEG)

if TYPE_CHECKING:
    from ._ddscara import (CollocationTrajectory, FrequencyResponse, PlantConfig, Robot, ScurveTrajectory,
                           SequencePlan, ServoConfig, Trajectory, TrajectorySequence)
    from ._ddscara import SimLog as BoundSimLog

    #: What ``ddscara.Trajectory(...)`` accepts.
    AnyTrajectory = Union[Trajectory, ScurveTrajectory, TrajectorySequence, CollocationTrajectory]


class MissingApiError(RuntimeError):
    """A part of the extension module this build does not contain."""


def missing(module: object, *names: str) -> list[str]:
    """The dotted names (``"ServoConfig.paper_default"``) that ``module`` lacks, in the order given:
    the one probe of the extension's optional components."""
    out = []
    for n in names:
        obj: object = module
        for part in n.split("."):
            obj = getattr(obj, part, None)
            if obj is None:
                out.append(n)
                break
    return out


def require(dd: ModuleType, *names: str) -> None:
    """Raises MissingApiError naming every dotted attribute of ``dd`` that is absent."""
    absent = missing(dd, *names)
    if absent:
        raise MissingApiError(
            "this build of the ddscara extension lacks " + ", ".join(f"`ddscara.{n}`" for n in absent)
            + " (rebuild with the servo/simulator/planner components, see README)")


def as_trajectory(dd: ModuleType, traj: AnyTrajectory) -> Trajectory:
    """Wraps any bound trajectory in ``dd.Trajectory`` (vectorized ``sample``)."""
    if isinstance(traj, dd.Trajectory):
        return traj
    return dd.Trajectory(traj)


def sample(dd: ModuleType, traj: AnyTrajectory, n: int = 801) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(t, q, v, a) of a trajectory at n uniform samples over its duration."""
    tr = as_trajectory(dd, traj)
    t = np.linspace(0.0, float(tr.duration), n)
    q, v, a = tr.sample(t)
    return t, np.asarray(q), np.asarray(v), np.asarray(a)


# ----------------------------------------------------------------------------- simulation
@dataclass
class SimLog:
    """A closed-loop log as arrays (SI units) and its metrics."""

    t: np.ndarray  #: [s], (n,)
    q_ref: np.ndarray  #: [rad], (n, 2)
    q: np.ndarray  #: measured motor-side position [rad], (n, 2)
    #: what the servo's position loop tracked [rad], (n, 2): q_ref, or with ``DffModel.Elastic`` (the
    #: paper_default) the motor-side reference q_ref + deflection
    position_reference: np.ndarray
    q_link: np.ndarray  #: load-side (link) angle θL [rad], (n, 2)
    v: np.ndarray  #: motor-side velocity [rad/s], (n, 2)
    current: np.ndarray  #: q-axis current [A], (n, 2)
    current_ff: Optional[np.ndarray]  #: DFF current [A], (n, 2)
    mae_deg: np.ndarray  #: encoder side: mean |position_reference - q| over the task [deg], (2,)
    max_error_deg: np.ndarray  #: encoder side: max |position_reference - q| [deg], (2,)
    mae_link_deg: np.ndarray  #: link side (the tool): mean |q_ref - q_link| over the task [deg], (2,)
    copper_loss: np.ndarray  #: [J], (2,)
    peak_current: np.ndarray  #: [A], (2,)
    rms_current: np.ndarray  #: [A], (2,)
    faults: int  #: latched ServoFault bits at the end (0: none)
    raw: BoundSimLog  #: the simulator's own log

    @property
    def error(self) -> np.ndarray:
        """Following error position_reference - q [rad], (n, 2): the encoder-side error the servo sees,
        against the reference it is given (``mae_deg`` is its mean)."""
        return self.position_reference - self.q

    @property
    def link_error(self) -> np.ndarray:
        """Link-side error q_ref - q_link [rad], (n, 2): where the tool is (``mae_link_deg`` is its mean)."""
        return self.q_ref - self.q_link


def to_simlog(log: BoundSimLog) -> SimLog:
    """Converts a bound simulation log into a :class:`SimLog`."""

    def arr(x: object) -> np.ndarray:
        return np.asarray(x, dtype=float)

    return SimLog(t=arr(log.t), q_ref=arr(log.q_ref), q=arr(log.q), position_reference=arr(log.position_reference),
                  q_link=arr(log.q_link), v=arr(log.velocity), current=arr(log.current),
                  current_ff=arr(log.current_ff), mae_deg=arr(log.mae_deg), max_error_deg=arr(log.max_error_deg),
                  mae_link_deg=arr(log.mae_link_deg),
                  copper_loss=arr(log.copper_loss), peak_current=arr(log.peak_current),
                  rms_current=arr(log.rms_current), faults=int(log.faults), raw=log)


def faults_text(faults: int) -> str:
    """'' when no ServoFault bit is set in ``faults``, else their names (``ddscara.fault_names``)."""
    if int(faults) == 0:
        return ""
    import ddscara as dd  # noqa: PLC0415

    return ", ".join(dd.fault_names(int(faults))) or f"fault bits 0x{int(faults):x}"


def run_simulation(dd: ModuleType, robot: Robot, traj: AnyTrajectory, servo: ServoConfig, plant: PlantConfig,
                   log_every: int = 10) -> SimLog:
    """``dd.simulate(robot, traj, servo=servo, plant=plant)`` as a :class:`SimLog`.

    The log keeps every ``log_every``-th servo tick (2 kHz at the default 20 kHz current loop);
    the simulator's metrics (MAE, copper loss, peak current) use every tick regardless.
    """
    require(dd, "simulate")
    opts = dd.SimOptions()
    opts.log_every = int(log_every)
    log = dd.simulate(robot, traj, servo=servo, plant=plant, options=opts)
    if log.status != dd.SimStatus.Ok:
        raise RuntimeError(f"the simulation stopped: {log.status}")
    return to_simlog(log)


def paper_servo(dd: ModuleType, robot: Robot, *, dff: bool = True, filters: bool = True,
                dff_model: Optional[str] = None) -> ServoConfig:
    """The paper-default servo configuration with the DFF and filter switches set; ``dff_model`` ("Rigid" or
    "Elastic", a ``dd.DffModel`` name) overrides the preset's feedforward model (None: keep paper_default's,
    Elastic with the 400 Hz reference filter)."""
    require(dd, "ServoConfig.paper_default")
    s = dd.ServoConfig.paper_default(robot)
    s.dff_enabled = bool(dff)
    s.filters_enabled = bool(filters)
    if dff_model is not None:
        s.dff_model = getattr(dd.DffModel, dff_model)
    return s


def paper_plant(dd: ModuleType, robot: Robot) -> PlantConfig:
    """The paper-default plant configuration."""
    require(dd, "PlantConfig.paper_default")
    return dd.PlantConfig.paper_default(robot)


#: The feedforward variants of :func:`model_error_runs`: (name, dff_model, payload_estimation).
FEEDFORWARD_VARIANTS = (("rigid", "Rigid", False), ("elastic", "Elastic", False),
                        ("rigid_est", "Rigid", True), ("elastic_est", "Elastic", True))

#: The model errors of issue 13 (servo stiffness scale, plant payload scale), nominal first.
MODEL_ERRORS = ((1.0, 1.0), (0.8, 1.0), (1.2, 1.0), (1.0, 0.5), (1.0, 1.5),
                (0.8, 0.5), (0.8, 1.5), (1.2, 0.5), (1.2, 1.5))


def model_error_case(stiffness_scale: float, payload_scale: float) -> str:
    """The name of a model-error case, e.g. "K x0.8, payload x1.5" ("nominal" for 1, 1)."""
    parts = [f"K x{stiffness_scale:g}"] if stiffness_scale != 1.0 else []
    parts += [f"payload x{payload_scale:g}"] if payload_scale != 1.0 else []
    return ", ".join(parts) or "nominal"


def model_error_runs(dd: ModuleType, robot: Robot, traj: AnyTrajectory,
                     cases: Sequence[tuple[float, float]] = MODEL_ERRORS) -> dict[str, dict[str, dict]]:
    """The feedforward variants (:data:`FEEDFORWARD_VARIANTS`: Rigid, Elastic, each without and with
    ``ServoConfig.payload_estimation``) of the paper servo on the paper plant along ``traj`` (a C4 reference), with
    the servo's joint stiffness (``dff_elastic``) scaled by K and the plant's payload by the payload scale, for
    each (K, payload) in ``cases``. Returns {case name: {variant: {"mae_link_deg", "mae_deg" (per axis, deg),
    "payload_mass" (kg: the servo's estimate at the end)}}}; the plant's payload is in each case's "plant_payload_kg".
    Raises RuntimeError if a run faults."""
    require(dd, "simulate", "ServoConfig.payload_estimation")
    out: dict[str, dict[str, dict]] = {}
    for ks, ps in cases:
        case: dict[str, dict] = {}
        plant = dd.PlantConfig.paper_default(robot)
        plant.payload_mass_scale = ps
        for name, model, estimate in FEEDFORWARD_VARIANTS:
            servo = paper_servo(dd, robot, dff_model=model)
            servo.dff_elastic.reference_filter_cutoff = 0.0  # the C4 reference's own jerk and snap
            servo.payload_estimation = estimate
            for j in servo.dff_elastic.joints:
                j.stiffness = j.stiffness * ks
            log = dd.simulate(robot, traj, servo=servo, plant=plant)
            if int(log.faults) != 0:
                raise RuntimeError(f"servo faulted ({model_error_case(ks, ps)}, {name}): {faults_text(log.faults)}")
            case[name] = {"mae_link_deg": [float(x) for x in log.mae_link_deg],
                          "mae_deg": [float(x) for x in log.mae_deg], "payload_mass": float(log.payload_mass)}
        case["plant_payload_kg"] = {"mass": float(robot.params.payload.mass) * ps}
        out[model_error_case(ks, ps)] = case
    return out

# ----------------------------------------------------------------------------- frequency response
@dataclass
class Margins:
    """Margins of a loop response L(f): the simulator's ``FrequencyResponse`` figures (computed in C++,
    src/sim/frequency_response.cpp; docs/sim.md)."""

    crossover_hz: float  #: the 0 dB crossing where the phase margin is smallest (NaN if none)
    crossover_phase_deg: float  #: unwrapped ∠L at that crossing (NaN if none)
    phase_margin_deg: float  #: smallest phase margin over the 0 dB crossings; negative = unstable
    gain_margin_db: float  #: negative for an unstable loop (FrequencyResponse.gain_margin_db)
    peak_sensitivity_db: float  #: max |1/(1+L)|; NaN for an unstable loop (phase margin < 0)
    crossings_hz: list[float] = dc_field(default_factory=list)  #: every 0 dB crossing, by frequency
    crossing_phase_margins_deg: list[float] = dc_field(default_factory=list)  #: the margin at each


@dataclass
class Bode:
    """Open-loop frequency response of one axis at one posture."""

    f: np.ndarray  #: [Hz]
    mag_db: np.ndarray
    phase_deg: np.ndarray  #: unwrapped from the first point, the phase the margins are read on
    crossover_hz: float  #: the 0 dB crossing where the phase margin is smallest
    phase_margin_deg: float
    gain_margin_db: float
    raw: FrequencyResponse  #: the extension's FrequencyResponse
    margins: Optional[Margins] = None  #: all of them, incl. every 0 dB crossing


def frequency_response(dd: ModuleType, robot: Robot, servo: ServoConfig, plant: PlantConfig, theta2: float, axis: int,
                       f: np.ndarray) -> Bode:
    """Open-loop response of ``axis`` at posture ``theta2`` [rad] at the frequencies ``f`` [Hz], with the
    margins the extension computes (no second implementation here)."""
    require(dd, "frequency_response")
    res = dd.frequency_response(robot, servo, plant, theta2=theta2, axis=axis, frequencies=np.asarray(f, float))
    m = Margins(float(res.crossover_hz), float(res.crossover_phase_deg), float(res.phase_margin_deg),
                float(res.gain_margin_db), float(res.peak_sensitivity_db),
                [float(x) for x in res.crossings_hz], [float(x) for x in res.crossing_phase_margins_deg])
    return Bode(np.asarray(res.frequencies, dtype=float), np.asarray(res.open_loop_db, dtype=float),
                np.asarray(res.open_loop_phase_deg, dtype=float), m.crossover_hz, m.phase_margin_deg,
                m.gain_margin_db, res, m)


def margins_entry(b: Bode) -> dict[str, Union[float, list[float]]]:
    """The margins of ``b`` as written to margins JSON files: the phase margin and the crossover it
    is read at (the 0 dB crossing where it is smallest), ∠L there, every 0 dB crossing with its
    margin, and the gain margin (negative for an unstable loop; inf is written as null)."""
    m = b.margins
    return {"crossover_Hz": b.crossover_hz, "phase_margin_deg": b.phase_margin_deg,
            "crossover_phase_deg": m.crossover_phase_deg if m else float("nan"),
            "crossings_Hz": list(m.crossings_hz) if m else [],
            "crossing_phase_margins_deg": list(m.crossing_phase_margins_deg) if m else [],
            "gain_margin_dB": b.gain_margin_db}


def margin_mark(b: Bode) -> tuple[float, float, float]:
    """(crossover [Hz], phase margin [deg], ∠L there [deg]) for :func:`ddscara.plotting.bode`."""
    return (b.crossover_hz, b.phase_margin_deg, b.margins.crossover_phase_deg if b.margins else float("nan"))


# ----------------------------------------------------------------------------- square task
def square_waypoints(dd: ModuleType, robot: Robot) -> tuple[np.ndarray, np.ndarray]:
    """(corner points A, B, C, D [m] (4, 2), joint waypoints [rad] (5, 2): A B C D A) of the square
    task (Fig. 15), from the simulator's square-task builder."""
    require(dd, "square_task_corners", "square_task_joint_targets")
    xy = np.asarray(dd.square_task_corners(), dtype=float).reshape(-1, 2)[:4]
    q = np.asarray(dd.square_task_joint_targets(robot), dtype=float).reshape(-1, 2)[:4]
    return xy, np.vstack([q, q[:1]])


def peaks_of(bode: "Bode") -> list[tuple[float, float]]:
    """The simulator's resonance peaks of the plant response [(f [Hz], |L| there [dB])], by frequency."""
    return [(float(p[0]), float(p[1])) for p in bode.raw.peaks]



class SquareTask(TypedDict):
    """What :func:`square_trajectories` returns (a plain dict at run time)."""

    scurve: Trajectory  #: the S-curve moves with their rests
    dcm: Trajectory  #: the minimum-loss moves with their rests
    plan: SequencePlan  #: the planner's result (losses per move, statuses)
    corners: np.ndarray  #: A, B, C, D [m], (4, 2)
    waypoints: np.ndarray  #: joint waypoints A B C D A [rad], (5, 2)


def square_trajectories(dd: ModuleType, robot: Robot, tm: float, segments: int, rest: float = 0.1,
                        alpha: float = 0.2, beta: float = 0.2) -> SquareTask:
    """The square task at motion time ``tm``: {'scurve': Trajectory, 'dcm': Trajectory,
    'plan': the SequencePlan, 'corners': (4, 2) m, 'waypoints': (5, 2) rad}. Needs ``dd.plan_sequence``."""
    require(dd, "plan_sequence")
    xy, wq = square_waypoints(dd, robot)
    sp = dd.plan_sequence(robot, [tuple(r) for r in wq], tm, rest=rest, segments=segments, alpha=alpha, beta=beta)
    if not sp.ok:
        raise RuntimeError(f"planning the square task failed at tm = {tm} s: statuses "
                           f"{[str(s) for s in sp.move_statuses]}")
    return {"scurve": as_trajectory(dd, sp.scurve), "dcm": as_trajectory(dd, sp.trajectory), "plan": sp,
            "corners": xy, "waypoints": wq}


def scurve_sequence(dd: ModuleType, waypoints: Sequence[np.ndarray], tm: float, rest: float = 0.1,
                    alpha: float = 0.2, beta: float = 0.2, jerk_smoothing: float = 0.0) -> Trajectory:
    """S-curve moves between joint waypoints, each followed by a rest (core only); jerk-smoothed (C4) if
    ``jerk_smoothing`` > 0."""
    seq = dd.TrajectorySequence()
    for a, b in zip(waypoints[:-1], waypoints[1:]):
        seq.add_move(dd.Trajectory(dd.scurve(a, b, tm, alpha=alpha, beta=beta, jerk_smoothing=jerk_smoothing)))
        seq.add_rest(rest)
    return dd.Trajectory(seq)
