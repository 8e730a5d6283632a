"""Section 5, Fig. 14: the A -> B move in closed loop without dynamics feedforward, with the rigid-model
feedforward of eq. (25) and with the compliance-aware one (``DffModel.Elastic``, the paper-default servo's)
(servo + simulator).

The runs are a list of :class:`DffVariant` (:data:`VARIANTS`): a name and how it sets up the
paper-default servo and plant. Append a variant to compare another feedforward; it gets its own log,
row, curves and JSON entry, and its MAE ratios against "off" on both sides
(``mae_ratio_off_over_<key>``: encoder side, ``mae_deg``; ``mae_link_ratio_off_over_<key>``: link side,
``mae_link_deg``). "off" is the reference of every ratio; "rigid" against "elastic" is the issue-13 pair.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Callable

import numpy as np

from .. import plotting as pl
from .. import simtools as st
from ..io import write_csv, write_json
from ..report import DataLinks, Figure, Note, Paragraph, Report, Table
from .context import Context, check_faults, compare_direction, compare_value, currents, fmt, sample, servo_plant, \
    table2_task
from .seed import SEED

if TYPE_CHECKING:
    from .._ddscara import PlantConfig, ServoConfig, Trajectory


@dataclass(frozen=True)
class DffVariant:
    """One closed-loop run of the Fig. 14 move."""

    key: str  #: short name: JSON keys, CSV columns, table rows ("off", "rigid", "elastic", ...)
    label: str  #: legend text
    color: str  #: plot colour (a key of :mod:`ddscara.plotting`'s palette or a colour)
    #: (ctx) -> the servo and plant of this run
    configure: Callable[[Context], tuple[ServoConfig, PlantConfig]]


def _paper(dff: bool, model: str | None = None) -> Callable[[Context], tuple[ServoConfig, PlantConfig]]:
    return lambda ctx: servo_plant(ctx, dff=dff, dff_model=model)


#: The runs of the section; "off" is the reference of every ratio. "elastic" is the paper-default servo
#: as it is (its feedforward model is not overridden), "rigid" the same servo with eq. (25).
VARIANTS: list[DffVariant] = [
    DffVariant("off", "no DFF", "off", _paper(False)),
    DffVariant("rigid", "DFF rigid (eq. 25)", "#8e44ad", _paper(True, "Rigid")),
    DffVariant("elastic", "DFF elastic (default)", "on", _paper(True)),
]


@dataclass
class DffResult:
    """The closed-loop logs of the Fig. 14 move per variant."""

    tm: float  #: motion time of the move [s]
    trajectory: Trajectory  #: the move and its rest
    variants: list[DffVariant]
    logs: dict[str, st.SimLog]  #: by variant key
    models: dict[str, str]  #: feedforward of each run as configured ("off", "Rigid", "Elastic (400 Hz filter)")

    def ratio(self, key: str, ref: str = "off") -> np.ndarray:
        """Encoder side: mae_deg(ref) / mae_deg(variant) per axis (each against its own position reference)."""
        return self.logs[ref].mae_deg / self.logs[key].mae_deg

    def link_ratio(self, key: str, ref: str = "off") -> np.ndarray:
        """Link side: mae_link_deg(ref) / mae_link_deg(variant) per axis."""
        return self.logs[ref].mae_link_deg / self.logs[key].mae_link_deg


def _model_text(servo: ServoConfig) -> str:
    if not servo.dff_enabled:
        return "off"
    name = str(servo.dff_model).split(".")[-1]
    if name == "Elastic":
        fc = float(servo.dff_elastic.reference_filter_cutoff)
        name += f" ({fc:g} Hz reference filter)" if fc > 0 else " (exact jerk and snap)"
    return name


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
    models: dict[str, str] = {}
    for var in VARIANTS:
        ctx.status(f"DFF {var.key}: closed-loop simulation")
        servo, plant = var.configure(ctx)
        models[var.key] = _model_text(servo)
        logs[var.key] = st.run_simulation(dd, ctx.robot, traj, servo, plant)
        check_faults(logs[var.key], f"the DFF-{var.key} run")
    return DffResult(tm, traj, list(VARIANTS), logs, models)


def heading() -> str:
    """The section's heading in the report."""
    return "5. Dynamics feedforward off / rigid / elastic (Fig. 14)"


def render(res: DffResult, ctx: Context, rep: Report) -> None:
    """fig14_dff.json/.csv, the Fig. 14 plot, the table and the comparisons."""
    logs, traj, tm = res.logs, res.trajectory, res.tm
    others = [v for v in res.variants if v.key != "off"]
    summ: dict[str, object] = {key: {"feedforward": res.models[key], "mae_link_deg": lg.mae_link_deg.tolist(),
                                     "mae_deg": lg.mae_deg.tolist(), "max_error_deg": lg.max_error_deg.tolist(),
                                     "copper_loss_J": lg.copper_loss.tolist(), "peak_current_A": lg.peak_current.tolist()}
                               for key, lg in logs.items()}
    for v in others:
        summ[f"mae_ratio_off_over_{v.key}"] = res.ratio(v.key).tolist()
        summ[f"mae_link_ratio_off_over_{v.key}"] = res.link_ratio(v.key).tolist()
    has_pair = "rigid" in logs and "elastic" in logs
    if has_pair:
        summ["mae_ratio_rigid_over_elastic"] = res.ratio("elastic", "rigid").tolist()
        summ["mae_link_ratio_rigid_over_elastic"] = res.link_ratio("elastic", "rigid").tolist()
    ctx.summary["dff"] = summ
    write_json(ctx.path("fig14_dff.json"), summ)
    first = logs[res.variants[0].key]
    t = first.t
    i_model = currents(ctx.robot, *sample(traj, len(t))[1:])
    head, cols = ["t_s"], [t]
    for v in res.variants:  # link errors, encoder errors, then the currents, of every run on one time base
        lg = logs[v.key]
        head += [f"link_err0_{v.key}_rad", f"link_err1_{v.key}_rad"]
        cols += [np.interp(t, lg.t, lg.link_error[:, 0]), np.interp(t, lg.t, lg.link_error[:, 1])]
    for v in res.variants:
        lg = logs[v.key]
        head += [f"err0_{v.key}_rad", f"err1_{v.key}_rad"]
        cols += [np.interp(t, lg.t, lg.error[:, 0]), np.interp(t, lg.t, lg.error[:, 1])]
    for v in res.variants:
        lg = logs[v.key]
        head += [f"i0_{v.key}_A", f"i1_{v.key}_A"]
        cols += [np.interp(t, lg.t, lg.current[:, 0]), np.interp(t, lg.t, lg.current[:, 1])]
    write_csv(ctx.path("fig14_dff.csv"), head, cols)
    tt = np.linspace(0, float(traj.duration), len(i_model))
    grid, notes = [], []
    for ax in (0, 1):
        grid.append([
            (f"axis {ax}: link error q_ref − θL", "link error [deg]",
             [pl.Series(logs[v.key].t, np.degrees(logs[v.key].link_error[:, ax]), v.label, v.color, width=1.1)
              for v in res.variants]),
            (f"axis {ax}: encoder error (vs position reference)", "following error [deg]",
             [pl.Series(logs[v.key].t, np.degrees(logs[v.key].error[:, ax]), v.label, v.color, width=1.1)
              for v in res.variants]),
            (f"axis {ax}: current", "current [A]",
             [pl.Series(logs[v.key].t, logs[v.key].current[:, ax], v.label, v.color, width=1.0) for v in res.variants]
             + [pl.Series(tt, i_model[:, ax], "model τ/Kt (eq. 25)", "ref", "--", 1.0)]),
        ])
        notes.append([
            "MAE " + ", ".join(f"{v.key} {logs[v.key].mae_link_deg[ax]:.3g}°" for v in res.variants),
            "MAE " + ", ".join(f"{v.key} {logs[v.key].mae_deg[ax]:.3g}°" for v in res.variants),
            ""])
    settle = float(first.t[-1]) - float(traj.duration)
    pl.panels(ctx.path("fig14_dff.png"),
              f"Fig. 14: A → B (S-curve, tm = {tm:g} s, {SEED['square_rest']:g} s rest, "
              f"{settle:.2g} s settle) in closed loop, " + " vs ".join(v.label for v in res.variants),
              grid, width=15.0, notes=notes)
    rep.add(Paragraph(
        f"The A → B move of Table 2 (S-curve, {tm:g} s, then a {SEED['square_rest']:g} s rest) run in closed loop by "
        f"`simulate` with the paper-default servo and plant: "
        + "; ".join(f"**{v.key}**: {v.label}, feedforward {res.models[v.key]}" for v in res.variants)
        + ". Velocity feedforward stays on in every run. Two errors are reported: the **link side** "
        "`mae_link_deg`, q_ref − θL, where the tool is; and the **encoder side** `mae_deg`, the servo's following "
        "error against the reference its position loop tracks (the link reference, or with the elastic feedforward "
        "the motor-side reference q_ref + deflection, which leads the link by the joint deflection). The seed "
        f"could only measure its encoders: its ≈ ×{SEED['dff_error_ratio']:g} is an encoder-side figure. The "
        f"simulator adds a {settle:.2g} s settle, in which the reference holds B at rest, so the plot runs to "
        f"{float(first.t[-1]):.2g} s; the MAE counts the {float(traj.duration):g} s of move and rest only."))
    rep.add(Table(["DFF", "feedforward", "MAE link axis 0 [deg]", "MAE link axis 1 [deg]",
                   "MAE encoder axis 0 [deg]", "MAE encoder axis 1 [deg]", "max encoder error axis 0 [deg]",
                   "max encoder error axis 1 [deg]", "peak current axis 0 [A]", "peak current axis 1 [A]"],
                  [[k, res.models[k], fmt(lg.mae_link_deg[0]), fmt(lg.mae_link_deg[1]), fmt(lg.mae_deg[0]),
                    fmt(lg.mae_deg[1]), fmt(lg.max_error_deg[0]), fmt(lg.max_error_deg[1]),
                    fmt(lg.peak_current[0]), fmt(lg.peak_current[1])] for k, lg in logs.items()],
                  "Closed-loop tracking without, with the rigid and with the elastic DFF"))
    ratio_rows = [[f"off / {v.key}", f"×{res.link_ratio(v.key)[0]:.1f}", f"×{res.link_ratio(v.key)[1]:.1f}",
                   f"×{res.ratio(v.key)[0]:.1f}", f"×{res.ratio(v.key)[1]:.1f}"] for v in others]
    if has_pair:
        ratio_rows.append(["rigid / elastic", f"×{res.link_ratio('elastic', 'rigid')[0]:.1f}",
                           f"×{res.link_ratio('elastic', 'rigid')[1]:.1f}", f"×{res.ratio('elastic', 'rigid')[0]:.1f}",
                           f"×{res.ratio('elastic', 'rigid')[1]:.1f}"])
    rep.add(Table(["MAE ratio", "link axis 0", "link axis 1", "encoder axis 0", "encoder axis 1"], ratio_rows,
                  "MAE ratios (higher: the second run tracks better)"))
    rep.add(Figure("fig14_dff.png", "Fig. 14 reproduced: link error (left), encoder following error (middle) and "
                   "current (right) of both axes."))
    rep.add(DataLinks(["fig14_dff.csv", "fig14_dff.json"]))
    if "elastic" in logs:
        enc, link = res.ratio("elastic"), res.link_ratio("elastic")
        rep.add(compare_direction(
            f"the DFF lowers the position error about {SEED['dff_error_ratio']:g} times (Fig. 14, an encoder "
            "figure).", bool(np.all(enc > 1.0) and np.all(link > 1.0)),
            f"the default (elastic) DFF lowers the encoder-side MAE by ×{enc[0]:.1f} / ×{enc[1]:.1f} and the "
            f"link-side MAE by ×{link[0]:.1f} / ×{link[1]:.1f} (axis 0 / axis 1)"))
        rep.add(compare_value("Error reduction by the default DFF (axis 0 encoder-side MAE ratio)", float(enc[0]),
                              SEED["dff_error_ratio"], "×", rel_tol=0.5))
        reached = bool(np.all(link >= 10.0))
        rep.add(Note(f"Issue-13 target, link side: the default DFF ≥ 10× below no DFF on both axes — measured "
                     f"×{link[0]:.1f} / ×{link[1]:.1f}: " + ("**reached**." if reached else "**not reached**."),
                     "agree" if reached else "differ"))
    if has_pair:
        rl = res.link_ratio("elastic", "rigid")
        reached = bool(np.all(rl >= 3.0))
        rep.add(Note(f"Issue-13 target, link side: elastic ≥ 3× below rigid (eq. 25) on both axes — measured "
                     f"×{rl[0]:.1f} / ×{rl[1]:.1f}: " + ("**reached**." if reached else "**not reached**.")
                     + f" The rigid feedforward alone gives ×{res.link_ratio('rigid')[0]:.1f} / "
                     f"×{res.link_ratio('rigid')[1]:.1f} over no DFF on the link side (×{res.ratio('rigid')[0]:.1f} / "
                     f"×{res.ratio('rigid')[1]:.1f} on the encoder side): the joints' and base's compliance it does "
                     "not model is what limits it.", "agree" if reached else "differ"))
