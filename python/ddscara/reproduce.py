"""``ddscara reproduce``: the seed's study (Liu et al., IEEE Access 2024) on a robot, as a report.

Sections (each needs only the parts of the extension it uses; a missing part or a failure is
reported loudly in the report and makes :func:`run` return a non-zero status):

1. Coupling disturbance of axis 1 on axis 0 for N = 1, 20, 100 (Figs. 3-4)         core only
2. Table 2, S-curve rows: copper loss of the A -> B move, DDSCARA and reducer        core only
3. Table 2, DCM rows, with the currents and paths of Figs. 9-10                    planner
4. Bode plot of axis 0 at θ2 = 47°, without / with the scheduled filters (Fig. 13)  servo + simulator
5. DFF off / on: position error and currents (Fig. 14)                             servo + simulator
6. Square task for several tm, S-curve vs DCM in closed loop (Figs. 16-20, Table 6) servo + simulator + planner

Every figure is written as PNG with the data behind it as CSV, every table as CSV, and the key
figures of the whole run as ``summary.json``. Sentences comparing with the seed are computed
from the data (:func:`compare_value` and friends), never written in.
"""
from __future__ import annotations

import hashlib
import math
import time
import traceback
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Optional, Sequence

import numpy as np
import numpy.typing as npt

from . import plotting as pl
from .io import (atomic_write_text, commit_staged_dir, discard_staging_dir, staging_dir, write_csv, write_json,
                 write_rows_csv)
from .progress import Progress
from .report import DataLinks, Error, Figure, Heading, Note, Paragraph, Report, Table
from . import simtools as st
from .simtools import MissingApiError

DEG = math.pi / 180.0

#: The seed's numbers used as references (section, figure or table in the paper).
SEED: dict[str, Any] = {
    # Table 2 (A -> B in 400 ms), copper loss by eq. (29) [J]: (axis 0, axis 1, total)
    "table2": {
        ("S-curve", "DDSCARA"): (5.1, 2.3, 7.4),
        ("S-curve", "Reducer"): (7.3, 3.6, 10.9),
        ("DCM", "DDSCARA"): (3.5, 0.4, 3.9),
        ("DCM", "Reducer"): (4.7, 2.4, 7.1),
    },
    "table2_A": (0.18, 0.10),  # [m]
    "table2_B": (0.275, 0.27),  # [m]
    "table2_tm": 0.4,  # [s]
    # Fig. 13 / Section V-B: resonances [Hz] of axis 0 at θ2 = 47°, phase margin with filters [deg]
    "bode_theta2_deg": 47.0,
    "bode_resonances_hz": (20.0, 73.7, 271.7),
    "bode_phase_margin_deg": 35.0,
    "bode_filtered_peak_db": -20.0,
    # Fig. 14: DFF reduces the position error about ten times
    "dff_error_ratio": 10.0,
    # Table 6: MAE [deg] per axis at tm = 0.3 / 0.4 s; percentage decrease with the DCM
    "table6": {
        ("S-curve", 0.3): (0.034, 0.0631),
        ("S-curve", 0.4): (0.0145, 0.0222),
        ("DCM", 0.3): (0.0162, 0.0203),
        ("DCM", 0.4): (0.0112, 0.0145),
    },
    "table6_decrease_pct": {0.3: (52.4, 67.8), 0.4: (22.8, 34.7)},
    # Fig. 20 / abstract: power loss reduction by the DCM at tm = 0.3 s [%]
    "fig20_loss_reduction_pct": {0.3: 50.3},
    # Table 5
    "alpha": 0.2,
    "beta": 0.2,
    "square_tm": (0.3, 0.35, 0.4, 0.45),
    "square_rest": 0.1,
}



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

    dd: Any  #: the ddscara module
    robot: Any  #: the robot under study (the "DDSCARA")
    robot_label: str
    out: Path
    settings: Settings
    summary: dict[str, Any] = field(default_factory=dict)
    cache: dict[Any, Any] = field(default_factory=dict)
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
        missing = [n for n in names if _resolve(self.dd, n) is None]
        if missing:
            raise MissingApiError(
                "this build of the ddscara extension lacks "
                + ", ".join(f"`ddscara.{n}`" for n in missing)
                + " (rebuild with the servo/simulator/planner components, see README)"
            )


def _resolve(obj: Any, dotted: str) -> Any:
    for part in dotted.split("."):
        obj = getattr(obj, part, None)
        if obj is None:
            return None
    return obj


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


def _db(x: float) -> str:
    """A margin in dB; ∞ when the phase never reaches −180°."""
    return "∞ (no −180° crossing)" if math.isinf(x) else f"{x:.1f} dB"


def fmt(x: float, digits: int = 3) -> str:
    """Table cell for a number."""
    if x is None or not np.isfinite(x):
        return "–"
    return f"{x:.{digits}g}"


# ----------------------------------------------------------------------------- helpers
def with_ratio(dd: Any, robot: Any, N: float) -> Any:
    """A copy of ``robot`` with reduction ratio N on both joints (links and motors unchanged)."""
    p = robot.params
    joints = p.joints
    for j in joints:
        j.ratio = float(N)
    p.joints = joints
    return dd.Robot(p)


MOTOR_FIELDS = ("rotor_inertia", "ratio", "viscous", "coulomb", "torque_constant", "resistance", "inductance",
                "continuous_current", "peak_current", "torque_limit")


def reducer_variant(dd: Any, robot: Any, N: float) -> Any:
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


def sample(traj: Any, n: int = 801) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(t, q, v, a) of a trajectory on n uniform samples over its duration."""
    import ddscara as dd  # noqa: PLC0415

    return st.sample(dd, traj, n)


def currents(robot: Any, q: np.ndarray, v: np.ndarray, a: np.ndarray) -> np.ndarray:
    """Dynamics currents τ/Kt [A] (eq. 25) at many states, shape (n, 2)."""
    return np.asarray(robot.feedforward_current(q, v, a))


def reach_annulus(robot: Any) -> tuple[float, float]:
    """(r_min, r_max) of the workspace [m]: the annulus within the elbow's joint limits."""
    r_min, r_max = robot.workspace_annulus()
    return float(r_min), float(r_max)


def attr(obj: Any, *names: str) -> Any:
    """The first attribute of ``obj`` among ``names`` (API names may vary across builds).

    Raises MissingApiError naming the first when none is present.
    """
    for n in names:
        if hasattr(obj, n):
            v = getattr(obj, n)
            return v() if callable(v) and not hasattr(v, "__len__") and n.startswith("get_") else v
    raise MissingApiError(f"{type(obj).__name__} has no attribute {names[0]!r}")


# ----------------------------------------------------------------------------- section 1
def section_coupling(ctx: Context, rep: Report) -> None:
    """Figs. 3-4: θ1 held at 0, θ2 0 -> 90° in 400 ms; axis-0 motor torque for N = 1, 20, 100."""
    dd, s = ctx.dd, ctx.settings
    rep.add(Heading("1. Coupling disturbance of axis 1 on axis 0 (Figs. 3–4)"))
    tm = 0.4
    traj = dd.scurve([0.0, 0.0], [0.0, 90.0 * DEG], tm, alpha=SEED["alpha"], beta=SEED["beta"])
    t, q, v, a = sample(traj, s.coupling_samples)
    ratios = (1.0, 20.0, 100.0)
    tau: dict[float, np.ndarray] = {}
    for N in ratios:
        rN = ctx.robot if N == 1.0 and np.allclose(ctx.robot.ratio, 1.0) else with_ratio(dd, ctx.robot, N)
        tau[N] = np.asarray(rN.motor_torque(q, v, a))[:, 0]
    # Independent path: the reflected disturbance of eq. (21) is τd1 / N1 (eq. 19) when θ1 is held.
    td1 = np.asarray(ctx.robot.coupling_torque(q, v, a))[:, 0]
    check = max(float(np.max(np.abs(tau[N] - td1 / N))) for N in ratios)
    write_csv(ctx.path("coupling.csv"),
              ["t_s", "theta2_deg", "theta2_rate_deg_s", "tau0_N1_Nm", "tau0_N20_Nm", "tau0_N100_Nm"],
              [t, q[:, 1] / DEG, v[:, 1] / DEG, tau[1.0], tau[20.0], tau[100.0]])
    pl.panels(
        ctx.path("fig03_04_coupling.png"),
        "Axis-0 motor torque needed to hold θ1 = 0 while θ2 moves 0 → 90° in 400 ms",
        [[
            ("motion of axis 1 (S-curve, α = β = 0.2)", "θ2 [deg]  /  dθ2/dt [deg/s ÷ 10]",
             [pl.Series(t, q[:, 1] / DEG, "θ2 [deg]", "ref"), pl.Series(t, v[:, 1] / DEG / 10, "dθ2/dt / 10 [deg/s]", "ref", "--")]),
            ("Fig. 3: with reducers", "axis-0 motor torque [N·m]",
             [pl.Series(t, tau[20.0], "N = 20", "#6a9a2f"), pl.Series(t, tau[100.0], "N = 100", "#8e44ad")]),
            ("Fig. 4: direct drive", "axis-0 motor torque [N·m]", [pl.Series(t, tau[1.0], "N = 1 (DDSCARA)", "dcm")]),
        ]],
        width=14.0, height_per_row=3.6,
    )
    peak = {N: float(np.max(np.abs(tau[N]))) for N in ratios}
    rms = {N: float(np.sqrt(np.trapezoid(tau[N] ** 2, t) / tm)) for N in ratios}
    ctx.summary["coupling"] = {"peak_Nm": {str(int(N)): peak[N] for N in ratios},
                               "rms_Nm": {str(int(N)): rms[N] for N in ratios}, "tau_over_N_check_Nm": check}
    write_json(ctx.path("coupling.json"), ctx.summary["coupling"])
    rep.add(Paragraph(
        f"Axis 1 moves 0 → 90° in {tm * 1e3:.0f} ms on the seed's S-curve (α = β = 0.2) while axis 0 is held at 0°. "
        "With θ̇1 = θ̈1 = 0, eq. (21) leaves only the coupling term: the axis-0 motor must supply "
        "(in the seed's 1-based subscripts) τ1 = τd1 / N1 with τd1 = M12 θ̈2 + C221 θ̇2² (eq. 19). The curves are computed from `motor_torque` "
        f"(eqs. 21–22) for the robot's links with both ratios set to N; they match τd1/N from `coupling_torque` "
        + ("exactly." if check == 0.0 else f"within {check:.1e} N·m.")))
    rep.add(Table(["N", "peak |τ| axis 0 [N·m]", "RMS τ axis 0 [N·m]", "peak relative to N = 1"],
                  [[f"{int(N)}", fmt(peak[N]), fmt(rms[N]), fmt(peak[N] / peak[1.0])] for N in ratios],
                  "Axis-0 torque needed to reject the coupling of axis 1"))
    rep.add(Figure("fig03_04_coupling.png",
                   "Figs. 3–4 reproduced: axis-0 motor torque for N = 20 and 100 (middle) and N = 1 (right)."))
    rep.add(DataLinks(["coupling.csv", "coupling.json"]))
    dec = peak[1.0] > peak[20.0] > peak[100.0]
    rep.add(compare_direction(
        "the disturbance of axis 1 on axis 0 shrinks as the reduction ratio grows and is large and irregular "
        "for the DDSCARA (the figures give no numbers).", dec,
        f"peak |τ| of axis 0 = {peak[1.0]:.3g} N·m at N = 1, {peak[20.0]:.3g} N·m at N = 20 and {peak[100.0]:.3g} N·m "
        f"at N = 100 (factor {peak[1.0] / peak[100.0]:.0f} between N = 1 and 100; in this rigid model the "
        "reflected disturbance scales exactly as 1/N, so the shape is the same for every N)"))


# ----------------------------------------------------------------------------- section 2/3
def _table2_task(ctx: Context) -> tuple[np.ndarray, np.ndarray, Any]:
    dd = ctx.dd
    qA = np.asarray(ctx.robot.inverse_kinematics(SEED["table2_A"], 1))
    qB = np.asarray(ctx.robot.inverse_kinematics(SEED["table2_B"], 1))
    if "reducer" not in ctx.cache:
        ctx.cache["reducer"] = reducer_variant(dd, ctx.robot, ctx.settings.reducer_ratio)
    return qA, qB, ctx.cache["reducer"]


def section_table2_scurve(ctx: Context, rep: Report) -> None:
    """Table 2, S-curve rows: loss of the A -> B move for the DDSCARA and the reducer SCARA."""
    dd = ctx.dd
    rep.add(Heading("2. Copper loss of the S-curve A → B (Table 2, S-curve rows)"))
    qA, qB, red = _table2_task(ctx)
    tm = SEED["table2_tm"]
    rows = []
    res: dict[str, Any] = {}
    for label, rob in (("DDSCARA", ctx.robot), ("Reducer", red)):
        traj = dd.scurve(qA, qB, tm, alpha=SEED["alpha"], beta=SEED["beta"])
        loss = np.asarray(dd.copper_loss(rob, traj))
        seed = SEED["table2"][("S-curve", label)]
        res[label] = {"axis0_J": float(loss[0]), "axis1_J": float(loss[1]), "total_J": float(loss.sum())}
        rows.append(["S-curve", label, fmt(loss[0]), fmt(loss[1]), fmt(loss.sum()), fmt(seed[2]),
                     f"{pct_change(loss.sum(), seed[2]):+.0f} %"])
        ctx.cache[("scurve", label)] = (traj, loss)
    ctx.summary["table2_scurve"] = res
    write_rows_csv(ctx.path("table2_scurve.csv"),
                   ["method", "structure", "axis0_J", "axis1_J", "total_J", "seed_total_J"],
                   [["S-curve", k, v["axis0_J"], v["axis1_J"], v["total_J"], SEED["table2"][("S-curve", k)][2]]
                    for k, v in res.items()])
    rep.add(Paragraph(
        f"Task of Section IV: A = ({SEED['table2_A'][0]}, {SEED['table2_A'][1]}) m → B = ({SEED['table2_B'][0]}, "
        f"{SEED['table2_B'][1]}) m in {tm * 1e3:.0f} ms, elbow branch θ2 > 0, joint-space S-curve with "
        f"α = β = 0.2 (Table 5). Loss ∫ k(i1² R1 + i2² R2) dt (the seed's subscripts 1, 2 = axes 0, 1), eq. (29), k = {ctx.robot.params.copper_loss_phase_factor:g}, "
        f"currents from the motor-side inverse dynamics. DDSCARA = {ctx.robot_label}; reducer = the same arm (links, "
        f"bodies, limits) with the motors and N = {ctx.settings.reducer_ratio:g} reducers of "
        f"`Robot.paper_reducer` (identical to `Robot.paper_reducer({ctx.settings.reducer_ratio:g})` for the paper's "
        "platform)."))
    rep.add(Table(["method", "structure", "axis 0 [J]", "axis 1 [J]", "total [J]", "seed total [J]", "vs seed"],
                  rows, "S-curve copper loss, A → B in 400 ms"))
    rep.add(DataLinks(["table2_scurve.csv"]))
    for label in ("DDSCARA", "Reducer"):
        rep.add(compare_value(f"S-curve loss, {label}", res[label]["total_J"],
                              SEED["table2"][("S-curve", label)][2], "J"))
    dd_vs_red = res["DDSCARA"]["total_J"] < res["Reducer"]["total_J"]
    rep.add(compare_direction(
        "the reducer SCARA dissipates more than the DDSCARA on the S-curve (10.9 J vs 7.4 J).", dd_vs_red,
        f"{res['Reducer']['total_J']:.3g} J (reducer) vs {res['DDSCARA']['total_J']:.3g} J (DDSCARA); the seed "
        "gives no data on the reducer arm's motors, so the reducer preset's motors are assumptions (docs/model.md)"))


def _plan(ctx: Context, robot: Any, q0: npt.ArrayLike, q1: npt.ArrayLike, tm: float) -> Any:
    plan = ctx.dd.plan_ptp(robot, np.asarray(q0, float), np.asarray(q1, float), tm, segments=ctx.settings.segments)
    if not bool(attr(plan, "ok")):
        raise RuntimeError(f"planner returned status {plan.status} ({getattr(plan, 'message', '')}) for tm = {tm} s")
    return plan


def section_table2_dcm(ctx: Context, rep: Report) -> None:
    """Table 2, DCM rows, and Figs. 9-10 (currents and paths of both methods and both arms)."""
    dd = ctx.dd
    rep.add(Heading("3. Minimum-loss trajectory (DCM) vs S-curve, DDSCARA vs reducer (Table 2, Figs. 9–10)"))
    ctx.require("plan_ptp")
    if ("scurve", "DDSCARA") not in ctx.cache:
        raise RuntimeError("section 2 (S-curve rows) did not run; it provides the S-curve reference")
    qA, qB, red = _table2_task(ctx)
    tm = SEED["table2_tm"]
    res: dict[str, Any] = {}
    rows = []
    curves: dict[tuple[str, str], tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]] = {}
    csv_cols: list[np.ndarray] = []
    csv_head: list[str] = []
    n = 401
    for label, rob in (("DDSCARA", ctx.robot), ("Reducer", red)):
        plan = _plan(ctx, rob, qA, qB, tm)
        loss_dcm = np.asarray(attr(plan, "loss_per_axis"), float)
        traj_dcm = st.as_trajectory(dd, attr(plan, "trajectory"))
        # Independent re-evaluation of the planned trajectory by the copper-loss evaluator (eq. 29).
        loss_eval = np.asarray(dd.copper_loss(rob, traj_dcm))
        traj_s, loss_s = ctx.cache[("scurve", label)]
        for meth, traj in (("S-curve", traj_s), ("DCM", traj_dcm)):
            t, q, v, a = sample(traj, n)
            i = currents(rob, q, v, a)
            xy = np.asarray(rob.forward_kinematics(q))
            curves[(meth, label)] = (t, i, xy, q)
            tag = f"{'scurve' if meth == 'S-curve' else 'dcm'}_{label.lower()}"
            csv_head += [f"i0_{tag}_A", f"i1_{tag}_A", f"x_{tag}_m", f"y_{tag}_m", f"q0_{tag}_rad", f"q1_{tag}_rad"]
            csv_cols += [i[:, 0], i[:, 1], xy[:, 0], xy[:, 1], q[:, 0], q[:, 1]]
        saving = pct_change(loss_dcm.sum(), loss_s.sum())
        res[label] = {"scurve_J": loss_s.tolist(), "dcm_J": loss_dcm.tolist(), "dcm_reevaluated_J": loss_eval.tolist(),
                      "scurve_total_J": float(loss_s.sum()), "dcm_total_J": float(loss_dcm.sum()),
                      "saving_pct": -saving}
        seed = SEED["table2"][("DCM", label)]
        rows.append(["DCM", label, fmt(loss_dcm[0]), fmt(loss_dcm[1]), fmt(loss_dcm.sum()), fmt(seed[2]),
                     f"{-saving:.1f} %", f"{-pct_change(seed[2], SEED['table2'][('S-curve', label)][2]):.1f} %"])
    ctx.summary["table2_dcm"] = res
    write_csv(ctx.path("fig09_10_currents_paths.csv"), ["t_s"] + csv_head, [curves[("S-curve", "DDSCARA")][0]] + csv_cols)
    write_rows_csv(ctx.path("table2.csv"),
                   ["method", "structure", "axis0_J", "axis1_J", "total_J", "seed_axis0_J", "seed_axis1_J", "seed_total_J"],
                   [[m, k, *(res[k]["scurve_J"] if m == "S-curve" else res[k]["dcm_J"]),
                     (sum(res[k]["scurve_J"]) if m == "S-curve" else sum(res[k]["dcm_J"])), *SEED["table2"][(m, k)]]
                    for m in ("S-curve", "DCM") for k in ("DDSCARA", "Reducer")])
    # Fig. 9: currents
    grid = []
    for label in ("DDSCARA", "Reducer"):
        row = []
        for ax in (0, 1):
            row.append((f"{label}, axis {ax}", "current [A]",
                        [pl.Series(curves[(m, label)][0], curves[(m, label)][1][:, ax], m,
                                   "scurve" if m == "S-curve" else "dcm") for m in ("S-curve", "DCM")]))
        grid.append(row)
    pl.panels(ctx.path("fig09_currents.png"), "Fig. 9: currents of the A → B move, S-curve vs DCM (tm = 0.4 s)", grid)
    # Fig. 10: paths
    series = []
    jseries = []
    # Both arms run the same joint-space S-curve: one curve, said so, rather than one hidden under the other.
    same_s = bool(np.allclose(curves[("S-curve", "DDSCARA")][3], curves[("S-curve", "Reducer")][3], atol=1e-9))
    for label, style in (("DDSCARA", "-"), ("Reducer", "--")):
        for m in ("S-curve", "DCM"):
            _, _, xy, q = curves[(m, label)]
            col = "scurve" if m == "S-curve" else "dcm"
            name = f"{m}, {label}"
            if m == "S-curve" and same_s:
                if label == "Reducer":
                    continue
                name = "S-curve, DDSCARA and Reducer (the same path)"
            series.append(pl.Series(xy[:, 0], xy[:, 1], name, col, style))
            jseries.append(pl.Series(q[:, 0], q[:, 1], name, col, style))
    pl.paths_xy(ctx.path("fig10_paths.png"), "Fig. 10: paths of the A → B move", series,
                points={"A": SEED["table2_A"], "B": SEED["table2_B"]}, reach=reach_annulus(ctx.robot),
                joint_series=jseries)
    pl.bar_panels(
        ctx.path("table2_losses.png"), "Table 2: copper loss of the A → B move in 0.4 s (eq. 29)",
        [(label, ["axis 0", "axis 1", "total"],
          {m: [*res[label]["scurve_J" if m == "S-curve" else "dcm_J"], sum(res[label]["scurve_J" if m == "S-curve" else "dcm_J"])]
           for m in ("S-curve", "DCM")},
          {m: list(SEED["table2"][(m, label)]) for m in ("S-curve", "DCM")})
         for label in ("DDSCARA", "Reducer")],
        "copper loss [J]", colors={"S-curve": "scurve", "DCM": "dcm"})
    rep.add(Paragraph(
        f"The DCM rows come from `plan_ptp` (Hermite–Simpson collocation, {ctx.settings.segments} segments, "
        "minimum of eq. 29 subject to eqs. 30–32). The planned trajectory is re-evaluated by the independent "
        "copper-loss integrator: "
        + "; ".join(f"{k} {sum(res[k]['dcm_J']):.4g} J planned vs {sum(res[k]['dcm_reevaluated_J']):.4g} J re-evaluated"
                    for k in res) + "."))
    rep.add(Table(["method", "structure", "axis 0 [J]", "axis 1 [J]", "total [J]", "seed total [J]",
                   "saving vs S-curve", "seed saving"], rows, "DCM copper loss, A → B in 400 ms"))
    rep.add(Figure("table2_losses.png", "Table 2 reproduced: bars are computed, black dashes with ◇ the seed's values."))
    rep.add(Figure("fig09_currents.png", "Fig. 9 reproduced: currents of both axes, DDSCARA (top) and reducer (bottom)."))
    rep.add(Figure("fig10_paths.png", "Fig. 10 reproduced: tool-point paths (left) and joint-space paths (right)."))
    rep.add(DataLinks(["table2.csv", "fig09_10_currents_paths.csv"]))
    for label in ("DDSCARA", "Reducer"):
        rep.add(compare_value(f"DCM loss, {label}", res[label]["dcm_total_J"], SEED["table2"][("DCM", label)][2], "J"))
    s_dd, s_red = res["DDSCARA"]["saving_pct"], res["Reducer"]["saving_pct"]
    rep.add(compare_direction(
        "the DCM saves more on the DDSCARA (47 %) than on the reducer SCARA (35 %).", s_dd > s_red,
        f"the DCM saves {s_dd:.1f} % on the DDSCARA and {s_red:.1f} % on the reducer SCARA"))
    dev = {}
    for label in ("DDSCARA", "Reducer"):
        a_ = curves[("S-curve", label)][2]
        b_ = curves[("DCM", label)][2]
        dev[label] = float(np.max(np.linalg.norm(a_ - b_, axis=1)))
    ctx.summary["table2_dcm"]["path_deviation_m"] = dev
    rep.add(compare_direction(
        "the reducer SCARA's optimal path stays close to the S-curve path while the DDSCARA's departs from it (Fig. 10).",
        dev["DDSCARA"] > dev["Reducer"],
        f"largest distance between the DCM and S-curve tool paths {dev['DDSCARA'] * 1e3:.1f} mm (DDSCARA) vs "
        f"{dev['Reducer'] * 1e3:.1f} mm (reducer)"))


# ----------------------------------------------------------------------------- servo/sim helpers
def servo_plant(ctx: Context, *, dff: bool = True, filters: bool = True) -> tuple[Any, Any]:
    """Paper-default servo (with the given switches) and plant configurations for the robot."""
    dd = ctx.dd
    servo = st.paper_servo(dd, ctx.robot, dff=dff, filters=filters)
    if "plant" not in ctx.cache:
        ctx.cache["plant"] = st.paper_plant(dd, ctx.robot)
    return servo, ctx.cache["plant"]


def _check_faults(log: st.SimLog, what: str) -> None:
    txt = st.faults_text(log.faults)
    if txt:
        raise RuntimeError(f"the servo faulted during {what}: {txt}")


# ----------------------------------------------------------------------------- section 4
def _low_pass_only(servo: Any) -> Any:
    """A copy of ``servo`` with every filter bank reduced to slot 0 (the low-pass)."""
    s = servo.copy()
    for ax in range(2):
        bank = s.axes[ax].filters
        for k in range(1, len(bank)):
            bank[k].enabled = False
    return s


def _frozen_filters(servo: Any, theta2: float) -> Any:
    """A copy of ``servo`` whose filter schedules are frozen at the posture ``theta2`` [rad]."""
    s = servo.copy()
    for ax in range(2):
        bank = s.axes[ax].filters
        for k in range(len(bank)):
            if bank[k].enabled:
                bank[k].schedule = type(bank[k].schedule).constant(bank[k].schedule.evaluate(theta2))
    return s


def section_bode(ctx: Context, rep: Report) -> None:
    """Fig. 13: open loop of the elbow at θ2 = 47° without filters, with the low-pass only and with the
    preset's scheduled filters; stability over the postures; the tuner rerun."""
    dd, s = ctx.dd, ctx.settings
    axis = 1
    rep.add(Heading("4. Resonances and filters: Bode plot of the elbow at θ2 = 47° (Fig. 13)"))
    ctx.require("frequency_response", "closed_loop_stability", "tune_filters_detailed", "ServoConfig.paper_default",
                "PlantConfig.paper_default")
    th2 = SEED["bode_theta2_deg"] * DEG
    f = np.logspace(np.log10(s.bode_fmin), np.log10(s.bode_fmax), s.bode_points)
    servo_off, plant = servo_plant(ctx, filters=False)
    preset, _ = servo_plant(ctx, filters=True)
    loops = {"without filters": servo_off, "low-pass only": _low_pass_only(preset), "scheduled filters": preset}
    bodes = {k: st.frequency_response(dd, ctx.robot, v, plant, th2, axis, f) for k, v in loops.items()}
    stab = {k: dd.closed_loop_stability(ctx.robot, v, plant, th2) for k, v in loops.items()}
    off, lp, on = bodes["without filters"], bodes["low-pass only"], bodes["scheduled filters"]
    shoulder = st.frequency_response(dd, ctx.robot, preset, plant, th2, 0, f)
    shoulder_off = st.frequency_response(dd, ctx.robot, servo_off, plant, th2, 0, f)
    write_csv(ctx.path("fig13_bode.csv"),
              ["f_Hz", "mag_no_filters_dB", "phase_no_filters_deg", "mag_low_pass_only_dB", "phase_low_pass_only_deg",
               "mag_filters_dB", "phase_filters_deg"],
              [off.f, off.mag_db, off.phase_deg, lp.mag_db, lp.phase_deg, on.mag_db, on.phase_deg])

    # Stability and margins over the postures: unfiltered, scheduled, and the schedule frozen at 47°.
    ctx.status("filters over the posture range")
    frozen = _frozen_filters(preset, th2)
    j1 = ctx.robot.params.joints[1]
    sweep = np.radians(np.arange(-150.0, 150.0 + 1e-9, 25.0))
    sweep = sweep[(sweep >= j1.position_min - 1e-12) & (sweep <= j1.position_max + 1e-12)]
    over: dict[str, dict[str, Any]] = {}
    for name, sv in (("without filters", servo_off), ("scheduled filters", preset), ("frozen at 47°", frozen)):
        pms = [[dd.frequency_response(ctx.robot, sv, plant, theta2=float(t), axis=a).phase_margin_deg for t in sweep]
               for a in (0, 1)]
        rad = [dd.closed_loop_stability(ctx.robot, sv, plant, float(t)).spectral_radius for t in sweep]
        over[name] = {"worst_phase_margin_deg": [float(np.min(p)) for p in pms],
                      "worst_at_theta2_deg": [float(np.degrees(sweep[int(np.argmin(p))])) for p in pms],
                      "max_spectral_radius": float(np.max(rad)), "min_spectral_radius": float(np.min(rad)),
                      "stable_everywhere": bool(np.max(rad) < 1.0), "unstable_everywhere": bool(np.min(rad) >= 1.0)}
    ctx.status("rerunning tune_filters")
    tuned = dd.tune_filters_detailed(ctx.robot, preset, plant)  # keeps the low-pass, replaces the rest
    same_as_preset = True
    for ax in range(2):
        for k in range(len(preset.axes[ax].filters)):
            a, b = preset.axes[ax].filters[k], tuned.servo.axes[ax].filters[k]
            if a.enabled != b.enabled or (a.enabled and not np.allclose(a.schedule.knots, b.schedule.knots, rtol=1e-6)):
                same_as_preset = False

    def entry(b: st.Bode, k: str) -> dict[str, Any]:
        sr = stab[k]
        return {**st.margins_entry(b), "stable": bool(sr.stable), "spectral_radius": float(sr.spectral_radius),
                "dominant_Hz": float(sr.dominant_frequency),
                # The sensitivity of an unstable loop means nothing: none given.
                "peak_sensitivity_dB": b.margins.peak_sensitivity_db if sr.stable and b.margins else None}

    peaks = {"axis0": st.peaks_of(shoulder_off) or [], "axis1": st.peaks_of(off) or []}
    res = {"theta2_deg": SEED["bode_theta2_deg"], "axis": axis, "without_filters": entry(off, "without filters"),
           "low_pass_only": entry(lp, "low-pass only"), "with_filters": entry(on, "scheduled filters"),
           "axis0_with_filters": st.margins_entry(shoulder),
           "over_postures": {"theta2_deg": [float(x) for x in np.degrees(sweep)], **over},
           "tune_filters_rerun": {"worst_phase_margin_deg": [float(x) for x in tuned.worst_phase_margin_deg],
                                  "stable": bool(tuned.stable), "same_schedules_as_preset": same_as_preset},
           "resonance_peaks_Hz_dB": {k: [list(p[:2]) for p in v] for k, v in peaks.items()}}
    ctx.summary["bode"] = res
    write_json(ctx.path("fig13_margins.json"), res)
    pl.bode(ctx.path("fig13_bode.png"), "Fig. 13: open loop of the elbow (axis 1) at θ2 = 47°",
            [("without filters", off.f, off.mag_db, off.phase_deg, "off"),
             ("low-pass only", lp.f, lp.mag_db, lp.phase_deg, "#b8860b"),
             ("scheduled filters", on.f, on.mag_db, on.phase_deg, "on")],
            seed_freqs=SEED["bode_resonances_hz"],
            margins={k: st.margin_mark(b) for k, b in bodes.items()},
            mag_lines=[(-20.0, "−20 dB (seed: resonances after filtering)")])
    rep.add(Paragraph(
        "Open-loop frequency response of the elbow's velocity loop (velocity PI, filter bank, closed current loops, "
        "the inverter's one-tick delay, compliant-joint plant linearized at θ2 = 47°, the shoulder's loops closed) "
        "from `frequency_response`, for three servos: the filter banks switched off; the 2 kHz low-pass alone; and "
        "`ServoConfig.paper_default`'s scheduled Bi-Quads, which `tune_filters` placed on this plant (eq. 24 with "
        "ωz on the resonance and the shape chosen for the smallest worst-case peak sensitivity; docs/sim.md). "
        "Stability is the exact one of the sampled-data loop, both axes closed (`closed_loop_stability`: spectral "
        "radius < 1). In the plant preset the elbow's motor side carries 1/40 of the axis inertia, as in a direct "
        "drive: above the 272 Hz resonance the loop gain is 40× the rigid one. "
        f"{len(off.f)} log-spaced points from {s.bode_fmin:g} to {s.bode_fmax:g} Hz; phase margin = the smallest "
        "180° + ∠L over the 0 dB crossings, phase unwrapped from the lowest frequency (negative = unstable), read "
        "at the crossover where it occurs (every crossing is listed); gain margin at the −180° phase crossings, "
        "negative for an unstable loop (the gain reduction that brings the nearest crossing with |L| > 1 onto −1); "
        "no peak sensitivity for an unstable loop."))
    rows = []
    for k, b in bodes.items():
        e = res[{"without filters": "without_filters", "low-pass only": "low_pass_only",
                 "scheduled filters": "with_filters"}[k]]
        xs = ", ".join(f"{fx:.0f} ({px:.1f}°)" for fx, px in zip(e["crossings_Hz"], e["crossing_phase_margins_deg"]))
        gm = b.gain_margin_db
        rows.append([k, xs or "none", f"{fmt(b.phase_margin_deg)} at {b.crossover_hz:.0f} Hz",
                     ("∞" if gm > 0 else "−∞") if math.isinf(gm) else fmt(gm),
                     fmt(e["peak_sensitivity_dB"]) if e["peak_sensitivity_dB"] is not None else "– (unstable)",
                     f"{e['spectral_radius']:.5f} ({'stable' if e['stable'] else 'unstable'}, {e['dominant_Hz']:.0f} Hz)",
                     fmt(SEED["bode_phase_margin_deg"]) if k == "scheduled filters" else "–"])
    rep.add(Table(["loop", "0 dB crossings [Hz] (phase margin)", "phase margin [deg]", "gain margin [dB]",
                   "peak sensitivity [dB]", "spectral radius", "seed phase margin [deg]"], rows,
                  "The elbow's loop at θ2 = 47°"))
    prow = []
    for name, o in over.items():
        pm = o["worst_phase_margin_deg"]
        prow.append([name, fmt(pm[0]), fmt(pm[1]), f"{o['max_spectral_radius']:.5f}",
                     "yes" if o["stable_everywhere"] else "no"])
    rep.add(Table(["servo", "worst PM, shoulder [deg]", "worst PM, elbow [deg]", "largest spectral radius",
                   "stable at every posture"], prow,
                  f"Over θ2 = {np.degrees(sweep[0]):.0f}° … {np.degrees(sweep[-1]):.0f}° in steps of 25°"))
    rep.add(Figure("fig13_bode.png", "Fig. 13 reproduced for the elbow: magnitude and phase without filters, with the "
                   "low-pass only and with the scheduled filters; dashed lines mark the seed's resonances (20, 73.7, "
                   "271.7 Hz), bars the phase margins."))
    rep.add(DataLinks(["fig13_bode.csv", "fig13_margins.json"]))
    e_off, e_lp, e_on = res["without_filters"], res["low_pass_only"], res["with_filters"]
    rep.add(compare_direction(
        "the direct drive is prone to resonance, and the real-time filters eliminate it with a phase margin of about "
        "35° (Section V-B, Fig. 13).",
        bool(not e_off["stable"] and e_on["stable"] and over["scheduled filters"]["stable_everywhere"]),
        f"without filters the elbow's loop is unstable at θ2 = 47° (phase margin {e_off['phase_margin_deg']:.1f}° at "
        f"{e_off['crossover_Hz']:.0f} Hz, spectral radius {e_off['spectral_radius']:.4f}, oscillation at "
        f"{e_off['dominant_Hz']:.0f} Hz) and "
        + ("at every posture of the sweep" if over["without filters"]["unstable_everywhere"]
           else f"at some postures of the sweep (smallest spectral radius {over['without filters']['min_spectral_radius']:.4f})")
        + "; with the scheduled filters it is "
        + ("stable everywhere" if over["scheduled filters"]["stable_everywhere"] else "NOT stable everywhere")
        + f", {e_on['phase_margin_deg']:.1f}° at 47° (crossover {e_on['crossover_Hz']:.0f} Hz; shoulder "
        f"{shoulder.phase_margin_deg:.1f}°) and at worst {min(over['scheduled filters']['worst_phase_margin_deg']):.1f}° "
        "over the postures. The instability is the plant preset's by construction: its elbow motor side (1/40 of "
        "the axis inertia, a direct drive's ratio) and the inverter's one-tick delay are assumptions (docs/sim.md), "
        "chosen as a direct drive has them; what the section measures is that the filters cure it and by how much"))
    # Like with like: the seed's margin is at θ2 = 47°; the worst over the postures has no seed figure.
    rep.add(compare_value("Phase margin of the elbow with the filters at θ2 = 47° (the seed's posture)",
                          e_on["phase_margin_deg"], SEED["bode_phase_margin_deg"], "°", rel_tol=0.3))
    wpm = over["scheduled filters"]["worst_phase_margin_deg"]
    wax = int(np.argmin(wpm))
    rep.add(Paragraph(
        f"Over the postures (the seed gives no such figure), the scheduled filters' worst phase margin is "
        f"{wpm[wax]:.1f}°, on the {('shoulder', 'elbow')[wax]} (axis {wax}) at θ2 = "
        f"{over['scheduled filters']['worst_at_theta2_deg'][wax]:.0f}°; the other axis's worst is "
        f"{wpm[1 - wax]:.1f}° at θ2 = {over['scheduled filters']['worst_at_theta2_deg'][1 - wax]:.0f}°."))
    rep.add(compare_direction(
        "a second-order low-pass alone cuts bandwidth and phase margin and can make the system unstable (Section I).",
        bool(not e_lp["stable"]),
        f"the 2 kHz low-pass alone leaves the loop {'unstable' if not e_lp['stable'] else 'stable'} "
        f"(phase margin {e_lp['phase_margin_deg']:.1f}°, spectral radius {e_lp['spectral_radius']:.4f})"))
    pm_s, pm_f = min(over["scheduled filters"]["worst_phase_margin_deg"]), min(over["frozen at 47°"]["worst_phase_margin_deg"])
    fs_ = over["frozen at 47°"]["stable_everywhere"]
    if not fs_:
        verdict = "frozen filters leave the loop unstable at some posture: the schedule is needed"
    elif pm_s > pm_f + 1.0:
        verdict = "the schedule gains margin"
    elif pm_s < pm_f - 1.0:
        verdict = ("the frozen filters do better at the worst posture: the elbow mode moves little with θ2 in this "
                   "plant and the chosen Bi-Quads are wide, and the tuner minimizes peak sensitivity, not the worst "
                   "phase margin")
    else:
        verdict = "the schedule changes the worst margin by less than 1°: the elbow mode moves little with θ2 here"
    rep.add(compare_direction(
        "the filter parameters must follow the posture θ2 (Section V-B).",
        bool(pm_s > pm_f + 1.0 or not fs_),
        f"worst phase margin over the postures {pm_s:.1f}° scheduled against {pm_f:.1f}° with the filters frozen at "
        f"their 47° values; {verdict}"))
    hf = float(on.mag_db[on.f > 300.0].max()) if (on.f > 300.0).any() else float("nan")
    rep.add(compare_direction(
        "after filtering, the resonances lie below −20 dB and everything above 300 Hz below −10 dB.",
        bool(np.isfinite(hf) and hf < -10.0),
        f"the filtered elbow loop still crosses 0 dB at {max(e_on['crossings_Hz'], default=float('nan')):.0f} Hz "
        "(its highest crossing) on the motor-side plateau and "
        f"peaks at {hf:.1f} dB above 300 Hz: the tuner keeps the bandwidth the margins allow instead of pushing "
        "every resonance below −20 dB"))
    seed_f = SEED["bode_resonances_hz"]
    allp = [(p[0], p[1]) for v in peaks.values() for p in v]
    for fs in seed_f:
        near = [p for p in allp if abs(math.log10(p[0] / fs)) < math.log10(1.3)]
        if near:
            fp = min(near, key=lambda p: abs(math.log10(p[0] / fs)))[0]
            rep.add(compare_value(f"Resonance near {fs:g} Hz (either axis, unfiltered)", float(fp), fs, "Hz", rel_tol=0.1))
        else:
            rep.add(Note(f"Resonance near {fs:g} Hz: neither axis's unfiltered loop shows a peak within ±30 % of it.",
                         "differ"))
    tw = res["tune_filters_rerun"]["worst_phase_margin_deg"]
    modes = sorted(float(x) for x in getattr(off.raw, "mode_frequencies", []))
    mode_d = [min((100.0 * (m / fs - 1.0) for m in modes), key=abs) for fs in seed_f] if modes else []
    worst_mode = max((abs(d) for d in mode_d), default=float("nan"))
    peak_d = [min((100.0 * (p[0] / fs - 1.0) for p in allp), key=abs) for fs in seed_f] if allp else []
    mode_text = (f"its undamped modes at θ2 = 47° are {', '.join(f'{m:.1f}' for m in modes)} Hz, within "
                 f"{worst_mode:.1f} % of the seed's {', '.join(f'{x:g}' for x in seed_f)} Hz"
                 + (" (agreement by construction)" if worst_mode < 2.0 else "") if modes else
                 "this build does not report the plant's undamped modes")
    rep.add(Paragraph(
        "The plant preset is fitted so that its modes sit at the seed's frequencies at θ2 = 47° "
        f"(`PlantConfig.paper_default`, docs/sim.md): {mode_text}. The resonance peaks above are those of the "
        "loop responses, where the closed current loops and the other axis's closed loop move them away from the "
        "undamped modes: "
        + (", ".join(f"{d:+.0f} %" for d in peak_d) + " from the seed's frequencies, not by construction. " if peak_d
           else "none found. ")
        + "The stability, "
        f"the margins and the effect of the filters are what this section measures. Rerun here from the filter-less "
        f"servo, `tune_filters` gives worst phase margins {tw[0]:.1f}° / {tw[1]:.1f}° (shoulder / elbow) on its "
        "9-posture grid and "
        + ("the preset's schedules knot for knot." if same_as_preset else
           "schedules that DIFFER from the preset's (regenerate it with tools/gen_paper_filters).")))


# ----------------------------------------------------------------------------- section 5
def section_dff(ctx: Context, rep: Report) -> None:
    """Fig. 14: closed-loop position error and currents with the DFF off and on."""
    dd = ctx.dd
    rep.add(Heading("5. Dynamics feedforward off / on (Fig. 14)"))
    ctx.require("simulate", "ServoConfig.paper_default", "PlantConfig.paper_default")
    qA, qB, _ = _table2_task(ctx)
    tm = SEED["table2_tm"]
    seq = dd.TrajectorySequence()
    seq.add_move(dd.Trajectory(dd.scurve(qA, qB, tm, alpha=SEED["alpha"], beta=SEED["beta"])))
    seq.add_rest(SEED["square_rest"])
    traj = dd.Trajectory(seq)
    logs: dict[str, st.SimLog] = {}
    for key, on in (("off", False), ("on", True)):
        ctx.status(f"DFF {key}: closed-loop simulation")
        servo, plant = servo_plant(ctx, dff=on)
        logs[key] = st.run_simulation(dd, ctx.robot, traj, servo, plant)
        _check_faults(logs[key], f"the DFF-{key} run")
    ratio = logs["off"].mae_deg / logs["on"].mae_deg
    res = {key: {"mae_deg": lg.mae_deg.tolist(), "max_error_deg": lg.max_error_deg.tolist(),
                 "copper_loss_J": lg.copper_loss.tolist(), "peak_current_A": lg.peak_current.tolist()}
           for key, lg in logs.items()}
    res["mae_ratio_off_over_on"] = ratio.tolist()
    ctx.summary["dff"] = res
    write_json(ctx.path("fig14_dff.json"), res)
    on_, off_ = logs["on"], logs["off"]
    t = on_.t
    i_model = currents(ctx.robot, *sample(traj, len(t))[1:])
    cols = [t, np.interp(t, off_.t, off_.error[:, 0]), np.interp(t, off_.t, off_.error[:, 1]), on_.error[:, 0],
            on_.error[:, 1], np.interp(t, off_.t, off_.current[:, 0]), np.interp(t, off_.t, off_.current[:, 1]),
            on_.current[:, 0], on_.current[:, 1]]
    write_csv(ctx.path("fig14_dff.csv"), ["t_s", "err0_off_rad", "err1_off_rad", "err0_on_rad", "err1_on_rad",
                                          "i0_off_A", "i1_off_A", "i0_on_A", "i1_on_A"], cols)
    tt = np.linspace(0, float(traj.duration), len(i_model))
    grid = []
    for ax in (0, 1):
        grid.append([
            (f"axis {ax}: position error", "following error [deg]",
             [pl.Series(off_.t, np.degrees(off_.error[:, ax]), "DFF off", "off"),
              pl.Series(on_.t, np.degrees(on_.error[:, ax]), "DFF on", "on")]),
            (f"axis {ax}: current", "current [A]",
             [pl.Series(off_.t, off_.current[:, ax], "DFF off", "off", width=1.0),
              pl.Series(on_.t, on_.current[:, ax], "DFF on", "on", width=1.0),
              pl.Series(tt, i_model[:, ax], "model τ/Kt (eq. 25)", "ref", "--", 1.0)]),
        ])
    notes = [[f"MAE off {off_.mae_deg[ax]:.3g}°, on {on_.mae_deg[ax]:.3g}° (×{ratio[ax]:.1f})", ""] for ax in (0, 1)]
    pl.panels(ctx.path("fig14_dff.png"),
              f"Fig. 14: A → B (S-curve, tm = {tm:g} s, {SEED['square_rest']:g} s rest, "
              f"{float(on_.t[-1]) - float(traj.duration):.2g} s settle) in closed loop, DFF off vs on",
              grid, notes=notes)
    rep.add(Paragraph(
        f"The A → B move of Table 2 (S-curve, {tm:g} s, then a {SEED['square_rest']:g} s rest) run in closed loop by "
        f"`simulate` with the paper-default servo and plant, once with the dynamics feedforward (eq. 25) switched off "
        f"and once on; velocity feedforward stays on in both runs. The simulator adds a "
        f"{float(on_.t[-1]) - float(traj.duration):.2g} s settle, in which the reference holds B at rest, so the plot "
        f"runs to {float(on_.t[-1]):.2g} s; the MAE counts the {float(traj.duration):g} s of move and rest only."))
    rep.add(Table(["DFF", "MAE axis 0 [deg]", "MAE axis 1 [deg]", "max error axis 0 [deg]", "max error axis 1 [deg]",
                   "peak current axis 0 [A]", "peak current axis 1 [A]"],
                  [[k, fmt(lg.mae_deg[0]), fmt(lg.mae_deg[1]), fmt(lg.max_error_deg[0]), fmt(lg.max_error_deg[1]),
                    fmt(lg.peak_current[0]), fmt(lg.peak_current[1])] for k, lg in logs.items()],
                  "Closed-loop tracking with and without the DFF"))
    rep.add(Figure("fig14_dff.png", "Fig. 14 reproduced: following error (left) and current (right) of both axes."))
    rep.add(DataLinks(["fig14_dff.csv", "fig14_dff.json"]))
    rep.add(compare_direction("the DFF lowers the position error about ten times (Fig. 14).", bool(np.all(ratio > 1.0)),
                              f"the MAE falls by a factor {ratio[0]:.1f} on axis 0 and {ratio[1]:.1f} on axis 1"))
    rep.add(compare_value("Error reduction by the DFF (axis 0 MAE ratio)", float(ratio[0]), SEED["dff_error_ratio"],
                          "×", rel_tol=0.5))


# ----------------------------------------------------------------------------- section 6
def section_square(ctx: Context, rep: Report) -> None:
    """Figs. 16-20 and Table 6: the square task in closed loop, S-curve vs DCM, several tm."""
    dd, s = ctx.dd, ctx.settings
    rep.add(Heading("6. Square task in closed loop, S-curve vs DCM (Figs. 16–20, Table 6)"))
    ctx.require("simulate", "plan_sequence", "ServoConfig.paper_default", "PlantConfig.paper_default")
    servo, plant = servo_plant(ctx)
    runs: dict[tuple[str, float], st.SimLog] = {}
    planned: dict[tuple[str, float], np.ndarray] = {}
    corners = None
    for tm in s.tm_list:
        ctx.status(f"square task: planning 4 moves, tm = {tm:g} s")
        task = st.square_trajectories(dd, ctx.robot, tm, s.segments, rest=SEED["square_rest"],
                                      alpha=SEED["alpha"], beta=SEED["beta"])
        corners = task["corners"]
        planned[("S-curve", tm)] = np.asarray(task["plan"].scurve_loss_per_axis, float)
        planned[("DCM", tm)] = np.asarray(task["plan"].loss_per_axis, float)
        for meth, key in (("S-curve", "scurve"), ("DCM", "dcm")):
            ctx.status(f"square task: closed loop, {meth}, tm = {tm:g} s")
            lg = st.run_simulation(dd, ctx.robot, task[key], servo, plant)
            _check_faults(lg, f"the square task ({meth}, tm = {tm} s)")
            runs[(meth, tm)] = lg
            tag = f"{key}_tm{int(round(tm * 1000))}"
            write_csv(ctx.path(f"square_log_{tag}.csv"),
                      ["t_s", "q_ref0_rad", "q_ref1_rad", "q0_rad", "q1_rad", "v0_rad_s", "v1_rad_s", "i0_A", "i1_A"],
                      [lg.t, lg.q_ref[:, 0], lg.q_ref[:, 1], lg.q[:, 0], lg.q[:, 1], lg.v[:, 0], lg.v[:, 1],
                       lg.current[:, 0], lg.current[:, 1]])
    assert corners is not None
    # ---- tables
    rows6, rows_loss, summary = [], [], {}
    for tm in s.tm_list:
        sc, dc = runs[("S-curve", tm)], runs[("DCM", tm)]
        dec = [-pct_change(dc.mae_deg[k], sc.mae_deg[k]) for k in (0, 1)]
        loss_s, loss_d = float(sc.copper_loss.sum()), float(dc.copper_loss.sum())
        red = -pct_change(loss_d, loss_s)
        summary[f"{tm:g}"] = {"mae_scurve_deg": sc.mae_deg.tolist(), "mae_dcm_deg": dc.mae_deg.tolist(),
                              "mae_decrease_pct": dec, "loss_scurve_J": sc.copper_loss.tolist(),
                              "loss_dcm_J": dc.copper_loss.tolist(), "loss_reduction_pct": red,
                              "planned_loss_scurve_J": planned[("S-curve", tm)].tolist(),
                              "planned_loss_dcm_J": planned[("DCM", tm)].tolist(),
                              "peak_current_scurve_A": sc.peak_current.tolist(),
                              "peak_current_dcm_A": dc.peak_current.tolist()}
        for meth, lg in (("S-curve", sc), ("DCM", dc)):
            seed = SEED["table6"].get((meth, tm))
            for k in (0, 1):
                seed_dec = SEED["table6_decrease_pct"].get(tm, (None, None))[k] if meth == "DCM" else None
                rows6.append([f"{meth}", f"axis {k}", f"{tm * 1e3:.0f} ms", fmt(lg.mae_deg[k]),
                              fmt(seed[k]) if seed else "–", f"{dec[k]:.1f} %" if meth == "DCM" else "–",
                              f"{seed_dec:.1f} %" if seed_dec is not None else "–"])
        seed_red = SEED["fig20_loss_reduction_pct"].get(tm)
        rows_loss.append([f"{tm * 1e3:.0f} ms", fmt(loss_s), fmt(loss_d), f"{red:.1f} %",
                          f"{seed_red:.1f} %" if seed_red else "–", fmt(float(planned[("S-curve", tm)].sum())),
                          fmt(float(planned[("DCM", tm)].sum()))])
    ctx.summary["square"] = {"corners_m": corners.tolist(), "by_tm": summary}
    write_json(ctx.path("square_summary.json"), ctx.summary["square"])
    write_rows_csv(ctx.path("table6.csv"), ["method", "axis", "tm_s", "mae_deg", "seed_mae_deg"],
                   [[m, k, tm, runs[(m, tm)].mae_deg[k], (SEED["table6"].get((m, tm)) or (float("nan"),) * 2)[k]]
                    for tm in s.tm_list for m in ("S-curve", "DCM") for k in (0, 1)])
    write_rows_csv(ctx.path("fig20_losses.csv"),
                   ["tm_s", "loss_scurve_J", "loss_dcm_J", "reduction_pct", "planned_scurve_J", "planned_dcm_J"],
                   [[tm, runs[("S-curve", tm)].copper_loss.sum(), runs[("DCM", tm)].copper_loss.sum(),
                     summary[f"{tm:g}"]["loss_reduction_pct"], planned[("S-curve", tm)].sum(),
                     planned[("DCM", tm)].sum()] for tm in s.tm_list])
    # ---- figures 16-18 for two motion times (0.3 and 0.4 s when present)
    show = [tm for tm in s.tm_list if any(abs(tm - x) < 1e-9 for x in (0.3, 0.4))] or list(s.tm_list[:2])
    for fig, title, fn, ylabel in (
        ("fig16_currents", "Fig. 16: currents", lambda lg, k: lg.current[:, k], "current i{ax} [A]"),
        ("fig17_velocities", "Fig. 17: velocities", lambda lg, k: np.degrees(lg.v[:, k]), "velocity θ̇{ax} [deg/s]"),
        ("fig18_errors", "Fig. 18: position errors", lambda lg, k: np.degrees(lg.error[:, k]),
         "following error axis {ax0} [deg]"),
    ):
        grid, notes = [], []
        for tm in show:
            row, nrow = [], []
            for k in (0, 1):
                row.append((f"tm = {tm:g} s, axis {k}", ylabel.format(ax=k + 1, ax0=k),
                            [pl.Series(runs[(m, tm)].t, fn(runs[(m, tm)], k), m, "scurve" if m == "S-curve" else "dcm",
                                       width=1.1) for m in ("S-curve", "DCM")]))
                nrow.append(f"MAE S-curve {runs[('S-curve', tm)].mae_deg[k]:.3g}°, DCM {runs[('DCM', tm)].mae_deg[k]:.3g}°"
                            if fig == "fig18_errors" else "")
            grid.append(row)
            notes.append(nrow)
        pl.panels(ctx.path(f"{fig}.png"), f"{title} of the square task in closed loop, S-curve vs DCM", grid,
                  notes=notes)
    tm19 = 0.4 if any(abs(x - 0.4) < 1e-9 for x in s.tm_list) else s.tm_list[0]
    ser, jser = [], []
    for m in ("S-curve", "DCM"):
        lg = runs[(m, tm19)]
        xy = np.asarray(ctx.robot.forward_kinematics(lg.q_ref))
        col = "scurve" if m == "S-curve" else "dcm"
        ser.append(pl.Series(xy[:, 0], xy[:, 1], m, col))
        jser.append(pl.Series(lg.q_ref[:, 0], lg.q_ref[:, 1], m, col))
    pl.paths_xy(ctx.path("fig19_paths.png"), f"Fig. 19: square-task paths, tm = {tm19:g} s", ser,
                points={n: (float(x), float(y)) for n, (x, y) in zip("ABCD", corners)}, reach=reach_annulus(ctx.robot),
                joint_series=jser)
    seed20 = {"DCM": [None] * len(s.tm_list), "S-curve": [None] * len(s.tm_list)}
    pl.grouped_bars(ctx.path("fig20_losses.png"), "Fig. 20: copper loss of the square task (closed-loop currents)",
                    [f"tm = {tm:g} s" for tm in s.tm_list],
                    {"S-curve": [runs[("S-curve", tm)].copper_loss.sum() for tm in s.tm_list],
                     "DCM": [runs[("DCM", tm)].copper_loss.sum() for tm in s.tm_list]}, "copper loss [J]",
                    seed=seed20, colors={"S-curve": "scurve", "DCM": "dcm"},
                    group_notes=[f"−{summary[f'{tm:g}']['loss_reduction_pct']:.1f} %"
                                 + (f" (seed −{SEED['fig20_loss_reduction_pct'][tm]:.1f} %)"
                                    if tm in SEED["fig20_loss_reduction_pct"] else "") for tm in s.tm_list])
    pl.sweep(ctx.path("table6_mae.png"), "Table 6: mean absolute position error of the square task",
             [(f"axis {k}", f"MAE axis {k} [deg]",
               [(m, list(s.tm_list), [runs[(m, tm)].mae_deg[k] for tm in s.tm_list], "scurve" if m == "S-curve" else "dcm")
                for m in ("S-curve", "DCM")],
               [(f"seed {m}", [tm for tm in (0.3, 0.4) if (m, tm) in SEED["table6"]],
                 [SEED["table6"][(m, tm)][k] for tm in (0.3, 0.4) if (m, tm) in SEED["table6"]],
                 "scurve" if m == "S-curve" else "dcm") for m in ("S-curve", "DCM")])
              for k in (0, 1)], "motion time tm [s]")
    # ---- text
    rep.add(Paragraph(
        "The task of Fig. 15: four PTP moves around the square A → B → C → D → A (corners "
        + ", ".join(f"{n} = ({x:.3f}, {y:.3f}) m" for n, (x, y) in zip("ABCD", corners))
        + f"), each in tm, each followed by a {SEED['square_rest'] * 1e3:.0f} ms rest; S-curve moves (α = β = 0.2) "
        f"and DCM moves from `plan_sequence` ({s.segments} segments per move), each run in closed loop by `simulate` "
        "(paper-default servo with DFF and filters, compliant plant). Losses are eq. (29) applied to the simulated "
        "currents, as the seed applies it to the measured currents."))
    rep.add(Table(["method", "axis", "tm", "MAE [deg]", "seed MAE [deg]", "decrease vs S-curve", "seed decrease"],
                  rows6, "Table 6: mean absolute position error"))
    rep.add(Table(["tm", "S-curve loss [J]", "DCM loss [J]", "reduction", "seed reduction", "planned S-curve [J]",
                   "planned DCM [J]"], rows_loss, "Fig. 20: copper loss of the whole square task"))
    rep.add(Figure("fig20_losses.png", "Fig. 20 reproduced: copper loss from the simulated currents."))
    rep.add(Figure("table6_mae.png", "Table 6 reproduced: MAE per axis against tm; ◇ the seed's values."))
    rep.add(Figure("fig16_currents.png", "Fig. 16 reproduced: currents of both axes."))
    rep.add(Figure("fig17_velocities.png", "Fig. 17 reproduced: velocities of both axes."))
    rep.add(Figure("fig18_errors.png", "Fig. 18 reproduced: position errors of both axes."))
    rep.add(Figure("fig19_paths.png", f"Fig. 19 reproduced: reference paths, tm = {tm19:g} s."))
    rep.add(DataLinks(["table6.csv", "fig20_losses.csv", "square_summary.json"]
                      + [f"square_log_{k}_tm{int(round(tm * 1000))}.csv" for tm in s.tm_list for k in ("scurve", "dcm")]))
    reds = [summary[f"{tm:g}"]["loss_reduction_pct"] for tm in s.tm_list]
    rep.add(compare_direction("the DCM lowers the copper loss at every tm (Fig. 20).", all(r > 0 for r in reds),
                              "reductions of " + ", ".join(f"{r:.1f} % at {tm:g} s" for r, tm in zip(reds, s.tm_list))))
    if 0.3 in [round(x, 9) for x in s.tm_list]:
        rep.add(compare_value("Loss reduction by the DCM at tm = 0.3 s", summary["0.3"]["loss_reduction_pct"],
                              SEED["fig20_loss_reduction_pct"][0.3], "%"))
    mae_better = [bool(np.all(runs[("DCM", tm)].mae_deg < runs[("S-curve", tm)].mae_deg)) for tm in s.tm_list]
    rep.add(compare_direction("the DCM lowers the MAE of both axes (Table 6).", all(mae_better),
                              "; ".join(f"tm = {tm:g} s: axis 0 {summary[f'{tm:g}']['mae_decrease_pct'][0]:.1f} %, "
                                        f"axis 1 {summary[f'{tm:g}']['mae_decrease_pct'][1]:.1f} %" for tm in s.tm_list)))
    pairs = [(m, tm, k, float(runs[(m, tm)].mae_deg[k]), SEED["table6"][(m, tm)][k])
             for tm in s.tm_list for m in ("S-curve", "DCM") if (m, tm) in SEED["table6"] for k in (0, 1)]
    if pairs:
        ratios = [v / sv for *_, v, sv in pairs]
        within = sum(0.5 <= r <= 1.5 for r in ratios)
        rep.add(Note(
            "MAE beside Table 6: computed / seed = " + ", ".join(
                f"{m} axis {k} {tm * 1e3:.0f} ms {v:.3g}°/{sv:.3g}° (×{v / sv:.2f})" for m, tm, k, v, sv in pairs)
            + f"; {within} of {len(pairs)} within ±50 % of the seed's (measured on the real arm, whose servo "
            "tuning and mechanics the paper does not give).", "agree" if within == len(pairs) else "differ"))
    tms = sorted(s.tm_list)
    grows = all(runs[("S-curve", a)].mae_deg.sum() >= runs[("S-curve", b)].mae_deg.sum() for a, b in zip(tms, tms[1:]))
    rep.add(compare_direction("the position error grows as tm shortens.", grows,
                              "S-curve MAE (sum of axes) " + ", ".join(
                                  f"{runs[('S-curve', tm)].mae_deg.sum():.3g}° at {tm:g} s" for tm in tms)))
    ax1 = all(runs[(m, tm)].mae_deg[1] > runs[(m, tm)].mae_deg[0] for m in ("S-curve", "DCM") for tm in s.tm_list)
    rep.add(compare_direction("the error of axis 1 is consistently higher than that of axis 0.", ax1,
                              "axis 1 above axis 0 in " + str(sum(runs[(m, tm)].mae_deg[1] > runs[(m, tm)].mae_deg[0]
                                                                  for m in ("S-curve", "DCM") for tm in s.tm_list))
                              + f" of {2 * len(s.tm_list)} runs"))


SECTIONS: list[tuple[str, str, Callable[[Context, Report], None]]] = [
    ("coupling", "Coupling disturbance (Figs. 3–4)", section_coupling),
    ("table2_scurve", "Table 2, S-curve rows", section_table2_scurve),
    ("table2_dcm", "Table 2, DCM rows, Figs. 9–10", section_table2_dcm),
    ("bode", "Bode plot and filters (Fig. 13)", section_bode),
    ("dff", "Dynamics feedforward (Fig. 14)", section_dff),
    ("square", "Square task (Figs. 16–20, Table 6)", section_square),
]
SECTION_KEYS: tuple[str, ...] = tuple(k for k, _, _ in SECTIONS)
#: Sections that use another section's results (the DCM rows compare with the S-curve rows).
SECTION_NEEDS: dict[str, tuple[str, ...]] = {"table2_dcm": ("table2_scurve",)}


def with_needs(keys: Sequence[str]) -> tuple[str, ...]:
    """The sections ``keys`` and every section they need (:data:`SECTION_NEEDS`), in report order."""
    want: set[str] = set()
    todo = list(keys)
    while todo:
        k = todo.pop()
        if k not in want:
            want.add(k)
            todo.extend(SECTION_NEEDS.get(k, ()))
    return tuple(k for k in SECTION_KEYS if k in want)


def headline_rows(summary: dict[str, Any]) -> list[list[str]]:
    """The report's key figures beside the seed's, from whatever sections ran."""
    rows: list[list[str]] = []
    c = summary.get("coupling")
    if c:
        rows.append(["Coupling on axis 0, peak torque N = 1 vs N = 100 (Figs. 3–4)",
                     f"{c['peak_Nm']['1']:.3g} vs {c['peak_Nm']['100']:.3g} N·m", "falls with N (no numbers)"])
    t = summary.get("table2_scurve")
    if t:
        rows.append(["S-curve loss A → B, DDSCARA / reducer (Table 2)",
                     f"{t['DDSCARA']['total_J']:.3g} / {t['Reducer']['total_J']:.3g} J", "7.4 / 10.9 J"])
    d = summary.get("table2_dcm")
    if d:
        rows.append(["DCM saving A → B, DDSCARA / reducer (Table 2)",
                     f"{d['DDSCARA']['saving_pct']:.1f} / {d['Reducer']['saving_pct']:.1f} %", "47.3 / 34.9 %"])
    b = summary.get("bode")
    if b:
        w = min(b["over_postures"]["scheduled filters"]["worst_phase_margin_deg"])
        rows.append(["Elbow at θ2 = 47°: phase margin without / with the scheduled filters; worst over θ2 (Fig. 13)",
                     f"{b['without_filters']['phase_margin_deg']:.1f}° "
                     f"({'unstable' if not b['without_filters']['stable'] else 'stable'}) / "
                     f"{b['with_filters']['phase_margin_deg']:.1f}°; {w:.1f}°",
                     "resonance / about 35°"])
    f = summary.get("dff")
    if f:
        r = f["mae_ratio_off_over_on"]
        rows.append(["Position error reduction by the DFF, axis 0 / axis 1 (Fig. 14)", f"×{r[0]:.1f} / ×{r[1]:.1f}",
                     "about ×10"])
    q = summary.get("square", {}).get("by_tm", {})
    if "0.3" in q:
        rows.append(["Square task at tm = 0.3 s: loss reduction by the DCM (Fig. 20)",
                     f"{q['0.3']['loss_reduction_pct']:.1f} %", "50.3 %"])
        m = q["0.3"]["mae_decrease_pct"]
        rows.append(["Square task at tm = 0.3 s: MAE decrease axis 0 / axis 1 (Table 6)",
                     f"{m[0]:.1f} / {m[1]:.1f} %", "52.4 / 67.8 %"])
    return rows


@dataclass
class RunResult:
    """Outcome of :func:`run`."""

    report_md: Path
    report_html: Path
    summary: dict[str, Any]
    errors: list[tuple[str, str]]
    seconds: float

    @property
    def ok(self) -> bool:
        """True when every section ran."""
        return not self.errors


def run(
    robot: Any,
    out: Path,
    settings: Settings,
    *,
    robot_label: str = "the embedded default robot",
    robot_source: str = "",
    quiet: bool = False,
    dd: Any = None,
) -> RunResult:
    """Runs every selected section, writes the report, figures, data and ``summary.json`` into ``out``.

    A section that raises (missing API, solver failure, ...) is reported as an error block in the
    report and in the result; the other sections still run. ``settings.sections`` runs with the
    sections they need (:data:`SECTION_NEEDS`). Everything is written into a staging folder beside
    ``out`` that replaces ``out``'s contents only when the run is complete
    (:func:`ddscara.io.commit_staged_dir`): an interrupted run leaves ``out`` as it was.
    """
    if dd is None:
        import ddscara as dd  # noqa: PLC0415
    final = Path(out)
    out = staging_dir(final)
    try:
        res = _run_into(dd, robot, out, settings, robot_label, robot_source, quiet)
        commit_staged_dir(out, final)
    except BaseException:
        discard_staging_dir(out)
        raise
    return RunResult(final / res.report_md.name, final / res.report_html.name, res.summary, res.errors, res.seconds)


def _run_into(dd: Any, robot: Any, out: Path, settings: Settings, robot_label: str, robot_source: str,
              quiet: bool) -> RunResult:
    t0 = time.monotonic()
    ctx = Context(dd=dd, robot=robot, robot_label=robot_label, out=out, settings=settings)
    rep = Report("ddscara — reproduction of Liu et al. (IEEE Access 2024)")
    toml = robot.to_toml()
    digest = hashlib.sha256(toml.encode()).hexdigest()[:12]
    atomic_write_text(out / "robot_used.toml", toml)
    ctx.files.append("robot_used.toml")
    rep.add(Paragraph(
        f"Robot: {robot_label}{f' (`{robot_source}`)' if robot_source else ''}, parameters written to "
        f"[`robot_used.toml`](robot_used.toml) (sha256 {digest}…). ddscara {getattr(dd, '__version__', '?')}, "
        f"{'quick' if settings.quick else 'full'} setting: {settings.segments} collocation segments, "
        f"tm ∈ {{{', '.join(f'{x:g}' for x in settings.tm_list)}}} s, {settings.bode_points} Bode points. "
        "Every figure and table stands beside the seed's value where the paper gives one; the sentences marked "
        "*Agreement* / *Difference* are computed from the data of this run."))
    selected = [s for s in SECTIONS if settings.sections is None or s[0] in with_needs(settings.sections)]
    errors: list[tuple[str, str]] = []
    with Progress(len(selected), quiet=quiet) as prog:
        ctx.prog = prog
        for key, title, fn in selected:
            prog.label(title)
            n_before = len(rep.blocks)
            try:
                fn(ctx, rep)
            except Exception as e:  # noqa: BLE001 - every failure is reported, none is swallowed
                msg = f"{type(e).__name__}: {e}"
                if not isinstance(e, MissingApiError):
                    tb = traceback.extract_tb(e.__traceback__)
                    if tb:
                        msg += f" (at {Path(tb[-1].filename).name}:{tb[-1].lineno})"
                if not any(isinstance(b, Heading) for b in rep.blocks[n_before:]):
                    rep.add(Heading(title))
                rep.add(Error(title, msg))
                errors.append((key, msg))
            prog.step()
    seconds = time.monotonic() - t0
    rows = headline_rows(ctx.summary)
    if rows:
        rep.blocks[1:1] = [Table(["key figure", "this run", "seed"], rows, "Key figures (details in each section)")]
    if errors:
        rep.blocks.insert(1, Error("this run", f"{len(errors)} of {len(selected)} sections failed: "
                                   + "; ".join(k for k, _ in errors) + " (details in each section)."))
    summary = {"ok": not errors, "errors": {k: m for k, m in errors}, "sections": [k for k, _, _ in selected],
               "quick": settings.quick, "segments": settings.segments, "tm_list": list(settings.tm_list),
               "robot_sha256_12": digest, **ctx.summary}
    write_json(out / "summary.json", summary)
    md = atomic_write_text(out / "report.md", rep.to_markdown())
    html_path = atomic_write_text(out / "report.html", rep.to_html(base_dir=out))
    return RunResult(md, html_path, summary, errors, seconds)
