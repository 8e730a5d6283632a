"""Section 4, Fig. 13: the open loop of the elbow at the seed's posture without filters, with the
low-pass only and with the preset's scheduled filters; stability over the postures; the tuner
rerun (servo + simulator)."""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, TypedDict

import numpy as np

from .. import plotting as pl
from .. import simtools as st
from ..io import write_csv, write_json
from ..report import DataLinks, Figure, Note, Paragraph, Report, Table
from ..units import DEG
from .context import Context, compare_direction, compare_value, fmt, servo_plant
from .seed import SEED

if TYPE_CHECKING:
    from .._ddscara import ServoConfig, StabilityResult

#: The loops compared at the seed's posture: report name -> key of fig13_margins.json.
LOOP_KEYS = {"without filters": "without_filters", "low-pass only": "low_pass_only",
             "scheduled filters": "with_filters"}
#: Postures of the stability sweep [deg] (within the elbow's joint limits).
SWEEP_DEG = (-150.0, 150.0, 25.0)

class PostureSweep(TypedDict):
    """One servo over the postures of the sweep (fig13_margins.json's ``over_postures`` entries)."""

    worst_phase_margin_deg: list[float]  #: per axis
    worst_at_theta2_deg: list[float]  #: where it occurs, per axis
    max_spectral_radius: float
    min_spectral_radius: float
    stable_everywhere: bool
    unstable_everywhere: bool


def low_pass_only(servo: ServoConfig) -> ServoConfig:
    """A copy of ``servo`` with every filter bank reduced to slot 0 (the low-pass)."""
    s = servo.copy()
    for ax in range(2):
        bank = s.axes[ax].filters
        for k in range(1, len(bank)):
            bank[k].enabled = False
    return s


def frozen_filters(servo: ServoConfig, theta2: float) -> ServoConfig:
    """A copy of ``servo`` whose filter schedules are frozen at the posture ``theta2`` [rad]."""
    s = servo.copy()
    for ax in range(2):
        bank = s.axes[ax].filters
        for k in range(len(bank)):
            if bank[k].enabled:
                bank[k].schedule = type(bank[k].schedule).constant(bank[k].schedule.evaluate(theta2))
    return s


def frozen_name() -> str:
    """The name of the servo whose schedules are frozen at the seed's posture."""
    return f"frozen at {SEED['bode_theta2_deg']:g}°"


@dataclass
class BodeResult:
    """Everything section 4 measures."""

    axis: int  #: the axis whose loop is plotted (1, the elbow)
    bodes: dict[str, st.Bode]  #: by loop name (:data:`LOOP_KEYS`), at the seed's posture
    stability: dict[str, StabilityResult]  #: by loop name, both axes closed
    shoulder: st.Bode  #: axis 0 with the scheduled filters
    shoulder_off: st.Bode  #: axis 0 without filters
    sweep: np.ndarray  #: postures θ2 of the sweep [rad]
    over: dict[str, PostureSweep]  #: per servo: worst margins and radii over the sweep
    tuned_worst_pm: list[float]  #: tune_filters rerun: worst phase margin per axis [deg]
    tuned_stable: bool
    same_as_preset: bool  #: the rerun reproduces the preset's schedules
    peaks: dict[str, list[tuple[float, float]]]  #: unfiltered resonance peaks per axis [(Hz, dB)]

    def entry(self, name: str) -> dict[str, Any]:
        """fig13_margins.json's entry of one loop: margins, exact stability, peak sensitivity."""
        b, sr = self.bodes[name], self.stability[name]
        return {**st.margins_entry(b), "stable": bool(sr.stable), "spectral_radius": float(sr.spectral_radius),
                "dominant_Hz": float(sr.dominant_frequency),
                # The sensitivity of an unstable loop means nothing: none given.
                "peak_sensitivity_dB": b.margins.peak_sensitivity_db if sr.stable and b.margins else None}


def compute(ctx: Context) -> BodeResult:
    """The three loops at the seed's posture, the posture sweep and the tuner rerun."""
    dd, s = ctx.dd, ctx.settings
    axis = 1
    ctx.require("frequency_response", "closed_loop_stability", "tune_filters_detailed", "ServoConfig.paper_default",
                "PlantConfig.paper_default")
    th2 = SEED["bode_theta2_deg"] * DEG
    f = np.logspace(np.log10(s.bode_fmin), np.log10(s.bode_fmax), s.bode_points)
    servo_off, plant = servo_plant(ctx, filters=False)
    preset, _ = servo_plant(ctx, filters=True)
    loops = {"without filters": servo_off, "low-pass only": low_pass_only(preset), "scheduled filters": preset}
    bodes = {k: st.frequency_response(dd, ctx.robot, v, plant, th2, axis, f) for k, v in loops.items()}
    stab = {k: dd.closed_loop_stability(ctx.robot, v, plant, th2) for k, v in loops.items()}
    shoulder = st.frequency_response(dd, ctx.robot, preset, plant, th2, 0, f)
    shoulder_off = st.frequency_response(dd, ctx.robot, servo_off, plant, th2, 0, f)

    # Stability and margins over the postures: unfiltered, scheduled, and the schedule frozen at the seed's.
    ctx.status("filters over the posture range")
    frozen = frozen_filters(preset, th2)
    j1 = ctx.robot.params.joints[1]
    lo, hi, step = SWEEP_DEG
    sweep = np.radians(np.arange(lo, hi + 1e-9, step))
    sweep = sweep[(sweep >= j1.position_min - 1e-12) & (sweep <= j1.position_max + 1e-12)]
    over: dict[str, PostureSweep] = {}
    for name, sv in (("without filters", servo_off), ("scheduled filters", preset), (frozen_name(), frozen)):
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
    peaks = {"axis0": st.peaks_of(shoulder_off) or [], "axis1": st.peaks_of(bodes["without filters"]) or []}
    return BodeResult(axis, bodes, stab, shoulder, shoulder_off, sweep, over,
                      [float(x) for x in tuned.worst_phase_margin_deg], bool(tuned.stable), same_as_preset, peaks)


def heading() -> str:
    """The section's heading in the report."""
    return f"4. Resonances and filters: Bode plot of the elbow at θ2 = {SEED['bode_theta2_deg']:g}° (Fig. 13)"


def render(res: BodeResult, ctx: Context, rep: Report) -> None:
    """fig13_bode.csv, fig13_margins.json, the Fig. 13 plot, the tables and the comparisons."""
    s = ctx.settings
    th2_deg = SEED["bode_theta2_deg"]
    bodes, over, sweep = res.bodes, res.over, res.sweep
    off, lp, on = bodes["without filters"], bodes["low-pass only"], bodes["scheduled filters"]
    write_csv(ctx.path("fig13_bode.csv"),
              ["f_Hz", "mag_no_filters_dB", "phase_no_filters_deg", "mag_low_pass_only_dB", "phase_low_pass_only_deg",
               "mag_filters_dB", "phase_filters_deg"],
              [off.f, off.mag_db, off.phase_deg, lp.mag_db, lp.phase_deg, on.mag_db, on.phase_deg])
    summ = {"theta2_deg": th2_deg, "axis": res.axis,
            **{key: res.entry(name) for name, key in LOOP_KEYS.items()},
            "axis0_with_filters": st.margins_entry(res.shoulder),
            "over_postures": {"theta2_deg": [float(x) for x in np.degrees(sweep)], **over},
            "tune_filters_rerun": {"worst_phase_margin_deg": res.tuned_worst_pm,
                                   "stable": res.tuned_stable, "same_schedules_as_preset": res.same_as_preset},
            "resonance_peaks_Hz_dB": {k: [list(p[:2]) for p in v] for k, v in res.peaks.items()}}
    ctx.summary["bode"] = summ
    write_json(ctx.path("fig13_margins.json"), summ)
    seed_f = SEED["bode_resonances_hz"]
    pl.bode(ctx.path("fig13_bode.png"), f"Fig. 13: open loop of the elbow (axis 1) at θ2 = {th2_deg:g}°",
            [("without filters", off.f, off.mag_db, off.phase_deg, "off"),
             ("low-pass only", lp.f, lp.mag_db, lp.phase_deg, "#b8860b"),
             ("scheduled filters", on.f, on.mag_db, on.phase_deg, "on")],
            seed_freqs=seed_f,
            margins={k: st.margin_mark(b) for k, b in bodes.items()},
            mag_lines=[(SEED["bode_filtered_peak_db"],
                        f"{SEED['bode_filtered_peak_db']:g} dB (seed: resonances after filtering)".replace("-", "−"))])
    rep.add(Paragraph(
        "Open-loop frequency response of the elbow's velocity loop (velocity PI, filter bank, closed current loops, "
        f"the inverter's one-tick delay, compliant-joint plant linearized at θ2 = {th2_deg:g}°, the shoulder's loops "
        "closed) "
        "from `frequency_response`, for three servos: the filter banks switched off; the 2 kHz low-pass alone; and "
        "`ServoConfig.paper_default`'s scheduled Bi-Quads, which `tune_filters` placed on this plant (eq. 24 with "
        "ωz on the resonance and the shape chosen for the smallest worst-case peak sensitivity; docs/sim.md). "
        "Stability is the exact one of the sampled-data loop, both axes closed (`closed_loop_stability`: spectral "
        "radius < 1). In the plant preset the elbow's motor side carries 1/40 of the axis inertia, as in a direct "
        f"drive: above the {seed_f[-1]:.0f} Hz resonance the loop gain is 40× the rigid one. "
        f"{len(off.f)} log-spaced points from {s.bode_fmin:g} to {s.bode_fmax:g} Hz; phase margin = the smallest "
        "180° + ∠L over the 0 dB crossings, phase unwrapped from the lowest frequency (negative = unstable), read "
        "at the crossover where it occurs (every crossing is listed); gain margin at the −180° phase crossings, "
        "negative for an unstable loop (the gain reduction that brings the nearest crossing with |L| > 1 onto −1); "
        "no peak sensitivity for an unstable loop."))
    rows = []
    for k, b in bodes.items():
        e = summ[LOOP_KEYS[k]]
        xs = ", ".join(f"{fx:.0f} ({px:.1f}°)" for fx, px in zip(e["crossings_Hz"], e["crossing_phase_margins_deg"]))
        gm = b.gain_margin_db
        rows.append([k, xs or "none", f"{fmt(b.phase_margin_deg)} at {b.crossover_hz:.0f} Hz",
                     ("∞" if gm > 0 else "−∞") if math.isinf(gm) else fmt(gm),
                     fmt(e["peak_sensitivity_dB"]) if e["peak_sensitivity_dB"] is not None else "– (unstable)",
                     f"{e['spectral_radius']:.5f} ({'stable' if e['stable'] else 'unstable'}, {e['dominant_Hz']:.0f} Hz)",
                     fmt(SEED["bode_phase_margin_deg"]) if k == "scheduled filters" else "–"])
    rep.add(Table(["loop", "0 dB crossings [Hz] (phase margin)", "phase margin [deg]", "gain margin [dB]",
                   "peak sensitivity [dB]", "spectral radius", "seed phase margin [deg]"], rows,
                  f"The elbow's loop at θ2 = {th2_deg:g}°"))
    prow = []
    for name, o in over.items():
        pm = o["worst_phase_margin_deg"]
        prow.append([name, fmt(pm[0]), fmt(pm[1]), f"{o['max_spectral_radius']:.5f}",
                     "yes" if o["stable_everywhere"] else "no"])
    rep.add(Table(["servo", "worst PM, shoulder [deg]", "worst PM, elbow [deg]", "largest spectral radius",
                   "stable at every posture"], prow,
                  f"Over θ2 = {np.degrees(sweep[0]):.0f}° … {np.degrees(sweep[-1]):.0f}° in steps of {SWEEP_DEG[2]:g}°"))
    rep.add(Figure("fig13_bode.png", "Fig. 13 reproduced for the elbow: magnitude and phase without filters, with the "
                   "low-pass only and with the scheduled filters; dashed lines mark the seed's resonances ("
                   + ", ".join(f"{x:g}" for x in seed_f) + " Hz), bars the phase margins."))
    rep.add(DataLinks(["fig13_bode.csv", "fig13_margins.json"]))
    _compare(res, summ, rep)


def _compare(res: BodeResult, summ: dict[str, Any], rep: Report) -> None:
    """The sentences placing section 4's figures beside the seed's claims."""
    th2_deg = SEED["bode_theta2_deg"]
    over, on, off = res.over, res.bodes["scheduled filters"], res.bodes["without filters"]
    e_off, e_lp, e_on = summ["without_filters"], summ["low_pass_only"], summ["with_filters"]
    sched, frozen = over["scheduled filters"], over[frozen_name()]
    rep.add(compare_direction(
        "the direct drive is prone to resonance, and the real-time filters eliminate it with a phase margin of about "
        f"{SEED['bode_phase_margin_deg']:g}° (Section V-B, Fig. 13).",
        bool(not e_off["stable"] and e_on["stable"] and sched["stable_everywhere"]),
        f"without filters the elbow's loop is unstable at θ2 = {th2_deg:g}° (phase margin "
        f"{e_off['phase_margin_deg']:.1f}° at "
        f"{e_off['crossover_Hz']:.0f} Hz, spectral radius {e_off['spectral_radius']:.4f}, oscillation at "
        f"{e_off['dominant_Hz']:.0f} Hz) and "
        + ("at every posture of the sweep" if over["without filters"]["unstable_everywhere"]
           else f"at some postures of the sweep (smallest spectral radius {over['without filters']['min_spectral_radius']:.4f})")
        + "; with the scheduled filters it is "
        + ("stable everywhere" if sched["stable_everywhere"] else "NOT stable everywhere")
        + f", {e_on['phase_margin_deg']:.1f}° at {th2_deg:g}° (crossover {e_on['crossover_Hz']:.0f} Hz; shoulder "
        f"{res.shoulder.phase_margin_deg:.1f}°) and at worst {min(sched['worst_phase_margin_deg']):.1f}° "
        "over the postures. The instability is the plant preset's by construction: its elbow motor side (1/40 of "
        "the axis inertia, a direct drive's ratio) and the inverter's one-tick delay are assumptions (docs/sim.md), "
        "chosen as a direct drive has them; what the section measures is that the filters cure it and by how much"))
    # Like with like: the seed's margin is at its posture; the worst over the postures has no seed figure.
    rep.add(compare_value(f"Phase margin of the elbow with the filters at θ2 = {th2_deg:g}° (the seed's posture)",
                          e_on["phase_margin_deg"], SEED["bode_phase_margin_deg"], "°", rel_tol=0.3))
    wpm = sched["worst_phase_margin_deg"]
    wax = int(np.argmin(wpm))
    rep.add(Paragraph(
        f"Over the postures (the seed gives no such figure), the scheduled filters' worst phase margin is "
        f"{wpm[wax]:.1f}°, on the {('shoulder', 'elbow')[wax]} (axis {wax}) at θ2 = "
        f"{sched['worst_at_theta2_deg'][wax]:.0f}°; the other axis's worst is "
        f"{wpm[1 - wax]:.1f}° at θ2 = {sched['worst_at_theta2_deg'][1 - wax]:.0f}°."))
    rep.add(compare_direction(
        "a second-order low-pass alone cuts bandwidth and phase margin and can make the system unstable (Section I).",
        bool(not e_lp["stable"]),
        f"the 2 kHz low-pass alone leaves the loop {'unstable' if not e_lp['stable'] else 'stable'} "
        f"(phase margin {e_lp['phase_margin_deg']:.1f}°, spectral radius {e_lp['spectral_radius']:.4f})"))
    pm_s, pm_f = min(sched["worst_phase_margin_deg"]), min(frozen["worst_phase_margin_deg"])
    fs_ = frozen["stable_everywhere"]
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
        f"their {th2_deg:g}° values; {verdict}"))
    f_hf, db_hf, db_peak = SEED["bode_high_frequency_hz"], SEED["bode_high_frequency_db"], SEED["bode_filtered_peak_db"]
    hf = float(on.mag_db[on.f > f_hf].max()) if (on.f > f_hf).any() else float("nan")
    rep.add(compare_direction(
        f"after filtering, the resonances lie below {_neg(db_peak)} dB and everything above {f_hf:g} Hz below "
        f"{_neg(db_hf)} dB.",
        bool(np.isfinite(hf) and hf < db_hf),
        f"the filtered elbow loop still crosses 0 dB at {max(e_on['crossings_Hz'], default=float('nan')):.0f} Hz "
        "(its highest crossing) on the motor-side plateau and "
        f"peaks at {hf:.1f} dB above {f_hf:g} Hz: the tuner keeps the bandwidth the margins allow instead of pushing "
        f"every resonance below {_neg(db_peak)} dB"))
    seed_f = SEED["bode_resonances_hz"]
    allp = [(p[0], p[1]) for v in res.peaks.values() for p in v]
    for fs in seed_f:
        near = [p for p in allp if abs(math.log10(p[0] / fs)) < math.log10(1.3)]
        if near:
            fp = min(near, key=lambda p: abs(math.log10(p[0] / fs)))[0]
            rep.add(compare_value(f"Resonance near {fs:g} Hz (either axis, unfiltered)", float(fp), fs, "Hz", rel_tol=0.1))
        else:
            rep.add(Note(f"Resonance near {fs:g} Hz: neither axis's unfiltered loop shows a peak within ±30 % of it.",
                         "differ"))
    tw = res.tuned_worst_pm
    modes = sorted(float(x) for x in off.raw.mode_frequencies)
    mode_d = [min((100.0 * (m / fs - 1.0) for m in modes), key=abs) for fs in seed_f] if modes else []
    worst_mode = max((abs(d) for d in mode_d), default=float("nan"))
    peak_d = [min((100.0 * (p[0] / fs - 1.0) for p in allp), key=abs) for fs in seed_f] if allp else []
    mode_text = (f"its undamped modes at θ2 = {th2_deg:g}° are {', '.join(f'{m:.1f}' for m in modes)} Hz, within "
                 f"{worst_mode:.1f} % of the seed's {', '.join(f'{x:g}' for x in seed_f)} Hz"
                 + (" (agreement by construction)" if worst_mode < 2.0 else "") if modes else
                 "this build does not report the plant's undamped modes")
    rep.add(Paragraph(
        f"The plant preset is fitted so that its modes sit at the seed's frequencies at θ2 = {th2_deg:g}° "
        f"(`PlantConfig.paper_default`, docs/sim.md): {mode_text}. The resonance peaks above are those of the "
        "loop responses, where the closed current loops and the other axis's closed loop move them away from the "
        "undamped modes: "
        + (", ".join(f"{d:+.0f} %" for d in peak_d) + " from the seed's frequencies, not by construction. " if peak_d
           else "none found. ")
        + "The stability, "
        f"the margins and the effect of the filters are what this section measures. Rerun here from the filter-less "
        f"servo, `tune_filters` gives worst phase margins {tw[0]:.1f}° / {tw[1]:.1f}° (shoulder / elbow) on its "
        "9-posture grid and "
        + ("the preset's schedules knot for knot." if res.same_as_preset else
           "schedules that DIFFER from the preset's (regenerate it with tools/gen_paper_filters).")))


def _neg(x: float) -> str:
    """A figure with a typographic minus, as the prose writes it."""
    return f"{x:g}".replace("-", "−")
