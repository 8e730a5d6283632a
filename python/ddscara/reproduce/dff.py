"""Section 5, Fig. 14: the A -> B move in closed loop with the dynamics feedforward off and on
(servo + simulator).

The runs are a list of :class:`DffVariant` (:data:`VARIANTS`): a name and how it sets up the
paper-default servo and plant. To compare another feedforward (an elastic one, say), append a
variant; it gets its own log, row, curves and JSON entry, and its MAE ratio against "off"
(``mae_ratio_off_over_<key>``). The first two, "off" and "on", are the seed's comparison.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Callable

import numpy as np

from .. import plotting as pl
from .. import simtools as st
from ..io import write_csv, write_json
from ..report import DataLinks, Figure, Paragraph, Report, Table
from .context import Context, check_faults, compare_direction, compare_value, currents, fmt, sample, servo_plant, \
    table2_task
from .seed import SEED

if TYPE_CHECKING:
    from .._ddscara import PlantConfig, ServoConfig, Trajectory


@dataclass(frozen=True)
class DffVariant:
    """One closed-loop run of the Fig. 14 move."""

    key: str  #: short name: JSON keys, CSV columns, table rows ("off", "on", ...)
    label: str  #: legend text
    color: str  #: plot colour (a key of :mod:`ddscara.plotting`'s palette or a colour)
    #: (ctx) -> the servo and plant of this run
    configure: Callable[[Context], tuple[ServoConfig, PlantConfig]]


def _paper(dff: bool) -> Callable[[Context], tuple[ServoConfig, PlantConfig]]:
    return lambda ctx: servo_plant(ctx, dff=dff)


#: The runs of the section; "off" is the reference of every ratio.
VARIANTS: list[DffVariant] = [
    DffVariant("off", "DFF off", "off", _paper(False)),
    DffVariant("on", "DFF on", "on", _paper(True)),
]


@dataclass
class DffResult:
    """The closed-loop logs of the Fig. 14 move per variant."""

    tm: float  #: motion time of the move [s]
    trajectory: Trajectory  #: the move and its rest
    variants: list[DffVariant]
    logs: dict[str, st.SimLog]  #: by variant key

    def ratio(self, key: str) -> np.ndarray:
        """MAE(off) / MAE(variant) per axis."""
        return self.logs["off"].mae_deg / self.logs[key].mae_deg


def compute(ctx: Context) -> DffResult:
    """Runs every variant of :data:`VARIANTS` on the A -> B S-curve followed by the seed's rest."""
    dd = ctx.dd
    ctx.require("simulate", "ServoConfig.paper_default", "PlantConfig.paper_default")
    qA, qB, _ = table2_task(ctx)
    tm = SEED["table2_tm"]
    seq = dd.TrajectorySequence()
    seq.add_move(dd.Trajectory(dd.scurve(qA, qB, tm, alpha=SEED["alpha"], beta=SEED["beta"])))
    seq.add_rest(SEED["square_rest"])
    traj = dd.Trajectory(seq)
    logs: dict[str, st.SimLog] = {}
    for var in VARIANTS:
        ctx.status(f"DFF {var.key}: closed-loop simulation")
        servo, plant = var.configure(ctx)
        logs[var.key] = st.run_simulation(dd, ctx.robot, traj, servo, plant)
        check_faults(logs[var.key], f"the DFF-{var.key} run")
    return DffResult(tm, traj, list(VARIANTS), logs)


def heading() -> str:
    """The section's heading in the report."""
    return "5. Dynamics feedforward off / on (Fig. 14)"


def render(res: DffResult, ctx: Context, rep: Report) -> None:
    """fig14_dff.json/.csv, the Fig. 14 plot, the table and the comparisons."""
    logs, traj, tm = res.logs, res.trajectory, res.tm
    others = [v for v in res.variants if v.key != "off"]
    ratio = res.ratio("on")
    summ: dict[str, object] = {key: {"mae_deg": lg.mae_deg.tolist(), "max_error_deg": lg.max_error_deg.tolist(),
                                     "copper_loss_J": lg.copper_loss.tolist(), "peak_current_A": lg.peak_current.tolist()}
                               for key, lg in logs.items()}
    for v in others:
        summ[f"mae_ratio_off_over_{v.key}"] = res.ratio(v.key).tolist()
    ctx.summary["dff"] = summ
    write_json(ctx.path("fig14_dff.json"), summ)
    on_, off_ = logs["on"], logs["off"]
    t = on_.t
    i_model = currents(ctx.robot, *sample(traj, len(t))[1:])
    head, cols = ["t_s"], [t]
    for v in res.variants:  # the errors, then the currents, of every run on the "on" run's time base
        lg = logs[v.key]
        head += [f"err0_{v.key}_rad", f"err1_{v.key}_rad"]
        cols += [np.interp(t, lg.t, lg.error[:, 0]), np.interp(t, lg.t, lg.error[:, 1])]
    for v in res.variants:
        lg = logs[v.key]
        head += [f"i0_{v.key}_A", f"i1_{v.key}_A"]
        cols += [np.interp(t, lg.t, lg.current[:, 0]), np.interp(t, lg.t, lg.current[:, 1])]
    write_csv(ctx.path("fig14_dff.csv"), head, cols)
    tt = np.linspace(0, float(traj.duration), len(i_model))
    grid = []
    for ax in (0, 1):
        grid.append([
            (f"axis {ax}: position error", "following error [deg]",
             [pl.Series(logs[v.key].t, np.degrees(logs[v.key].error[:, ax]), v.label, v.color) for v in res.variants]),
            (f"axis {ax}: current", "current [A]",
             [pl.Series(logs[v.key].t, logs[v.key].current[:, ax], v.label, v.color, width=1.0) for v in res.variants]
             + [pl.Series(tt, i_model[:, ax], "model τ/Kt (eq. 25)", "ref", "--", 1.0)]),
        ])
    notes = [["MAE off " + ", ".join([f"{off_.mae_deg[ax]:.3g}°"] + [
        f"{v.key} {logs[v.key].mae_deg[ax]:.3g}° (×{res.ratio(v.key)[ax]:.1f})" for v in others]), ""] for ax in (0, 1)]
    settle = float(on_.t[-1]) - float(traj.duration)
    pl.panels(ctx.path("fig14_dff.png"),
              f"Fig. 14: A → B (S-curve, tm = {tm:g} s, {SEED['square_rest']:g} s rest, "
              f"{settle:.2g} s settle) in closed loop, DFF off vs on",
              grid, notes=notes)
    rep.add(Paragraph(
        f"The A → B move of Table 2 (S-curve, {tm:g} s, then a {SEED['square_rest']:g} s rest) run in closed loop by "
        f"`simulate` with the paper-default servo and plant, once with the dynamics feedforward (eq. 25) switched off "
        f"and once on; velocity feedforward stays on in both runs. The simulator adds a "
        f"{settle:.2g} s settle, in which the reference holds B at rest, so the plot "
        f"runs to {float(on_.t[-1]):.2g} s; the MAE counts the {float(traj.duration):g} s of move and rest only."))
    rep.add(Table(["DFF", "MAE axis 0 [deg]", "MAE axis 1 [deg]", "max error axis 0 [deg]", "max error axis 1 [deg]",
                   "peak current axis 0 [A]", "peak current axis 1 [A]"],
                  [[k, fmt(lg.mae_deg[0]), fmt(lg.mae_deg[1]), fmt(lg.max_error_deg[0]), fmt(lg.max_error_deg[1]),
                    fmt(lg.peak_current[0]), fmt(lg.peak_current[1])] for k, lg in logs.items()],
                  "Closed-loop tracking with and without the DFF"))
    rep.add(Figure("fig14_dff.png", "Fig. 14 reproduced: following error (left) and current (right) of both axes."))
    rep.add(DataLinks(["fig14_dff.csv", "fig14_dff.json"]))
    rep.add(compare_direction(f"the DFF lowers the position error about {SEED['dff_error_ratio']:g} times (Fig. 14).",
                              bool(np.all(ratio > 1.0)),
                              f"the MAE falls by a factor {ratio[0]:.1f} on axis 0 and {ratio[1]:.1f} on axis 1"))
    rep.add(compare_value("Error reduction by the DFF (axis 0 MAE ratio)", float(ratio[0]), SEED["dff_error_ratio"],
                          "×", rel_tol=0.5))
