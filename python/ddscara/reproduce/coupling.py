"""Section 1, Figs. 3-4: the coupling disturbance of axis 1 on axis 0 for several reduction ratios
(core only)."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .. import plotting as pl
from ..io import write_csv, write_json
from ..report import DataLinks, Figure, Paragraph, Report, Table
from ..units import DEG
from .context import Context, alpha_beta_text, compare_direction, fmt, sample, with_ratio
from .seed import SEED


@dataclass
class CouplingResult:
    """θ1 held at 0 while θ2 moves on the seed's S-curve: axis-0 motor torque per ratio N."""

    tm: float  #: motion time of axis 1 [s]
    t: np.ndarray  #: [s], (n,)
    q: np.ndarray  #: [rad], (n, 2)
    v: np.ndarray  #: [rad/s], (n, 2)
    ratios: tuple[float, ...]  #: the reduction ratios N compared
    tau: dict[float, np.ndarray]  #: axis-0 motor torque [N·m] per N, (n,)
    check: float  #: largest |τ(N) − τd1/N| over the ratios [N·m] (eq. 19, an independent path)

    @property
    def peak(self) -> dict[float, float]:
        """Peak |τ| of axis 0 per N [N·m]."""
        return {N: float(np.max(np.abs(self.tau[N]))) for N in self.ratios}

    @property
    def rms(self) -> dict[float, float]:
        """RMS τ of axis 0 per N over the move [N·m]."""
        return {N: float(np.sqrt(np.trapezoid(self.tau[N] ** 2, self.t) / self.tm)) for N in self.ratios}


def compute(ctx: Context) -> CouplingResult:
    """Axis-0 torque from ``motor_torque`` for each ratio, checked against ``coupling_torque`` / N."""
    dd, s = ctx.dd, ctx.settings
    tm = SEED["coupling_tm"]
    th_a, th_b = SEED["coupling_theta2_deg"]
    traj = dd.scurve([0.0, th_a * DEG], [0.0, th_b * DEG], tm, alpha=SEED["alpha"], beta=SEED["beta"])
    t, q, v, a = sample(traj, s.coupling_samples)
    ratios = tuple(SEED["coupling_ratios"])
    tau: dict[float, np.ndarray] = {}
    for N in ratios:
        rN = ctx.robot if N == 1.0 and np.allclose(ctx.robot.ratio, 1.0) else with_ratio(dd, ctx.robot, N)
        tau[N] = np.asarray(rN.motor_torque(q, v, a))[:, 0]
    # Independent path: the reflected disturbance of eq. (21) is τd1 / N1 (eq. 19) when θ1 is held.
    td1 = np.asarray(ctx.robot.coupling_torque(q, v, a))[:, 0]
    check = max(float(np.max(np.abs(tau[N] - td1 / N))) for N in ratios)
    return CouplingResult(tm, t, q, v, ratios, tau, check)


def heading() -> str:
    """The section's heading in the report."""
    return "1. Coupling disturbance of axis 1 on axis 0 (Figs. 3–4)"


def render(res: CouplingResult, ctx: Context, rep: Report) -> None:
    """coupling.csv/.json, the Figs. 3-4 plot, the table and the comparison with the seed."""
    t, q, v, tau, tm = res.t, res.q, res.v, res.tau, res.tm
    n_lo, n_mid, n_hi = res.ratios
    th_b = SEED["coupling_theta2_deg"][1]
    write_csv(ctx.path("coupling.csv"),
              ["t_s", "theta2_deg", "theta2_rate_deg_s"] + [f"tau0_N{int(N)}_Nm" for N in res.ratios],
              [t, q[:, 1] / DEG, v[:, 1] / DEG] + [tau[N] for N in res.ratios])
    pl.panels(
        ctx.path("fig03_04_coupling.png"),
        f"Axis-0 motor torque needed to hold θ1 = 0 while θ2 moves 0 → {th_b:g}° in {tm * 1e3:.0f} ms",
        [[
            (f"motion of axis 1 (S-curve, {alpha_beta_text()})", "θ2 [deg]  /  dθ2/dt [deg/s ÷ 10]",
             [pl.Series(t, q[:, 1] / DEG, "θ2 [deg]", "ref"), pl.Series(t, v[:, 1] / DEG / 10, "dθ2/dt / 10 [deg/s]", "ref", "--")]),
            ("Fig. 3: with reducers", "axis-0 motor torque [N·m]",
             [pl.Series(t, tau[n_mid], f"N = {n_mid:g}", "#6a9a2f"), pl.Series(t, tau[n_hi], f"N = {n_hi:g}", "#8e44ad")]),
            ("Fig. 4: direct drive", "axis-0 motor torque [N·m]",
             [pl.Series(t, tau[n_lo], f"N = {n_lo:g} (DDSCARA)", "dcm")]),
        ]],
        width=14.0, height_per_row=3.6,
    )
    peak, rms = res.peak, res.rms
    ctx.summary["coupling"] = {"peak_Nm": {str(int(N)): peak[N] for N in res.ratios},
                               "rms_Nm": {str(int(N)): rms[N] for N in res.ratios}, "tau_over_N_check_Nm": res.check}
    write_json(ctx.path("coupling.json"), ctx.summary["coupling"])
    rep.add(Paragraph(
        f"Axis 1 moves 0 → {th_b:g}° in {tm * 1e3:.0f} ms on the seed's S-curve ({alpha_beta_text()}) while axis 0 "
        "is held at 0°. "
        "With θ̇1 = θ̈1 = 0, eq. (21) leaves only the coupling term: the axis-0 motor must supply "
        "(in the seed's 1-based subscripts) τ1 = τd1 / N1 with τd1 = M12 θ̈2 + C221 θ̇2² (eq. 19). The curves are computed from `motor_torque` "
        f"(eqs. 21–22) for the robot's links with both ratios set to N; they match τd1/N from `coupling_torque` "
        + ("exactly." if res.check == 0.0 else f"within {res.check:.1e} N·m.")))
    rep.add(Table(["N", "peak |τ| axis 0 [N·m]", "RMS τ axis 0 [N·m]", f"peak relative to N = {n_lo:g}"],
                  [[f"{int(N)}", fmt(peak[N]), fmt(rms[N]), fmt(peak[N] / peak[n_lo])] for N in res.ratios],
                  "Axis-0 torque needed to reject the coupling of axis 1"))
    rep.add(Figure("fig03_04_coupling.png",
                   f"Figs. 3–4 reproduced: axis-0 motor torque for N = {n_mid:g} and {n_hi:g} (middle) and "
                   f"N = {n_lo:g} (right)."))
    rep.add(DataLinks(["coupling.csv", "coupling.json"]))
    dec = peak[n_lo] > peak[n_mid] > peak[n_hi]
    rep.add(compare_direction(
        "the disturbance of axis 1 on axis 0 shrinks as the reduction ratio grows and is large and irregular "
        "for the DDSCARA (the figures give no numbers).", dec,
        f"peak |τ| of axis 0 = {peak[n_lo]:.3g} N·m at N = {n_lo:g}, {peak[n_mid]:.3g} N·m at N = {n_mid:g} and "
        f"{peak[n_hi]:.3g} N·m at N = {n_hi:g} (factor {peak[n_lo] / peak[n_hi]:.0f} between N = {n_lo:g} and "
        f"{n_hi:g}; in this rigid model the reflected disturbance scales exactly as 1/N, so the shape is the same "
        "for every N)"))
