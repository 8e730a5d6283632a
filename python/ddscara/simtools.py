"""Thin adapters between the command line / report and the compiled servo, simulator and planner.

They convert the extension's result objects into plain numpy arrays with fixed names, so the rest
of the pure-Python layer does not depend on the exact spelling of every bound attribute. When a
needed piece is absent they raise :class:`MissingApiError` naming it — never a silent default.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from dataclasses import field as dc_field
from typing import Any, Optional, Sequence

import numpy as np

DEG = math.pi / 180.0


class MissingApiError(RuntimeError):
    """A part of the extension module this build does not contain."""


def resolve(obj: Any, dotted: str) -> Any:
    """``obj.a.b.c`` or None."""
    for part in dotted.split("."):
        obj = getattr(obj, part, None)
        if obj is None:
            return None
    return obj


def require(dd: Any, *names: str) -> None:
    """Raises MissingApiError naming every dotted attribute of ``dd`` that is absent."""
    missing = [n for n in names if resolve(dd, n) is None]
    if missing:
        raise MissingApiError(
            "this build of the ddscara extension lacks " + ", ".join(f"`ddscara.{n}`" for n in missing)
            + " (rebuild with the servo/simulator/planner components, see README)")


def field(obj: Any, *names: str) -> Any:
    """The first of ``names`` that ``obj`` has (called if it is a method without arguments)."""
    for n in names:
        if hasattr(obj, n):
            return getattr(obj, n)
    raise MissingApiError(f"{type(obj).__name__} has none of the attributes {', '.join(names)}")


def as_trajectory(dd: Any, traj: Any) -> Any:
    """Wraps any bound trajectory in ``dd.Trajectory`` (vectorized ``sample``)."""
    if isinstance(traj, dd.Trajectory):
        return traj
    return dd.Trajectory(traj)


def sample(dd: Any, traj: Any, n: int = 801) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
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
    q: np.ndarray  #: measured link position [rad], (n, 2)
    v: np.ndarray  #: link velocity [rad/s], (n, 2)
    current: np.ndarray  #: q-axis current [A], (n, 2)
    current_ff: Optional[np.ndarray]  #: DFF current [A], (n, 2) or None
    mae_deg: np.ndarray  #: (2,)
    max_error_deg: np.ndarray  #: (2,)
    copper_loss: np.ndarray  #: [J], (2,)
    peak_current: np.ndarray  #: [A], (2,)
    rms_current: np.ndarray  #: [A], (2,)
    faults: Any
    raw: Any

    @property
    def error(self) -> np.ndarray:
        """Following error q_ref - q [rad], (n, 2)."""
        return self.q_ref - self.q


def _arr(log: Any, *names: str) -> Optional[np.ndarray]:
    """The first of ``names`` on the log or on its ``metrics``, as a float array (None if absent)."""
    for holder in (log, getattr(log, "metrics", None)):
        if holder is None:
            continue
        for n in names:
            if hasattr(holder, n):
                return np.asarray(getattr(holder, n), dtype=float)
    return None


def to_simlog(log: Any) -> SimLog:
    """Converts a bound simulation log into a :class:`SimLog`."""
    t = _arr(log, "t", "time")
    q_ref = _arr(log, "q_ref", "q_reference", "setpoint_q")
    q = _arr(log, "q", "q_measured", "position")
    cur = _arr(log, "current", "current_q", "i_q", "currents")
    if t is None or q_ref is None or q is None or cur is None:
        raise MissingApiError("the simulation log lacks t, q_ref, q or current")
    v = _arr(log, "velocity", "v", "qd", "v_link")
    if v is None:
        v = np.gradient(q, t, axis=0)
    iff = _arr(log, "current_ff", "i_ff", "dff_current")
    mae = _arr(log, "mae_deg")
    mae = np.degrees(np.mean(np.abs(q_ref - q), axis=0)) if mae is None else mae
    mx = _arr(log, "max_error_deg")
    mx = np.degrees(np.max(np.abs(q_ref - q), axis=0)) if mx is None else mx
    loss = _arr(log, "copper_loss")
    peak = _arr(log, "peak_current")
    peak = np.max(np.abs(cur), axis=0) if peak is None else peak
    rms = _arr(log, "rms_current")
    dur = float(t[-1] - t[0]) if len(t) > 1 else 1.0
    rms = np.sqrt(np.trapezoid(cur**2, t, axis=0) / dur) if rms is None else rms
    if loss is None:
        raise MissingApiError("the simulation log lacks copper_loss")
    return SimLog(t=t, q_ref=q_ref, q=q, v=v, current=cur, current_ff=iff, mae_deg=np.asarray(mae),
                  max_error_deg=np.asarray(mx), copper_loss=np.asarray(loss), peak_current=np.asarray(peak),
                  rms_current=np.asarray(rms), faults=_faults(log), raw=log)


def _faults(log: Any) -> Any:
    for n in ("final_faults", "faults"):
        if hasattr(log, n):
            f = getattr(log, n)
            if isinstance(f, (list, tuple, np.ndarray)) and len(f) and all(
                    isinstance(x, (int, np.integer)) for x in np.asarray(f).ravel()[:1]):
                return int(np.bitwise_or.reduce(np.asarray(f, dtype=np.uint64)))
            return f
    return None


def faults_text(faults: Any) -> str:
    """'' when there is no fault, else a readable description."""
    if faults is None:
        return ""
    if isinstance(faults, (int, np.integer)):
        if int(faults) == 0:
            return ""
        try:
            import ddscara as dd  # noqa: PLC0415

            names = getattr(dd, "fault_names")(int(faults))
            return ", ".join(names) or f"fault bits 0x{int(faults):x}"
        except (AttributeError, TypeError):
            return f"fault bits 0x{int(faults):x}"
    if isinstance(faults, (list, tuple)):
        return "; ".join(str(f) for f in faults)
    s = str(faults)
    return "" if s in ("", "0", "None", "[]", "ServoFault.None") else s


def run_simulation(dd: Any, robot: Any, traj: Any, servo: Any, plant: Any, log_every: int = 10) -> SimLog:
    """``dd.simulate(robot, traj, servo=servo, plant=plant)`` as a :class:`SimLog`.

    The log keeps every ``log_every``-th servo tick (2 kHz at the default 20 kHz current loop);
    the simulator's metrics (MAE, copper loss, peak current) use every tick regardless.
    """
    require(dd, "simulate")
    kw: dict[str, Any] = {}
    if hasattr(dd, "SimOptions"):
        opts = dd.SimOptions()
        if hasattr(opts, "log_every"):
            opts.log_every = int(log_every)
        kw["options"] = opts
    log = dd.simulate(robot, traj, servo=servo, plant=plant, **kw)
    status = getattr(log, "status", None)
    if status is not None and str(getattr(status, "name", status)) not in ("Ok", "0"):
        raise RuntimeError(f"the simulation stopped: {status}")
    return to_simlog(log)


def paper_servo(dd: Any, robot: Any, *, dff: bool = True, filters: bool = True) -> Any:
    """The paper-default servo configuration with the DFF and filter switches set."""
    require(dd, "ServoConfig.paper_default")
    s = dd.ServoConfig.paper_default(robot)
    set_switch(s, dff, "dff_enabled")
    set_switch(s, filters, "filters_enabled")
    return s


def set_switch(cfg: Any, value: bool, name: str) -> None:
    """Sets a boolean switch of a bound configuration, loudly if it is not bound."""
    if not hasattr(cfg, name):
        raise MissingApiError(f"{type(cfg).__name__}.{name} is not bound")
    setattr(cfg, name, bool(value))


def paper_plant(dd: Any, robot: Any) -> Any:
    """The paper-default plant configuration."""
    require(dd, "PlantConfig.paper_default")
    return dd.PlantConfig.paper_default(robot)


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
    raw: Any  #: the extension's FrequencyResponse
    margins: Optional[Margins] = None  #: all of them, incl. every 0 dB crossing


def frequency_response(dd: Any, robot: Any, servo: Any, plant: Any, theta2: float, axis: int,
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


def margins_entry(b: Bode) -> dict[str, Any]:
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
def square_waypoints(dd: Any, robot: Any) -> tuple[np.ndarray, np.ndarray]:
    """(corner points A, B, C, D [m] (4, 2), joint waypoints [rad] (5, 2): A B C D A) of the square
    task (Fig. 15), from the simulator's square-task builder."""
    for name in ("square_task_corners", "square_corners", "SQUARE_CORNERS"):
        obj = getattr(dd, name, None)
        if obj is not None:
            if callable(obj):
                try:
                    obj = obj()
                except TypeError:
                    obj = obj(robot)
            xy = np.asarray(obj, dtype=float).reshape(-1, 2)[:4]
            break
    else:
        task = None
        for name in ("square_task", "make_square_task"):
            if hasattr(dd, name):
                task = getattr(dd, name)
                break
        if task is None:
            raise MissingApiError("this build of the ddscara extension lacks the square-task builder "
                                  "(`ddscara.square_task` / `ddscara.square_task_corners`)")
        t = task(robot, tm=0.4)
        xy = np.asarray(field(t, "corners", "corners_xy", "points"), dtype=float).reshape(-1, 2)[:4]
    if hasattr(dd, "square_task_joint_targets"):
        q = np.asarray(dd.square_task_joint_targets(robot), dtype=float).reshape(-1, 2)[:4]
    else:
        q = np.asarray(robot.inverse_kinematics(xy, 1), dtype=float)
    return xy, np.vstack([q, q[:1]])


def peaks_of(bode: "Bode") -> list[tuple[float, float]]:
    """The simulator's resonance peaks of the plant response [(f [Hz], |L| there [dB])], by frequency."""
    return [(float(p[0]), float(p[1])) for p in bode.raw.peaks]


def square_trajectories(dd: Any, robot: Any, tm: float, segments: int, rest: float = 0.1,
                        alpha: float = 0.2, beta: float = 0.2) -> dict[str, Any]:
    """The square task at motion time ``tm``: {'scurve': Trajectory, 'dcm': Trajectory,
    'plan': the SequencePlan, 'corners': (4, 2) m}. Needs ``dd.plan_sequence``."""
    require(dd, "plan_sequence")
    xy, wq = square_waypoints(dd, robot)
    sp = dd.plan_sequence(robot, [tuple(r) for r in wq], tm, rest=rest, segments=segments, alpha=alpha, beta=beta)
    ok = getattr(sp, "ok", True)
    if not ok:
        raise RuntimeError(f"planning the square task failed at tm = {tm} s: statuses "
                           f"{[str(s) for s in getattr(sp, 'move_statuses', [])]}")
    return {"scurve": as_trajectory(dd, sp.scurve), "dcm": as_trajectory(dd, sp.trajectory), "plan": sp,
            "corners": xy, "waypoints": wq}


def scurve_sequence(dd: Any, waypoints: Sequence[np.ndarray], tm: float, rest: float = 0.1,
                    alpha: float = 0.2, beta: float = 0.2) -> Any:
    """S-curve moves between joint waypoints, each followed by a rest (core only)."""
    seq = dd.TrajectorySequence()
    for a, b in zip(waypoints[:-1], waypoints[1:]):
        seq.add_move(dd.Trajectory(dd.scurve(a, b, tm, alpha=alpha, beta=beta)))
        seq.add_rest(rest)
    return dd.Trajectory(seq)
