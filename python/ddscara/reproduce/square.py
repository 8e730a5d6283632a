"""Section 6, Figs. 16-20 and Table 6: the square task in closed loop for several motion times,
S-curve against the minimum-loss moves (servo + simulator + planner).

The moves compared are a list of :class:`SquareMethod` (:data:`METHODS`): a name, a file tag, a
colour and how the moves come from the planned task. To compare another DCM variant, append a
method; it gets its logs, Table 6 rows (decrease against the S-curve), Fig. 20 bars and curves in
Figs. 16-19, and its JSON entries (``mae_<tag>_deg``, ``mae_link_<tag>_deg``, ``loss_<tag>_J`` ...). The
first two, "S-curve" and "DCM", are the seed's comparison; "DCM smooth" plans the same moves with
``PlanOptions.zero_boundary_current`` and ``max_current_rate`` (issue 13): zero current at every move's start
and end and |di/dt| bounded by the S-curve's own peak inertial current rate at the same tm
(:func:`scurve_current_rate`), so the DCM's current no longer steps at the move boundaries.

Errors: ``mae_link_deg`` is the link side (q_ref − θL, the tool), ``mae_deg`` the encoder side (the servo's
following error against the reference its position loop tracks: with the paper-default elastic feedforward the
motor-side q_ref + deflection). The residual vibration is the peak link error in each 100 ms rest
(:func:`ddscara.vibration.residual_vibration_of_log`).
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Callable, Optional

import numpy as np

from .. import plotting as pl
from .. import simtools as st
from .. import vibration as vib
from ..io import write_csv, write_json, write_rows_csv
from ..report import DataLinks, Figure, Note, Paragraph, Report, Table
from .context import (Context, alpha_beta_text, check_faults, compare_direction, compare_value, fmt, pct_change,
                      reach_annulus, servo_plant)
from .seed import SEED

if TYPE_CHECKING:
    from .._ddscara import Trajectory


@dataclass(frozen=True)
class SquareMethod:
    """One way of moving around the square."""

    name: str  #: table and legend name ("S-curve", "DCM", ...)
    tag: str  #: file and JSON tag ("scurve", "dcm", ...)
    color: str  #: plot colour
    trajectory: Callable[[st.SquareTask], Trajectory]  #: the moves, from square_trajectories' result
    planned_loss: Callable[[st.SquareTask], np.ndarray]  #: the planner's loss per axis [J]


#: The methods compared; the first is the reference of every decrease. "DCM smooth" reads the plan that
#: :func:`compute` adds to the task (``task["dcm_smooth"]``, ``task["plan_smooth"]``).
METHODS: list[SquareMethod] = [
    SquareMethod("S-curve", "scurve", "scurve", lambda task: task["scurve"],
                 lambda task: np.asarray(task["plan"].scurve_loss_per_axis, float)),
    SquareMethod("DCM", "dcm", "dcm", lambda task: task["dcm"],
                 lambda task: np.asarray(task["plan"].loss_per_axis, float)),
    SquareMethod("DCM smooth", "dcm_smooth", "#6a9a2f", lambda task: task["dcm_smooth"],  # type: ignore[typeddict-item]
                 lambda task: np.asarray(task["plan_smooth"].loss_per_axis, float)),  # type: ignore[typeddict-item]
]


def scurve_current_rate(dd: Any, robot: Any, waypoints: np.ndarray, tm: float, dt: float = 1e-4) -> float:
    """The S-curve moves' own peak |di/dt| [A/s] at motion time tm, max over both axes and every move: the
    derivative (central differences, step dt [s]) of the inertial current (M(q) q̈ reflected through eq. 25,
    i.e. ``feedforward_current(q, v, a) − feedforward_current(q, v, 0)``), which the jerk phases of the
    S-curve set; the Coriolis and friction terms are left out (the Coulomb step at motion onset has no finite
    rate, and no limit on the planned current removes it, docs/planner-limits.md). The smooth DCM's
    ``max_current_rate``: the DCM may change its current as fast as the S-curve it is compared with, no faster."""
    peak = 0.0
    for a, b in zip(waypoints[:-1], waypoints[1:]):
        tr = dd.Trajectory(dd.scurve(a, b, tm, alpha=SEED["alpha"], beta=SEED["beta"]))
        t = np.arange(0.0, tm + 0.5 * dt, dt)
        q, v, acc = (np.asarray(x) for x in tr.sample(t))
        i_in = np.asarray(robot.feedforward_current(q, v, acc)) - np.asarray(robot.feedforward_current(q, v, 0 * acc))
        peak = max(peak, float(np.max(np.abs(np.gradient(i_in, dt, axis=0)))))
    return peak


@dataclass
class SquareResult:
    """The closed-loop logs of the square task per (method name, tm)."""

    tm_list: tuple[float, ...]
    segments: int
    methods: list[SquareMethod]
    corners: np.ndarray  #: A, B, C, D [m], (4, 2)
    runs: dict[tuple[str, float], st.SimLog]
    planned: dict[tuple[str, float], np.ndarray]  #: the planner's loss per axis [J]
    current_rate: dict[float, float]  #: the smooth DCM's max_current_rate per tm [A/s]
    vibration: dict[tuple[str, float], vib.RestVibration]  #: residual vibration per rest

    @property
    def reference(self) -> SquareMethod:
        return self.methods[0]

    def mae_decrease(self, name: str, tm: float) -> list[float]:
        """Encoder-side MAE decrease against the reference per axis [%]."""
        ref, lg = self.runs[(self.reference.name, tm)], self.runs[(name, tm)]
        return [-pct_change(lg.mae_deg[k], ref.mae_deg[k]) for k in (0, 1)]

    def mae_link_decrease(self, name: str, tm: float) -> list[float]:
        """Link-side MAE decrease against the reference per axis [%]."""
        ref, lg = self.runs[(self.reference.name, tm)], self.runs[(name, tm)]
        return [-pct_change(lg.mae_link_deg[k], ref.mae_link_deg[k]) for k in (0, 1)]

    def loss_reduction(self, name: str, tm: float) -> float:
        """Copper-loss reduction against the reference over the whole task [%]."""
        ref, lg = self.runs[(self.reference.name, tm)], self.runs[(name, tm)]
        return -pct_change(float(lg.copper_loss.sum()), float(ref.copper_loss.sum()))


def _log_csv(ctx: Context, name: str, lg: st.SimLog) -> None:
    write_csv(ctx.path(name),
              ["t_s", "q_ref0_rad", "q_ref1_rad", "q0_rad", "q1_rad", "v0_rad_s", "v1_rad_s", "i0_A", "i1_A",
               "pos_ref0_rad", "pos_ref1_rad", "q_link0_rad", "q_link1_rad"],
              [lg.t, lg.q_ref[:, 0], lg.q_ref[:, 1], lg.q[:, 0], lg.q[:, 1], lg.v[:, 0], lg.v[:, 1],
               lg.current[:, 0], lg.current[:, 1], lg.position_reference[:, 0], lg.position_reference[:, 1],
               lg.q_link[:, 0], lg.q_link[:, 1]])


def _log_name(tag: str, tm: float) -> str:
    return f"square_log_{tag}_tm{int(round(tm * 1000))}.csv"


def compute(ctx: Context) -> SquareResult:
    """Plans the task at each tm and runs every method in closed loop (the logs are written as they
    come: each is large and only its file is needed later)."""
    dd, s = ctx.dd, ctx.settings
    ctx.require("simulate", "plan_sequence", "ServoConfig.paper_default", "PlantConfig.paper_default")
    servo, plant = servo_plant(ctx)
    runs: dict[tuple[str, float], st.SimLog] = {}
    planned: dict[tuple[str, float], np.ndarray] = {}
    corners = None
    rates: dict[float, float] = {}
    vibs: dict[tuple[str, float], vib.RestVibration] = {}
    for tm in s.tm_list:
        ctx.status(f"square task: planning 4 moves, tm = {tm:g} s")
        task: Any = st.square_trajectories(dd, ctx.robot, tm, s.segments, rest=SEED["square_rest"],
                                           alpha=SEED["alpha"], beta=SEED["beta"])
        corners = task["corners"]
        if any(m.tag == "dcm_smooth" for m in METHODS):
            ctx.status(f"square task: planning 4 smooth DCM moves, tm = {tm:g} s")
            rates[tm] = scurve_current_rate(dd, ctx.robot, np.asarray(task["waypoints"]), tm)
            opts = dd.PlanOptions()
            opts.zero_boundary_current = True
            opts.max_current_rate = rates[tm]
            sp = dd.plan_sequence(ctx.robot, [tuple(r) for r in task["waypoints"]], tm, rest=SEED["square_rest"],
                                  segments=s.segments, options=opts, alpha=SEED["alpha"], beta=SEED["beta"])
            if not sp.ok:
                raise RuntimeError(f"planning the smooth DCM square task failed at tm = {tm} s: statuses "
                                   f"{[str(x) for x in sp.move_statuses]}")
            task["plan_smooth"], task["dcm_smooth"] = sp, st.as_trajectory(dd, sp.trajectory)
        for m in METHODS:
            planned[(m.name, tm)] = m.planned_loss(task)
        for m in METHODS:
            ctx.status(f"square task: closed loop, {m.name}, tm = {tm:g} s")
            lg = st.run_simulation(dd, ctx.robot, m.trajectory(task), servo, plant)
            check_faults(lg, f"the square task ({m.name}, tm = {tm} s)")
            runs[(m.name, tm)] = lg
            vibs[(m.name, tm)] = vib.residual_vibration_of_log(lg.raw, window=SEED["square_rest"])
            _log_csv(ctx, _log_name(m.tag, tm), lg)
    assert corners is not None
    return SquareResult(tuple(s.tm_list), s.segments, list(METHODS), np.asarray(corners), runs, planned, rates, vibs)


def heading() -> str:
    """The section's heading in the report."""
    return "6. Square task in closed loop, S-curve vs DCM vs smooth DCM (Figs. 16–20, Table 6)"


def _summary(res: SquareResult) -> dict[str, dict[str, Any]]:
    """square_summary.json's ``by_tm``: per tm the MAE, losses and peaks of every method."""
    out: dict[str, dict[str, Any]] = {}
    for tm in res.tm_list:
        e: dict[str, Any] = {f"mae_{m.tag}_deg": res.runs[(m.name, tm)].mae_deg.tolist() for m in res.methods}
        e.update({f"mae_link_{m.tag}_deg": res.runs[(m.name, tm)].mae_link_deg.tolist() for m in res.methods})
        for m in res.methods[1:]:
            sfx = "" if m.name == "DCM" else f"_{m.tag}"
            e[f"mae_decrease{sfx}_pct"] = res.mae_decrease(m.name, tm)
            e[f"mae_link_decrease{sfx}_pct"] = res.mae_link_decrease(m.name, tm)
        e.update({f"residual_vibration_{m.tag}_deg": res.vibration[(m.name, tm)].peak_link_error_deg.tolist()
                  for m in res.methods if (m.name, tm) in res.vibration})
        if tm in res.current_rate:
            e["dcm_smooth_max_current_rate_A_s"] = res.current_rate[tm]
        e.update({f"loss_{m.tag}_J": res.runs[(m.name, tm)].copper_loss.tolist() for m in res.methods})
        for m in res.methods[1:]:
            sfx = "" if m.name == "DCM" else f"_{m.tag}"
            e[f"loss_reduction{sfx}_pct"] = res.loss_reduction(m.name, tm)
        e.update({f"planned_loss_{m.tag}_J": res.planned[(m.name, tm)].tolist() for m in res.methods})
        e.update({f"peak_current_{m.tag}_A": res.runs[(m.name, tm)].peak_current.tolist() for m in res.methods})
        out[f"{tm:g}"] = e
    return out


def render(res: SquareResult, ctx: Context, rep: Report) -> None:
    """Table 6, Fig. 20 and their files, Figs. 16-19, the comparisons with the seed."""
    tm_list, runs, corners = res.tm_list, res.runs, res.corners
    names = [m.name for m in res.methods]
    seed6, seed6_dec, seed20 = SEED["table6"], SEED["table6_decrease_pct"], SEED["fig20_loss_reduction_pct"]
    summary = _summary(res)
    rows6, rows_loss = [], []
    for tm in tm_list:
        for m in res.methods:
            lg, seed = runs[(m.name, tm)], seed6.get((m.name, tm))
            dec = res.mae_decrease(m.name, tm) if m is not res.reference else None
            ldec = res.mae_link_decrease(m.name, tm) if m is not res.reference else None
            for k in (0, 1):
                seed_dec = seed6_dec.get(tm, (None, None))[k] if m.name == "DCM" else None
                rows6.append([f"{m.name}", f"axis {k}", f"{tm * 1e3:.0f} ms", fmt(lg.mae_link_deg[k]),
                              f"{ldec[k]:.1f} %" if ldec is not None else "–", fmt(lg.mae_deg[k]),
                              f"{dec[k]:.1f} %" if dec is not None else "–",
                              fmt(seed[k]) if seed else "–", f"{seed_dec:.1f} %" if seed_dec is not None else "–"])
        seed_red = seed20.get(tm)
        for m in res.methods[1:]:
            rows_loss.append([f"{tm * 1e3:.0f} ms"] + ([] if len(res.methods) == 2 else [m.name])
                             + [fmt(float(runs[(res.reference.name, tm)].copper_loss.sum())),
                                fmt(float(runs[(m.name, tm)].copper_loss.sum())),
                                f"{res.loss_reduction(m.name, tm):.1f} %",
                                f"{seed_red:.1f} %" if seed_red and m.name == "DCM" else "–",
                                fmt(float(res.planned[(res.reference.name, tm)].sum())),
                                fmt(float(res.planned[(m.name, tm)].sum()))])
    ctx.summary["square"] = {"corners_m": corners.tolist(), "by_tm": summary}
    write_json(ctx.path("square_summary.json"), ctx.summary["square"])
    write_rows_csv(ctx.path("table6.csv"), ["method", "axis", "tm_s", "mae_deg", "seed_mae_deg", "mae_link_deg"],
                   [[n, k, tm, runs[(n, tm)].mae_deg[k], (seed6.get((n, tm)) or (float("nan"),) * 2)[k],
                     runs[(n, tm)].mae_link_deg[k]]
                    for tm in tm_list for n in names for k in (0, 1)])
    vib_rows = [[m.name, f"{tm * 1e3:.0f} ms"]
                + [fmt(float(v)) for k in (0, 1) for v in (res.vibration[(m.name, tm)].peak_link_error_deg[:, k].max(),
                                                            res.vibration[(m.name, tm)].peak_link_error_deg[:, k].mean())]
                for tm in tm_list for m in res.methods if (m.name, tm) in res.vibration]
    write_rows_csv(ctx.path("residual_vibration.csv"),
                   ["method", "tm_s", "rest", "peak_link_error0_deg", "peak_link_error1_deg"],
                   [[m.name, tm, r, *res.vibration[(m.name, tm)].peak_link_error_deg[r].tolist()]
                    for tm in tm_list for m in res.methods if (m.name, tm) in res.vibration
                    for r in range(len(res.vibration[(m.name, tm)].intervals))])
    ref = res.reference.name
    write_rows_csv(ctx.path("fig20_losses.csv"),
                   ["tm_s", "loss_scurve_J"] + [f"loss_{m.tag}_J" for m in res.methods[1:]]
                   + [f"reduction{'' if m.name == 'DCM' else '_' + m.tag}_pct" for m in res.methods[1:]]
                   + [f"planned_{m.tag}_J" for m in res.methods],
                   [[tm, runs[(ref, tm)].copper_loss.sum()] + [runs[(m.name, tm)].copper_loss.sum() for m in res.methods[1:]]
                    + [res.loss_reduction(m.name, tm) for m in res.methods[1:]]
                    + [res.planned[(m.name, tm)].sum() for m in res.methods] for tm in tm_list])
    _figures(res, ctx, summary)
    tm19 = _fig19_tm(tm_list)
    rep.add(Paragraph(
        "The task of Fig. 15: four PTP moves around the square A → B → C → D → A (corners "
        + ", ".join(f"{n} = ({x:.3f}, {y:.3f}) m" for n, (x, y) in zip("ABCD", corners))
        + f"), each in tm, each followed by a {SEED['square_rest'] * 1e3:.0f} ms rest; S-curve moves "
        f"({alpha_beta_text()}) "
        f"and DCM moves from `plan_sequence` ({res.segments} segments per move), each run in closed loop by `simulate` "
        "(paper-default servo with DFF and filters, compliant plant). Losses are eq. (29) applied to the simulated "
        "currents, as the seed applies it to the measured currents."))
    if res.current_rate:
        rep.add(Paragraph(
            "DCM smooth: the same moves planned with `PlanOptions.zero_boundary_current = True` (zero current at the "
            "start and end of every move) and `max_current_rate` = the S-curve's own peak inertial |di/dt| at the same "
            "tm (" + ", ".join(f"{r:.0f} A/s at {tm:g} s" for tm, r in res.current_rate.items())
            + "): the DCM may change its current as fast as the S-curve it is compared with. Zero boundary currents "
            "alone would only move the current step inside the first segment (docs/planner-limits.md)."))
    rep.add(Paragraph(
        "MAE on two sides: **link** (`mae_link_deg`, q_ref − θL, where the tool is) and **encoder** (`mae_deg`, the "
        "servo's following error against the reference its position loop tracks: with the paper-default elastic "
        "feedforward the motor-side q_ref + deflection). The seed measured its encoders; its Table 6 values stand "
        "beside the encoder column."))
    rep.add(Table(["method", "axis", "tm", "MAE link [deg]", "link decrease vs S-curve", "MAE encoder [deg]",
                   "encoder decrease vs S-curve", "seed MAE [deg]", "seed decrease"],
                  rows6, "Table 6: mean absolute position error"))
    rep.add(Table(["tm"] + ([] if len(res.methods) == 2 else ["method"])
                  + ["S-curve loss [J]", "DCM loss [J]" if len(res.methods) == 2 else "method loss [J]", "reduction",
                     "seed reduction", "planned S-curve [J]",
                     "planned DCM [J]" if len(res.methods) == 2 else "planned method [J]"],
                  rows_loss, "Fig. 20: copper loss of the whole square task"))
    rep.add(Figure("fig20_losses.png", "Fig. 20 reproduced: copper loss from the simulated currents."))
    if vib_rows:
        rep.add(Table(["method", "tm", "axis 0: max over rests [deg]", "axis 0: mean over rests [deg]",
                       "axis 1: max over rests [deg]", "axis 1: mean over rests [deg]"], vib_rows,
                      f"Residual vibration: peak link error |q_ref − θL| in each {SEED['square_rest'] * 1e3:.0f} ms rest"))
    rep.add(Figure("table6_mae.png", "Table 6 reproduced: MAE per axis against tm; ◇ the seed's values."))
    rep.add(Figure("fig16_currents.png", "Fig. 16 reproduced: currents of both axes."))
    rep.add(Figure("fig17_velocities.png", "Fig. 17 reproduced: velocities of both axes."))
    rep.add(Figure("fig18_errors.png", "Fig. 18 reproduced: link errors (left) and encoder following errors (right) "
                   "of both axes."))
    rep.add(Figure("fig19_paths.png", f"Fig. 19 reproduced: reference paths, tm = {tm19:g} s."))
    rep.add(DataLinks(["table6.csv", "fig20_losses.csv", "residual_vibration.csv", "square_summary.json"]
                      + [_log_name(m.tag, tm) for tm in tm_list for m in res.methods]))
    _compare(res, summary, rep)


def _fig19_tm(tm_list: tuple[float, ...]) -> float:
    """The motion time of Fig. 19: the seed's when it ran, else the first."""
    return SEED["fig19_tm"] if any(abs(x - SEED["fig19_tm"]) < 1e-9 for x in tm_list) else tm_list[0]


def _figures(res: SquareResult, ctx: Context, summary: dict[str, dict[str, Any]]) -> None:
    """Figs. 16-18 (at the seed's motion times when they ran), Fig. 19, Fig. 20 and the Table 6 plot."""
    tm_list, runs, corners, methods = res.tm_list, res.runs, res.corners, res.methods
    fig_tm = SEED["square_figure_tm"]
    show = [tm for tm in tm_list if any(abs(tm - x) < 1e-9 for x in fig_tm)] or list(tm_list[:2])
    vs = " vs ".join(m.name for m in methods)
    Panel = tuple[str, Callable[[st.SimLog, int], np.ndarray], str, Optional[Callable[[st.SimLog, int], float]]]
    figs: list[tuple[str, str, list[Panel]]] = [
        ("fig16_currents", "Fig. 16: currents",
         [("", lambda lg, k: lg.current[:, k], "current i{ax} [A]", None)]),
        ("fig17_velocities", "Fig. 17: velocities",
         [("", lambda lg, k: np.degrees(lg.v[:, k]), "velocity θ̇{ax} [deg/s]", None)]),
        ("fig18_errors", "Fig. 18: position errors",
         [("link error q_ref − θL, ", lambda lg, k: np.degrees(lg.link_error[:, k]), "link error [deg]",
           lambda lg, k: float(lg.mae_link_deg[k])),
          ("encoder error (vs position reference), ", lambda lg, k: np.degrees(lg.error[:, k]), "encoder error [deg]",
           lambda lg, k: float(lg.mae_deg[k]))]),
    ]
    for fig, title, kinds in figs:
        grid, notes = [], []
        for tm in show:
            for side, fn, ylabel, mae in kinds:  # one row per tm (and per error side), one column per axis
                row, nrow = [], []
                for k in (0, 1):
                    row.append((f"tm = {tm:g} s, {side}axis {k}", ylabel.format(ax=k + 1, ax0=k),
                                [pl.Series(runs[(m.name, tm)].t, fn(runs[(m.name, tm)], k), m.name, m.color, width=1.1)
                                 for m in methods]))
                    nrow.append("MAE " + ", ".join(f"{m.name} {mae(runs[(m.name, tm)], k):.3g}°" for m in methods)
                                if mae is not None else "")
                grid.append(row)
                notes.append(nrow)
        pl.panels(ctx.path(f"{fig}.png"), f"{title} of the square task in closed loop, {vs}", grid,
                  notes=notes, width=13.0)
    tm19 = _fig19_tm(tm_list)
    ser, jser = [], []
    for m in methods:
        lg = runs[(m.name, tm19)]
        xy = np.asarray(ctx.robot.forward_kinematics(lg.q_ref))
        ser.append(pl.Series(xy[:, 0], xy[:, 1], m.name, m.color))
        jser.append(pl.Series(lg.q_ref[:, 0], lg.q_ref[:, 1], m.name, m.color))
    pl.paths_xy(ctx.path("fig19_paths.png"), f"Fig. 19: square-task paths, tm = {tm19:g} s", ser,
                points={n: (float(x), float(y)) for n, (x, y) in zip("ABCD", corners)}, reach=reach_annulus(ctx.robot),
                joint_series=jser)
    seed20 = SEED["fig20_loss_reduction_pct"]
    pl.grouped_bars(ctx.path("fig20_losses.png"), "Fig. 20: copper loss of the square task (closed-loop currents)",
                    [f"tm = {tm:g} s" for tm in tm_list],
                    {m.name: [runs[(m.name, tm)].copper_loss.sum() for tm in tm_list] for m in methods},
                    "copper loss [J]",
                    seed={m.name: [None] * len(tm_list) for m in reversed(methods)},
                    colors={m.name: m.color for m in methods},
                    group_notes=[" ".join(f"−{res.loss_reduction(m.name, tm):.1f} %" for m in methods[1:])
                                 + (f" (seed −{seed20[tm]:.1f} %)" if tm in seed20 else "") for tm in tm_list])
    seed6 = SEED["table6"]
    seed_tms = sorted({tm for (_, tm) in seed6})
    pl.sweep(ctx.path("table6_mae.png"), "Table 6: mean absolute position error of the square task",
             [(f"axis {k}", f"MAE axis {k} [deg]",
               [(m.name, list(tm_list), [runs[(m.name, tm)].mae_deg[k] for tm in tm_list], m.color) for m in methods],
               [(f"seed {m.name}", [tm for tm in seed_tms if (m.name, tm) in seed6],
                 [seed6[(m.name, tm)][k] for tm in seed_tms if (m.name, tm) in seed6], m.color)
                for m in methods if any((m.name, tm) in seed6 for tm in seed_tms)])
              for k in (0, 1)], "motion time tm [s]")


def _compare(res: SquareResult, summary: dict[str, dict[str, Any]], rep: Report) -> None:
    """The sentences placing section 6's figures beside the seed's claims (the DCM against the S-curve)."""
    tm_list, runs = res.tm_list, res.runs
    seed6, seed20 = SEED["table6"], SEED["fig20_loss_reduction_pct"]
    reds = [summary[f"{tm:g}"]["loss_reduction_pct"] for tm in tm_list]
    rep.add(compare_direction("the DCM lowers the copper loss at every tm (Fig. 20).", all(r > 0 for r in reds),
                              "reductions of " + ", ".join(f"{r:.1f} % at {tm:g} s" for r, tm in zip(reds, tm_list))))
    for tm_seed, red_seed in seed20.items():
        if tm_seed in [round(x, 9) for x in tm_list]:
            rep.add(compare_value(f"Loss reduction by the DCM at tm = {tm_seed:g} s",
                                  summary[f"{tm_seed:g}"]["loss_reduction_pct"], red_seed, "%"))
    mae_better = [bool(np.all(runs[("DCM", tm)].mae_deg < runs[("S-curve", tm)].mae_deg)) for tm in tm_list]
    rep.add(compare_direction("the DCM lowers the MAE of both axes (Table 6).", all(mae_better),
                              "; ".join(f"tm = {tm:g} s: axis 0 {summary[f'{tm:g}']['mae_decrease_pct'][0]:.1f} %, "
                                        f"axis 1 {summary[f'{tm:g}']['mae_decrease_pct'][1]:.1f} %" for tm in tm_list)))
    pairs = [(m, tm, k, float(runs[(m, tm)].mae_deg[k]), seed6[(m, tm)][k])
             for tm in tm_list for m in ("S-curve", "DCM") if (m, tm) in seed6 for k in (0, 1)]
    if pairs:
        ratios = [v / sv for *_, v, sv in pairs]
        within = sum(0.5 <= r <= 1.5 for r in ratios)
        rep.add(Note(
            "MAE beside Table 6: computed / seed = " + ", ".join(
                f"{m} axis {k} {tm * 1e3:.0f} ms {v:.3g}°/{sv:.3g}° (×{v / sv:.2f})" for m, tm, k, v, sv in pairs)
            + f"; {within} of {len(pairs)} within ±50 % of the seed's (measured on the real arm, whose servo "
            "tuning and mechanics the paper does not give).", "agree" if within == len(pairs) else "differ"))
    if any(m.name == "DCM smooth" for m in res.methods):
        per_tm = []
        for tm in tm_list:
            sc, sm = runs[("S-curve", tm)], runs[("DCM smooth", tm)]
            link_ok = bool(np.all(sm.mae_link_deg <= sc.mae_link_deg))
            enc_ok = bool(np.all(sm.mae_deg <= sc.mae_deg))
            per_tm.append((tm, link_ok, enc_ok))
        ok = all(a and b for _, a, b in per_tm)
        rep.add(Note(
            "Issue-13 target: the smooth DCM's MAE ≤ the S-curve's on both axes, link and encoder side, at every tm — "
            + "; ".join(f"tm = {tm:g} s: link {'≤' if a else '>'} (decrease "
                        + " / ".join(f"{d:.1f} %" for d in res.mae_link_decrease("DCM smooth", tm))
                        + f"), encoder {'≤' if b else '>'} (decrease "
                        + " / ".join(f"{d:.1f} %" for d in res.mae_decrease("DCM smooth", tm)) + ")"
                        for tm, a, b in per_tm)
            + (": **reached**" if ok else ": **not reached**") + ". Copper-loss saving kept over the S-curve: "
            + ", ".join(f"{res.loss_reduction('DCM smooth', tm):.1f} % at {tm:g} s (seed DCM "
                        f"{res.loss_reduction('DCM', tm):.1f} %)" for tm in tm_list) + ".",
            "agree" if ok else "differ"))
    tms = sorted(tm_list)
    grows = all(runs[("S-curve", a)].mae_deg.sum() >= runs[("S-curve", b)].mae_deg.sum() for a, b in zip(tms, tms[1:]))
    rep.add(compare_direction("the position error grows as tm shortens.", grows,
                              "S-curve MAE (sum of axes) " + ", ".join(
                                  f"{runs[('S-curve', tm)].mae_deg.sum():.3g}° at {tm:g} s" for tm in tms)))
    cases = [(m, tm) for m in ("S-curve", "DCM") for tm in tm_list]
    ax1 = all(runs[c].mae_deg[1] > runs[c].mae_deg[0] for c in cases)
    rep.add(compare_direction("the error of axis 1 is consistently higher than that of axis 0.", ax1,
                              "axis 1 above axis 0 in " + str(sum(runs[c].mae_deg[1] > runs[c].mae_deg[0] for c in cases))
                              + f" of {len(cases)} runs"))
