"""Sections 2 and 3, Table 2 with Figs. 9-10: copper loss of the A -> B move, S-curve (core only)
and minimum-loss trajectory (planner), for the DDSCARA and the reducer SCARA."""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from .. import plotting as pl
from .. import simtools as st
from ..io import write_csv, write_rows_csv
from ..report import DataLinks, Figure, Paragraph, Report, Table
from .context import (Context, alpha_beta_text, compare_direction, compare_value, currents, fmt, pct_change,
                      reach_annulus, sample, table2_task)
from .seed import SEED, seed_saving_pct

if TYPE_CHECKING:
    from .._ddscara import Plan, Robot, ScurveTrajectory, Trajectory

#: The two arms of Table 2, in table order.
STRUCTURES = ("DDSCARA", "Reducer")
#: The two methods of Table 2, in table order.
METHODS = ("S-curve", "DCM")


# ----------------------------------------------------------------------------- section 2
@dataclass
class ScurveRows:
    """Table 2's S-curve rows: per arm the trajectory and its loss [J] per axis (eq. 29)."""

    tm: float
    trajectories: dict[str, ScurveTrajectory]
    losses: dict[str, np.ndarray]  #: (2,) per arm

    def totals(self, label: str) -> dict[str, float]:
        loss = self.losses[label]
        return {"axis0_J": float(loss[0]), "axis1_J": float(loss[1]), "total_J": float(loss.sum())}


def compute_scurve(ctx: Context) -> ScurveRows:
    """The seed's S-curve A -> B on both arms; leaves them in the cache for section 3."""
    dd = ctx.dd
    qA, qB, red = table2_task(ctx)
    tm = SEED["table2_tm"]
    trajs, losses = {}, {}
    for label, rob in (("DDSCARA", ctx.robot), ("Reducer", red)):
        traj = dd.scurve(qA, qB, tm, alpha=SEED["alpha"], beta=SEED["beta"])
        trajs[label], losses[label] = traj, np.asarray(dd.copper_loss(rob, traj))
        ctx.cache[("scurve", label)] = (traj, losses[label])
    return ScurveRows(tm, trajs, losses)


def heading_scurve() -> str:
    """Section 2's heading in the report."""
    return "2. Copper loss of the S-curve A → B (Table 2, S-curve rows)"


def render_scurve(res: ScurveRows, ctx: Context, rep: Report) -> None:
    """table2_scurve.csv, the table and the comparisons with the seed."""
    tm, seed_t2 = res.tm, SEED["table2"]
    summ = {label: res.totals(label) for label in STRUCTURES}
    rows = []
    for label in STRUCTURES:
        loss, seed = res.losses[label], seed_t2[("S-curve", label)]
        rows.append(["S-curve", label, fmt(loss[0]), fmt(loss[1]), fmt(loss.sum()), fmt(seed[2]),
                     f"{pct_change(loss.sum(), seed[2]):+.0f} %"])
    ctx.summary["table2_scurve"] = summ
    write_rows_csv(ctx.path("table2_scurve.csv"),
                   ["method", "structure", "axis0_J", "axis1_J", "total_J", "seed_total_J"],
                   [["S-curve", k, v["axis0_J"], v["axis1_J"], v["total_J"], seed_t2[("S-curve", k)][2]]
                    for k, v in summ.items()])
    A, B = SEED["table2_A"], SEED["table2_B"]
    rep.add(Paragraph(
        f"Task of Section IV: A = ({A[0]}, {A[1]}) m → B = ({B[0]}, {B[1]}) m in {tm * 1e3:.0f} ms, elbow branch "
        f"θ2 > 0, joint-space S-curve with {alpha_beta_text()} (Table 5). Loss ∫ k(i1² R1 + i2² R2) dt (the seed's "
        f"subscripts 1, 2 = axes 0, 1), eq. (29), k = {ctx.robot.params.copper_loss_phase_factor:g}, "
        f"currents from the motor-side inverse dynamics. DDSCARA = {ctx.robot_label}; reducer = the same arm (links, "
        f"bodies, limits) with the motors and N = {ctx.settings.reducer_ratio:g} reducers of "
        f"`Robot.paper_reducer` (identical to `Robot.paper_reducer({ctx.settings.reducer_ratio:g})` for the paper's "
        "platform)."))
    rep.add(Table(["method", "structure", "axis 0 [J]", "axis 1 [J]", "total [J]", "seed total [J]", "vs seed"],
                  rows, f"S-curve copper loss, A → B in {tm * 1e3:.0f} ms"))
    rep.add(DataLinks(["table2_scurve.csv"]))
    for label in STRUCTURES:
        rep.add(compare_value(f"S-curve loss, {label}", summ[label]["total_J"], seed_t2[("S-curve", label)][2], "J"))
    dd_vs_red = summ["DDSCARA"]["total_J"] < summ["Reducer"]["total_J"]
    rep.add(compare_direction(
        f"the reducer SCARA dissipates more than the DDSCARA on the S-curve ({seed_t2[('S-curve', 'Reducer')][2]:g} J "
        f"vs {seed_t2[('S-curve', 'DDSCARA')][2]:g} J).", dd_vs_red,
        f"{summ['Reducer']['total_J']:.3g} J (reducer) vs {summ['DDSCARA']['total_J']:.3g} J (DDSCARA); the seed "
        "gives no data on the reducer arm's motors, so the reducer preset's motors are assumptions (docs/model.md)"))


# ----------------------------------------------------------------------------- section 3
@dataclass
class Curves:
    """One method on one arm, sampled: time [s], currents [A], tool path [m], joint path [rad]."""

    t: np.ndarray
    i: np.ndarray
    xy: np.ndarray
    q: np.ndarray


@dataclass
class DcmRows:
    """Table 2's DCM rows beside the S-curve rows, with the curves of Figs. 9-10."""

    tm: float
    segments: int
    scurve_loss: dict[str, np.ndarray]  #: per arm, (2,) [J]
    dcm_loss: dict[str, np.ndarray]  #: the planner's objective per axis [J]
    dcm_reevaluated: dict[str, np.ndarray]  #: the planned trajectory re-integrated by copper_loss [J]
    curves: dict[tuple[str, str], Curves] = field(default_factory=dict)  #: by (method, arm)

    def saving_pct(self, label: str) -> float:
        """The DCM's saving over the S-curve on this arm [%]."""
        return -pct_change(self.dcm_loss[label].sum(), self.scurve_loss[label].sum())

    def path_deviation(self, label: str) -> float:
        """Largest distance between the DCM and S-curve tool paths [m]."""
        return float(np.max(np.linalg.norm(self.curves[("S-curve", label)].xy - self.curves[("DCM", label)].xy,
                                           axis=1)))


def _plan(ctx: Context, robot: Robot, q0: np.ndarray, q1: np.ndarray, tm: float) -> Plan:
    plan = ctx.dd.plan_ptp(robot, np.asarray(q0, float), np.asarray(q1, float), tm, segments=ctx.settings.segments)
    if not plan.ok:
        raise RuntimeError(f"planner returned status {plan.status} ({plan.message}) for tm = {tm} s")
    return plan


def compute_dcm(ctx: Context) -> DcmRows:
    """``plan_ptp`` on both arms, re-evaluated, and both methods sampled for Figs. 9-10."""
    dd = ctx.dd
    ctx.require("plan_ptp")
    if ("scurve", "DDSCARA") not in ctx.cache:
        raise RuntimeError("section 2 (S-curve rows) did not run; it provides the S-curve reference")
    qA, qB, red = table2_task(ctx)
    tm = SEED["table2_tm"]
    res = DcmRows(tm, ctx.settings.segments, {}, {}, {})
    n = 401
    for label, rob in (("DDSCARA", ctx.robot), ("Reducer", red)):
        plan = _plan(ctx, rob, qA, qB, tm)
        traj_dcm: Trajectory = st.as_trajectory(dd, plan.trajectory)
        res.dcm_loss[label] = np.asarray(plan.loss_per_axis, float)
        # Independent re-evaluation of the planned trajectory by the copper-loss evaluator (eq. 29).
        res.dcm_reevaluated[label] = np.asarray(dd.copper_loss(rob, traj_dcm))
        traj_s, res.scurve_loss[label] = ctx.cache[("scurve", label)]
        for meth, traj in (("S-curve", traj_s), ("DCM", traj_dcm)):
            t, q, v, a = sample(traj, n)
            res.curves[(meth, label)] = Curves(t, currents(rob, q, v, a), np.asarray(rob.forward_kinematics(q)), q)
    return res


def heading_dcm() -> str:
    """Section 3's heading in the report."""
    return "3. Minimum-loss trajectory (DCM) vs S-curve, DDSCARA vs reducer (Table 2, Figs. 9–10)"


def render_dcm(res: DcmRows, ctx: Context, rep: Report) -> None:
    """table2.csv, fig09_10_currents_paths.csv, Figs. 9-10 and the Table 2 bars, the comparisons."""
    seed_t2, tm = SEED["table2"], res.tm
    summ: dict[str, dict] = {}
    rows = []
    csv_head: list[str] = []
    csv_cols: list[np.ndarray] = []
    for label in STRUCTURES:
        loss_s, loss_dcm = res.scurve_loss[label], res.dcm_loss[label]
        for meth in METHODS:
            c = res.curves[(meth, label)]
            tag = f"{'scurve' if meth == 'S-curve' else 'dcm'}_{label.lower()}"
            csv_head += [f"i0_{tag}_A", f"i1_{tag}_A", f"x_{tag}_m", f"y_{tag}_m", f"q0_{tag}_rad", f"q1_{tag}_rad"]
            csv_cols += [c.i[:, 0], c.i[:, 1], c.xy[:, 0], c.xy[:, 1], c.q[:, 0], c.q[:, 1]]
        summ[label] = {"scurve_J": loss_s.tolist(), "dcm_J": loss_dcm.tolist(),
                       "dcm_reevaluated_J": res.dcm_reevaluated[label].tolist(),
                       "scurve_total_J": float(loss_s.sum()), "dcm_total_J": float(loss_dcm.sum()),
                       "saving_pct": res.saving_pct(label)}
        seed = seed_t2[("DCM", label)]
        rows.append(["DCM", label, fmt(loss_dcm[0]), fmt(loss_dcm[1]), fmt(loss_dcm.sum()), fmt(seed[2]),
                     f"{res.saving_pct(label):.1f} %", f"{seed_saving_pct(label):.1f} %"])
    ctx.summary["table2_dcm"] = summ
    write_csv(ctx.path("fig09_10_currents_paths.csv"), ["t_s"] + csv_head,
              [res.curves[("S-curve", "DDSCARA")].t] + csv_cols)

    def losses(m: str, k: str) -> list[float]:
        return summ[k]["scurve_J"] if m == "S-curve" else summ[k]["dcm_J"]

    write_rows_csv(ctx.path("table2.csv"),
                   ["method", "structure", "axis0_J", "axis1_J", "total_J", "seed_axis0_J", "seed_axis1_J", "seed_total_J"],
                   [[m, k, *losses(m, k), sum(losses(m, k)), *seed_t2[(m, k)]] for m in METHODS for k in STRUCTURES])
    _figures(res, ctx, summ)
    rep.add(Paragraph(
        f"The DCM rows come from `plan_ptp` (Hermite–Simpson collocation, {res.segments} segments, "
        "minimum of eq. 29 subject to eqs. 30–32). The planned trajectory is re-evaluated by the independent "
        "copper-loss integrator: "
        + "; ".join(f"{k} {sum(summ[k]['dcm_J']):.4g} J planned vs {sum(summ[k]['dcm_reevaluated_J']):.4g} J re-evaluated"
                    for k in summ) + "."))
    rep.add(Table(["method", "structure", "axis 0 [J]", "axis 1 [J]", "total [J]", "seed total [J]",
                   "saving vs S-curve", "seed saving"], rows, f"DCM copper loss, A → B in {tm * 1e3:.0f} ms"))
    rep.add(Figure("table2_losses.png", "Table 2 reproduced: bars are computed, black dashes with ◇ the seed's values."))
    rep.add(Figure("fig09_currents.png", "Fig. 9 reproduced: currents of both axes, DDSCARA (top) and reducer (bottom)."))
    rep.add(Figure("fig10_paths.png", "Fig. 10 reproduced: tool-point paths (left) and joint-space paths (right)."))
    rep.add(DataLinks(["table2.csv", "fig09_10_currents_paths.csv"]))
    for label in STRUCTURES:
        rep.add(compare_value(f"DCM loss, {label}", summ[label]["dcm_total_J"], seed_t2[("DCM", label)][2], "J"))
    s_dd, s_red = summ["DDSCARA"]["saving_pct"], summ["Reducer"]["saving_pct"]
    rep.add(compare_direction(
        f"the DCM saves more on the DDSCARA ({seed_saving_pct('DDSCARA'):.0f} %) than on the reducer SCARA "
        f"({seed_saving_pct('Reducer'):.0f} %).", s_dd > s_red,
        f"the DCM saves {s_dd:.1f} % on the DDSCARA and {s_red:.1f} % on the reducer SCARA"))
    dev = {label: res.path_deviation(label) for label in STRUCTURES}
    summ["path_deviation_m"] = dev
    rep.add(compare_direction(
        "the reducer SCARA's optimal path stays close to the S-curve path while the DDSCARA's departs from it (Fig. 10).",
        dev["DDSCARA"] > dev["Reducer"],
        f"largest distance between the DCM and S-curve tool paths {dev['DDSCARA'] * 1e3:.1f} mm (DDSCARA) vs "
        f"{dev['Reducer'] * 1e3:.1f} mm (reducer)"))


def _figures(res: DcmRows, ctx: Context, summ: dict[str, dict]) -> None:
    """Fig. 9 (currents), Fig. 10 (paths) and the Table 2 bars."""
    seed_t2, tm = SEED["table2"], res.tm
    grid = []
    for label in STRUCTURES:
        row = []
        for ax in (0, 1):
            row.append((f"{label}, axis {ax}", "current [A]",
                        [pl.Series(res.curves[(m, label)].t, res.curves[(m, label)].i[:, ax], m,
                                   "scurve" if m == "S-curve" else "dcm") for m in METHODS]))
        grid.append(row)
    pl.panels(ctx.path("fig09_currents.png"), f"Fig. 9: currents of the A → B move, S-curve vs DCM (tm = {tm:g} s)",
              grid)
    series = []
    jseries = []
    # Both arms run the same joint-space S-curve: one curve, said so, rather than one hidden under the other.
    same_s = bool(np.allclose(res.curves[("S-curve", "DDSCARA")].q, res.curves[("S-curve", "Reducer")].q, atol=1e-9))
    for label, style in (("DDSCARA", "-"), ("Reducer", "--")):
        for m in METHODS:
            c = res.curves[(m, label)]
            col = "scurve" if m == "S-curve" else "dcm"
            name = f"{m}, {label}"
            if m == "S-curve" and same_s:
                if label == "Reducer":
                    continue
                name = "S-curve, DDSCARA and Reducer (the same path)"
            series.append(pl.Series(c.xy[:, 0], c.xy[:, 1], name, col, style))
            jseries.append(pl.Series(c.q[:, 0], c.q[:, 1], name, col, style))
    pl.paths_xy(ctx.path("fig10_paths.png"), "Fig. 10: paths of the A → B move", series,
                points={"A": SEED["table2_A"], "B": SEED["table2_B"]}, reach=reach_annulus(ctx.robot),
                joint_series=jseries)

    def bars(m: str, label: str) -> list[float]:
        v = summ[label]["scurve_J" if m == "S-curve" else "dcm_J"]
        return [*v, sum(v)]

    pl.bar_panels(
        ctx.path("table2_losses.png"), f"Table 2: copper loss of the A → B move in {tm:g} s (eq. 29)",
        [(label, ["axis 0", "axis 1", "total"], {m: bars(m, label) for m in METHODS},
          {m: list(seed_t2[(m, label)]) for m in METHODS})
         for label in STRUCTURES],
        "copper loss [J]", colors={"S-curve": "scurve", "DCM": "dcm"})
