"""Batch planning, simulation and design sweeps: serial in this process, or on a Dask cluster.

The same three calls run either way:

- :func:`plan_many` plans many point-to-point moves ``(q_start, q_end, tm)`` and returns one
  :class:`~ddscara.Plan` per move, in the order of the moves;
- :func:`simulate_many` runs the closed loop (servo on the simulated plant) along many
  trajectories and returns one :class:`SimSummary` per trajectory (MAE, max error, copper loss,
  peak current, faults; the full :class:`~ddscara.SimLog` on request);
- :func:`sweep` plans (and optionally simulates) every case of robot variants x moves x motion
  times and returns a tidy :class:`pandas.DataFrame`, one row per case.

``client=None`` runs everything serially in this process and needs neither Dask nor pandas
(``sweep`` needs pandas for its table). With a ``dask.distributed.Client`` the work runs on the
cluster's workers: the robot and the options are sent once to every worker, the cases travel in
chunks (several plans per task, so the scheduler's per-task overhead, 2-6 ms measured on a
2-core machine (docs/batch.md), stays small against a task of several 5-20 ms plans) and the
results come back by pickling (``Robot``, ``Plan``, ``PlanOptions``, ``ServoConfig``,
``PlantConfig``, ``SimLog`` ... all pickle).

Workers run as separate **processes with one thread each**: ``LocalCluster(processes=True,
threads_per_worker=1)``; :func:`local_client` builds one. (Plans with ``linear_solver = "mumps"`` are
serialized inside one process by a lock - Debian's sequential MUMPS under Ipopt keeps global state; with the
default ``"band"`` solver plans run in parallel threads too, except with ``rms_current_limit`` (MUMPS), but
one process per core keeps every case independent of the others.)

A case that fails (bad input, a solver exception, a worker that died) never aborts the batch: it
comes back as a :class:`CaseError` entry (``plan_many``), a summary with ``status == "Error"``
(``simulate_many``) or a row with ``ok == False`` and the reason in ``message`` (``sweep``).
A plan that ran but did not converge is an ordinary result with its own status (e.g. Infeasible).

Optional dependencies: ``pip install 'ddscara[dask]'`` installs dask[distributed] and pandas
(pyarrow, for Parquet output, is optional too). See docs/batch.md.
"""
from __future__ import annotations

import itertools
import math
import os
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, Callable, Iterable, Mapping, Optional, Sequence

import numpy as np
import numpy.typing as npt

from .progress import Progress

if TYPE_CHECKING:  # pragma: no cover
    import pandas as pd

__all__ = [
    "MissingDependencyError",
    "CaseError",
    "SimSummary",
    "VARIANT_PARAMETERS",
    "plan_many",
    "simulate_many",
    "sweep",
    "apply_variant",
    "square_moves",
    "local_client",
    "chunk_size_for",
]

INSTALL_HINT = "pip install 'ddscara[dask]'  (installs dask[distributed] and pandas; pyarrow for Parquet)"

#: Upper bound of the automatic chunk size [cases per task].
MAX_AUTO_CHUNK = 32
#: Chunks per worker aimed at by the automatic chunk size (load balance against per-task overhead).
CHUNKS_PER_WORKER = 4
#: Most cases one call accepts (each case keeps its result in memory on the client).
MAX_CASES = 10_000_000


class MissingDependencyError(ImportError):
    """An optional dependency (dask.distributed, pandas, pyarrow) is not installed."""


def _require(module: str, what: str) -> Any:
    """Imports ``module`` or raises MissingDependencyError saying what needs it and how to install it."""
    import importlib  # noqa: PLC0415

    try:
        return importlib.import_module(module)
    except ImportError as e:
        raise MissingDependencyError(
            f"ddscara.batch: {what} needs the optional package '{module.split('.')[0]}', which is not installed "
            f"({e}). Install it with: {INSTALL_HINT}") from e


def _dd() -> Any:
    import ddscara  # noqa: PLC0415

    return ddscara


# ----------------------------------------------------------------------------- results
@dataclass(frozen=True)
class CaseError:
    """A case that could not be run: its index in the input, the exception type and message."""

    index: int
    error: str
    message: str
    ok: bool = False
    status: str = "Error"


@dataclass
class SimSummary:
    """Figures of one closed-loop run (SI units; errors in degrees as in SimLog).

    ``status`` is "Ok" (ran, no servo fault), "Fault" (ran, a servo fault latched), the
    simulator's SimStatus name when the integrator stopped, or "Error" (the case could not run;
    ``message`` says why). Arrays are per axis, shape (2,).
    """

    index: int
    status: str
    ok: bool
    message: str = ""
    mae_deg: np.ndarray = field(default_factory=lambda: np.full(2, np.nan))
    max_error_deg: np.ndarray = field(default_factory=lambda: np.full(2, np.nan))
    copper_loss: np.ndarray = field(default_factory=lambda: np.full(2, np.nan))  #: [J]
    peak_current: np.ndarray = field(default_factory=lambda: np.full(2, np.nan))  #: [A]
    rms_current: np.ndarray = field(default_factory=lambda: np.full(2, np.nan))  #: [A]
    faults: int = 0
    fault_names: list[str] = field(default_factory=list)
    first_fault_time: float = math.nan  #: [s]
    wall_time: float = math.nan  #: [s]
    log: Any = None  #: the SimLog when full_log=True

    @property
    def copper_loss_total(self) -> float:
        """Σ over the axes [J]."""
        return float(np.sum(self.copper_loss))


# ----------------------------------------------------------------------------- chunking / running
def chunk_size_for(n_cases: int, n_workers: int) -> int:
    """Automatic chunk size: about CHUNKS_PER_WORKER chunks per worker, at most MAX_AUTO_CHUNK cases.

    Several chunks per worker keep the workers busy to the end when cases differ in cost; the cap
    keeps the progress bar moving. With 2-6 ms scheduler overhead per task (measured, quiet to loaded)
    and ~17 ms per plan, a chunk of 8 plans keeps the overhead at 2-5 %.
    """
    if n_cases <= 0:
        return 1
    per = math.ceil(n_cases / max(1, n_workers * CHUNKS_PER_WORKER))
    return int(min(max(per, 1), MAX_AUTO_CHUNK))


def _chunks(items: Sequence[Any], size: int) -> list[list[Any]]:
    return [list(items[i:i + size]) for i in range(0, len(items), size)]


def _n_workers(client: Any) -> int:
    try:
        return max(1, len(client.scheduler_info().get("workers", {})))
    except Exception:  # noqa: BLE001 - an unusual client: assume one worker
        return 1


def _run(func: Callable[[Any, list[Any]], list[Any]], shared: Any, chunks: list[list[Any]],
         on_lost: Callable[[list[Any], BaseException], list[Any]], *, client: Any, progress: bool,
         label: str) -> list[list[Any]]:
    """Runs ``func(shared, chunk)`` for every chunk, serially or on ``client``; results in chunk order.

    ``func`` handles its own per-case errors. ``on_lost(chunk, exc)`` builds the results of a chunk
    whose task failed as a whole (worker died, unpicklable result ...).
    """
    total = sum(len(c) for c in chunks)
    out: list[list[Any]] = []
    with Progress(total, quiet=not progress) as bar:
        bar.label(label)
        if client is None:
            for c in chunks:
                try:
                    out.append(func(shared, c))
                except Exception as e:  # noqa: BLE001 - never abort the batch
                    out.append(on_lost(c, e))
                bar.step(n=len(c))
            return out
        distributed = _require("dask.distributed", "running on a Dask client")
        shared_f = client.scatter(shared, broadcast=True, hash=False)
        futures = [client.submit(func, shared_f, c, pure=False) for c in chunks]
        sizes = {f.key: len(c) for f, c in zip(futures, chunks)}
        for f in distributed.as_completed(futures):
            bar.step(n=sizes[f.key])
        for f, c in zip(futures, chunks):
            try:
                out.append(f.result())
            except Exception as e:  # noqa: BLE001 - a lost task becomes error entries
                out.append(on_lost(c, e))
        for f in futures:
            f.release()
        return out


def _check_count(n: int, what: str) -> None:
    if n > MAX_CASES:
        raise ValueError(f"{what}: {n} cases is invalid: must be <= {MAX_CASES} (split the batch)")


def _pair(x: npt.ArrayLike, name: str) -> np.ndarray:
    a = np.asarray(x, dtype=float).reshape(-1)
    if a.shape != (2,):
        raise ValueError(f"{name} has {a.size} entries: expected 2 joint angles [rad]")
    return a


# ----------------------------------------------------------------------------- plan_many
def _plan_chunk(shared: tuple[Any, Any], chunk: list[tuple[int, Any]]) -> list[Any]:
    robot, options = shared
    dd = _dd()
    out: list[Any] = []
    for idx, move in chunk:
        try:
            q0, q1, tm = move
            out.append(dd.plan_ptp(robot, _pair(q0, f"moves[{idx}] q_start"), _pair(q1, f"moves[{idx}] q_end"),
                                   float(tm), options=options))
        except Exception as e:  # noqa: BLE001 - the case fails, not the batch
            out.append(CaseError(idx, type(e).__name__, str(e)))
    return out


def _lost(chunk: list[tuple[int, Any]], e: BaseException) -> list[Any]:
    return [CaseError(idx, type(e).__name__, f"the task failed as a whole: {e}") for idx, _ in chunk]


def plan_many(robot: Any, moves: Iterable[tuple[npt.ArrayLike, npt.ArrayLike, float]], *, client: Any = None,
              options: Any = None, chunk_size: Optional[int] = None, progress: bool = True) -> list[Any]:
    """Plans every move ``(q_start [rad] (2,), q_end [rad] (2,), tm [s])`` with ``plan_ptp``.

    Returns a list in the order of ``moves``: a :class:`~ddscara.Plan` per move (its ``status``
    tells whether it converged), or a :class:`CaseError` for a move that raised (bad input,
    solver exception, lost worker). ``client``: None (serial, in this process) or a
    ``dask.distributed.Client`` whose workers are processes (see :func:`local_client`).
    ``options``: a PlanOptions for every move. ``chunk_size``: moves per task (default
    :func:`chunk_size_for`). ``progress``: a bar on standard error when it is a terminal.
    """
    cases = list(enumerate(moves))
    _check_count(len(cases), "plan_many")
    if chunk_size is None:
        chunk_size = chunk_size_for(len(cases), 1 if client is None else _n_workers(client))
    if chunk_size < 1:
        raise ValueError(f"chunk_size = {chunk_size} is invalid: must be >= 1")
    results = _run(_plan_chunk, (robot, options), _chunks(cases, chunk_size), _lost, client=client,
                   progress=progress, label="plans")
    return list(itertools.chain.from_iterable(results))


# ----------------------------------------------------------------------------- simulate_many
def _portable(dd: Any, traj: Any, where: str) -> Any:
    """A trajectory in a form that can be pickled to a worker (ScurveTrajectory, CollocationTrajectory,
    or a list of those and rest durations); a Plan becomes its interpolant."""
    if isinstance(traj, dd.Plan):
        return traj.trajectory
    if isinstance(traj, (dd.ScurveTrajectory, dd.CollocationTrajectory, float, int)):
        return traj
    if isinstance(traj, (list, tuple)):
        return [_portable(dd, t, f"{where}[{k}]") for k, t in enumerate(traj)]
    raise TypeError(f"{where} is a {type(traj).__name__}, which cannot be sent to a worker process: pass a "
                    "Plan, ScurveTrajectory, CollocationTrajectory or a list of those and rest durations [s] "
                    "(or run with client=None)")


def _summary(idx: int, log: Any, full_log: bool) -> SimSummary:
    dd = _dd()
    faults = int(log.faults)
    sim_ok = log.status == dd.SimStatus.Ok
    status = ("Ok" if faults == 0 else "Fault") if sim_ok else str(log.status.name)
    return SimSummary(
        index=idx, status=status, ok=sim_ok and faults == 0,
        message="" if status == "Ok" else (", ".join(log.fault_names) if sim_ok else f"simulator stopped: {status}"),
        mae_deg=np.asarray(log.mae_deg, float), max_error_deg=np.asarray(log.max_error_deg, float),
        copper_loss=np.asarray(log.copper_loss, float), peak_current=np.asarray(log.peak_current, float),
        rms_current=np.asarray(log.rms_current, float), faults=faults, fault_names=list(log.fault_names),
        first_fault_time=float(log.first_fault_time), wall_time=float(log.wall_time),
        log=log if full_log else None)


def _simulate_chunk(shared: tuple[Any, Any, Any, Any, bool], chunk: list[tuple[int, Any]]) -> list[SimSummary]:
    robot, servo, plant, options, full_log = shared
    dd = _dd()
    out: list[SimSummary] = []
    for idx, traj in chunk:
        try:
            if isinstance(traj, dd.Plan):
                traj = traj.trajectory
            log = dd.simulate(robot, traj, servo=servo, plant=plant, options=options)
            out.append(_summary(idx, log, full_log))
        except Exception as e:  # noqa: BLE001
            out.append(SimSummary(index=idx, status="Error", ok=False, message=f"{type(e).__name__}: {e}"))
    return out


def _sim_lost(chunk: list[tuple[int, Any]], e: BaseException) -> list[SimSummary]:
    return [SimSummary(index=idx, status="Error", ok=False, message=f"the task failed as a whole: {e}")
            for idx, _ in chunk]


def simulate_many(robot: Any, trajectories: Iterable[Any], *, servo: Any = None, plant: Any = None,
                  options: Any = None, client: Any = None, full_log: bool = False,
                  chunk_size: Optional[int] = None, progress: bool = True) -> list[SimSummary]:
    """Closed-loop simulation (``ddscara.simulate``) along every trajectory; one SimSummary each, in order.

    A trajectory is what ``simulate`` takes: a Trajectory, a Plan (its interpolant is used), or a
    list of moves and rests [s]. On a Dask client only picklable forms travel: Plan,
    ScurveTrajectory, CollocationTrajectory and lists of those and rests (others become "Error"
    summaries naming the type). ``servo`` / ``plant``: the configurations for every run (default:
    ServoConfig.paper_default(robot) and PlantConfig.paper_default(robot), built once here).
    ``options``: SimOptions. ``full_log``: also return each SimLog (``summary.log``; large).
    """
    dd = _dd()
    trajectories = list(trajectories)
    _check_count(len(trajectories), "simulate_many")
    servo = servo if servo is not None else dd.ServoConfig.paper_default(robot)
    plant = plant if plant is not None else dd.PlantConfig.paper_default(robot)
    cases: list[tuple[int, Any]] = []
    early: dict[int, SimSummary] = {}
    for i, t in enumerate(trajectories):
        if client is None:
            cases.append((i, t))
            continue
        try:
            cases.append((i, _portable(dd, t, f"trajectories[{i}]")))
        except TypeError as e:
            early[i] = SimSummary(index=i, status="Error", ok=False, message=str(e))
    if chunk_size is None:
        chunk_size = chunk_size_for(len(cases), 1 if client is None else _n_workers(client))
    if chunk_size < 1:
        raise ValueError(f"chunk_size = {chunk_size} is invalid: must be >= 1")
    results = _run(_simulate_chunk, (robot, servo, plant, options, full_log), _chunks(cases, chunk_size), _sim_lost,
                   client=client, progress=progress, label="simulations")
    by_index = {s.index: s for s in itertools.chain.from_iterable(results)}
    by_index.update(early)
    return [by_index[i] for i in range(len(trajectories))]


# ----------------------------------------------------------------------------- robot variants
_JOINT_FIELDS = ("link_length", "com_distance", "link_mass", "link_inertia", "rotor_inertia", "ratio", "viscous",
                 "coulomb", "torque_constant", "resistance", "inductance", "continuous_current", "peak_current",
                 "torque_limit", "position_min", "position_max")
_BODY_FIELDS = {"payload_mass": ("payload", "mass"), "payload_inertia": ("payload", "inertia"),
                "elbow_body_mass": ("elbow_body", "mass"), "elbow_body_inertia": ("elbow_body", "inertia")}

#: Parameters a variant may set, with their unit. Joint parameters take one value (both joints) or a
#: pair [joint 0, joint 1]; body parameters and copper_loss_phase_factor take one value.
VARIANT_PARAMETERS: dict[str, str] = {
    "link_length": "m", "com_distance": "m", "link_mass": "kg", "link_inertia": "kg·m²", "rotor_inertia": "kg·m²",
    "ratio": "-", "viscous": "N·m·s/rad", "coulomb": "N·m", "torque_constant": "N·m/A", "resistance": "Ω",
    "inductance": "H", "continuous_current": "A", "peak_current": "A", "torque_limit": "N·m",
    "position_min": "rad", "position_max": "rad", "payload_mass": "kg", "payload_inertia": "kg·m²",
    "elbow_body_mass": "kg", "elbow_body_inertia": "kg·m²", "copper_loss_phase_factor": "-",
}


def _variant_values(variant: Mapping[str, Any], where: str) -> dict[str, Any]:
    """Checks a variant's keys and value shapes; returns {parameter: float or (float, float)}."""
    out: dict[str, Any] = {}
    for key, value in variant.items():
        if key == "name":
            continue
        if key not in VARIANT_PARAMETERS:
            raise ValueError(f"{where}.{key}: unknown parameter (expected name or one of "
                             f"{', '.join(VARIANT_PARAMETERS)})")
        a = np.asarray(value, dtype=float).reshape(-1)
        if key in _JOINT_FIELDS:
            if a.size not in (1, 2):
                raise ValueError(f"{where}.{key} has {a.size} values: expected one (both joints) or two "
                                 "(joint 0, joint 1)")
            out[key] = (float(a[0]), float(a[-1]))
        else:
            if a.size != 1:
                raise ValueError(f"{where}.{key} has {a.size} values: expected one")
            out[key] = float(a[0])
        if not all(np.isfinite(a)):
            raise ValueError(f"{where}.{key} = {value!r} is invalid: must be finite")
    return out


def apply_variant(robot: Any, variant: Mapping[str, Any]) -> Any:
    """A new Robot: ``robot``'s parameters with those of ``variant`` replaced (see VARIANT_PARAMETERS).

    Raises ValueError (ConfigError) naming the parameter when the result is not a valid robot.
    """
    dd = _dd()
    values = _variant_values(variant, "variant")
    p = robot.params
    joints = p.joints
    for key, v in values.items():
        if key in _JOINT_FIELDS:
            setattr(joints[0], key, v[0])
            setattr(joints[1], key, v[1])
        elif key in _BODY_FIELDS:
            body_name, attr = _BODY_FIELDS[key]
            body = getattr(p, body_name)
            setattr(body, attr, v)
            setattr(p, body_name, body)
        else:
            setattr(p, key, v)
    p.joints = joints
    return dd.Robot(p)


def square_moves(robot: Any, elbow: int = 1) -> list[tuple[np.ndarray, np.ndarray]]:
    """The four moves A->B->C->D->A of the square task (Fig. 15) as (q_start, q_end) [rad] pairs."""
    q = np.asarray(_dd().square_task_joint_targets(robot, elbow), dtype=float)
    return [(q[k].copy(), q[(k + 1) % 4].copy()) for k in range(4)]


# ----------------------------------------------------------------------------- sweep
def _columns_of_variant(values: Mapping[str, Any]) -> dict[str, float]:
    cols: dict[str, float] = {}
    for key, v in values.items():
        if isinstance(v, tuple):
            cols[f"{key}0"], cols[f"{key}1"] = v
        else:
            cols[key] = v
    return cols


_PLAN_COLUMNS = ("status", "ok", "loss_J", "loss0_J", "loss1_J", "peak_current0_A", "peak_current1_A",
                 "iterations", "solve_time_s", "message")
_SIM_COLUMNS = ("sim_status", "sim_ok", "sim_mae0_deg", "sim_mae1_deg", "sim_max_error0_deg", "sim_max_error1_deg",
                "sim_copper_loss_J", "sim_peak_current0_A", "sim_peak_current1_A", "sim_faults")


def _failed_row(message: str, simulate: bool) -> dict[str, Any]:
    row: dict[str, Any] = {c: math.nan for c in _PLAN_COLUMNS}
    row.update(status="Error", ok=False, iterations=-1, message=message)
    if simulate:
        row.update({c: math.nan for c in _SIM_COLUMNS})
        row.update(sim_status="NotRun", sim_ok=False, sim_faults=-1)
    return row


def _sweep_chunk(shared: tuple[Any, Any, bool, Any, Any], chunk: list[tuple[int, Mapping[str, Any], Any, Any, float]]
                 ) -> list[tuple[int, dict[str, Any]]]:
    """Rows (case index, results) of one chunk; every case of a chunk has the same variant."""
    base, options, simulate, servo, plant = shared
    dd = _dd()
    try:
        robot = apply_variant(base, chunk[0][1])
        kt = np.asarray(robot.torque_constant, float)
        if simulate:
            servo_v = servo if servo is not None else dd.ServoConfig.paper_default(robot)
            plant_v = plant if plant is not None else dd.PlantConfig.paper_default(robot)
    except Exception as e:  # noqa: BLE001 - an invalid variant fails its cases
        return [(idx, _failed_row(f"variant: {type(e).__name__}: {e}", simulate)) for idx, *_ in chunk]
    rows: list[tuple[int, dict[str, Any]]] = []
    for idx, _variant, q0, q1, tm in chunk:
        try:
            plan = dd.plan_ptp(robot, q0, q1, tm, options=options)
        except Exception as e:  # noqa: BLE001
            rows.append((idx, _failed_row(f"{type(e).__name__}: {e}", simulate)))
            continue
        tau = np.asarray(plan.tau, float)
        peak = np.max(np.abs(tau), axis=0) / kt if tau.size else np.full(2, np.nan)
        lpa = np.asarray(plan.loss_per_axis, float)
        row: dict[str, Any] = {
            "status": plan.status.name, "ok": bool(plan.ok), "loss_J": float(plan.loss), "loss0_J": float(lpa[0]),
            "loss1_J": float(lpa[1]), "peak_current0_A": float(peak[0]), "peak_current1_A": float(peak[1]),
            "iterations": int(plan.iterations), "solve_time_s": float(plan.solve_time),
            "message": "" if plan.ok else str(plan.message)}
        if simulate:
            if plan.ok:
                try:
                    s = _summary(idx, dd.simulate(robot, plan.trajectory, servo=servo_v, plant=plant_v), False)
                    row.update(sim_status=s.status, sim_ok=s.ok, sim_mae0_deg=s.mae_deg[0], sim_mae1_deg=s.mae_deg[1],
                               sim_max_error0_deg=s.max_error_deg[0], sim_max_error1_deg=s.max_error_deg[1],
                               sim_copper_loss_J=s.copper_loss_total, sim_peak_current0_A=s.peak_current[0],
                               sim_peak_current1_A=s.peak_current[1], sim_faults=s.faults)
                except Exception as e:  # noqa: BLE001
                    row.update({c: math.nan for c in _SIM_COLUMNS})
                    row.update(sim_status="Error", sim_ok=False, sim_faults=-1,
                               message=f"simulate: {type(e).__name__}: {e}")
            else:
                row.update({c: math.nan for c in _SIM_COLUMNS})
                row.update(sim_status="NotRun", sim_ok=False, sim_faults=-1)
        rows.append((idx, row))
    return rows


def _sweep_lost(simulate: bool) -> Callable[[list[Any], BaseException], list[Any]]:
    def lost(chunk: list[Any], e: BaseException) -> list[Any]:
        return [(c[0], _failed_row(f"the task failed as a whole: {type(e).__name__}: {e}", simulate)) for c in chunk]
    return lost


def sweep(robot: Any, variants: Sequence[Mapping[str, Any]], moves: Sequence[tuple[npt.ArrayLike, npt.ArrayLike]],
          tms: Sequence[float], *, client: Any = None, options: Any = None, simulate: bool = False,
          servo: Any = None, plant: Any = None, chunk_size: Optional[int] = None,
          progress: bool = True) -> "pd.DataFrame":
    """Plans every case of ``variants`` x ``moves`` x ``tms`` and returns one DataFrame row per case.

    ``robot``: the base robot. ``variants``: mappings of parameter -> value (VARIANT_PARAMETERS;
    joint parameters one value or a pair) and an optional "name"; an empty mapping is the base
    robot. ``moves``: (q_start, q_end) [rad] pairs (e.g. :func:`square_moves`). ``tms``: motion
    times [s]. ``simulate``: also run each planned move in closed loop (``servo``/``plant``, default
    the paper's configuration for each variant) and add the sim_* columns.

    Columns: variant (name), variant_index, the varied parameters (joint parameters as <name>0,
    <name>1), move, q0_start_rad, q1_start_rad, q0_end_rad, q1_end_rad, tm_s, then status (the
    PlanStatus name, "Error" when the case raised), ok, loss_J, loss0_J, loss1_J (eq. 29),
    peak_current0_A, peak_current1_A (max |τ| / Kt over the collocation points), iterations,
    solve_time_s, message. Rows are in the order variant, move, tm.
    """
    pd = _require("pandas", "batch.sweep (its result is a pandas DataFrame)")
    variants = list(variants)
    if not variants:
        variants = [{}]
    tms = [float(t) for t in tms]
    if not tms:
        raise ValueError("sweep: tms is empty: give at least one motion time [s]")
    moves_a = [(_pair(a, f"moves[{k}] q_start"), _pair(b, f"moves[{k}] q_end")) for k, (a, b) in enumerate(moves)]
    if not moves_a:
        raise ValueError("sweep: moves is empty: give at least one (q_start, q_end) pair")
    names: list[str] = []
    values: list[dict[str, Any]] = []
    for i, v in enumerate(variants):
        values.append(_variant_values(v, f"variants[{i}]"))
        names.append(str(v.get("name", f"variant {i}")))
    n = len(variants) * len(moves_a) * len(tms)
    _check_count(n, "sweep")
    cases: list[list[tuple[int, Mapping[str, Any], Any, Any, float]]] = []
    meta: list[dict[str, Any]] = []
    for i, v in enumerate(variants):
        per_variant = []
        for m, (q0, q1) in enumerate(moves_a):
            for tm in tms:
                idx = len(meta)
                meta.append({"variant": names[i], "variant_index": i, **_columns_of_variant(values[i]), "move": m,
                             "q0_start_rad": q0[0], "q1_start_rad": q0[1], "q0_end_rad": q1[0], "q1_end_rad": q1[1],
                             "tm_s": tm})
                per_variant.append((idx, {k: x for k, x in v.items() if k != "name"}, q0, q1, tm))
        cases.append(per_variant)
    if chunk_size is None:
        chunk_size = chunk_size_for(n, 1 if client is None else _n_workers(client))
    if chunk_size < 1:
        raise ValueError(f"chunk_size = {chunk_size} is invalid: must be >= 1")
    chunks = [c for per in cases for c in _chunks(per, chunk_size)]  # a chunk never mixes variants
    results = _run(_sweep_chunk, (robot, options, simulate, servo, plant), chunks, _sweep_lost(simulate),
                   client=client, progress=progress, label="sweep cases")
    rows: list[Optional[dict[str, Any]]] = [None] * n
    for idx, row in itertools.chain.from_iterable(results):
        rows[idx] = {**meta[idx], **row}
    return pd.DataFrame([r if r is not None else {**meta[k], **_failed_row("no result", simulate)}
                         for k, r in enumerate(rows)])


def write_table(df: "pd.DataFrame", path: "os.PathLike[str] | str") -> str:
    """Writes ``df`` atomically as CSV (".csv") or Parquet (".parquet", needs pyarrow); returns the path."""
    from pathlib import Path  # noqa: PLC0415

    from .io import atomic_write_bytes, atomic_write_text  # noqa: PLC0415

    p = Path(path)
    if p.suffix == ".parquet":
        _require("pyarrow", "writing Parquet")
        import io as _io  # noqa: PLC0415

        buf = _io.BytesIO()
        df.to_parquet(buf, index=False)
        atomic_write_bytes(p, buf.getvalue())
    elif p.suffix == ".csv":
        atomic_write_text(p, df.to_csv(index=False, float_format="%.17g"))
    else:
        raise ValueError(f"{path}: unknown table format '{p.suffix}' (expected .csv or .parquet)")
    return str(p)


# ----------------------------------------------------------------------------- clusters
def local_client(n_workers: int = 2, **kwargs: Any) -> Any:
    """A ``dask.distributed.Client`` on a new LocalCluster of ``n_workers`` worker **processes** with one
    thread each (every case independent of the others; see the module docstring). Dask's nannies start the workers with
    one BLAS thread (OMP/MKL/OPENBLAS_NUM_THREADS = 1, its ``distributed.nanny.pre-spawn-environ``
    default). Close it with ``client.close()`` and ``client.cluster.close()``."""
    distributed = _require("dask.distributed", "batch.local_client")
    if n_workers < 1:
        raise ValueError(f"n_workers = {n_workers} is invalid: must be >= 1")
    kwargs.setdefault("dashboard_address", ":0")  # a free port: several clusters may run on one machine
    kwargs.setdefault("silence_logs", 40)  # logging.ERROR
    cluster = distributed.LocalCluster(n_workers=n_workers, processes=True, threads_per_worker=1, **kwargs)
    return distributed.Client(cluster)

