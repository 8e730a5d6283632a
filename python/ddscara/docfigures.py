"""The figures that README.md and docs/*.md (DOC_FILES) quote from the report, generated, never copied by hand.

Each quoted figure sits between markers in the Markdown source (invisible when rendered)::

    phase margin <!-- fig:bode.pm_on -->54.2<!-- /fig -->°

``tools/gen_doc_figures`` runs ``ddscara reproduce`` (plus the DFF runs on other plants that the docs
quote and the report does not do, :func:`dff_variants`, and the model-error table, :func:`model_error_figures`), writes every figure as text into ``docs/figures.json`` and
rewrites the marked spans; ``tests/python/test_doc_figures.py`` fails when a marked span differs
from ``docs/figures.json`` and when ``docs/figures.json`` differs from a fresh computation of the
cheap figures.

Usage: ``python -m ddscara.docfigures REPRODUCE_OUT_DIR [--root REPO]``.
"""
from __future__ import annotations

import argparse
import json
import re
import sys
from pathlib import Path
from typing import Any, Mapping, Optional

import numpy as np

from .io import atomic_write_text

#: A marked figure: name, then the text the docs show.
MARK = re.compile(r"<!-- fig:([A-Za-z0-9_.]+) -->(.*?)<!-- /fig -->")
#: The Markdown files whose figures are generated (relative to the repository root).
DOC_FILES: tuple[str, ...] = ("README.md", "docs/report.md", "docs/sim.md", "docs/servo.md")
FIGURES_JSON = "docs/figures.json"


def _g(x: float, digits: int = 3) -> str:
    return f"{x:.{digits}g}"


def _f(x: float, decimals: int = 1) -> str:
    return f"{x:.{decimals}f}".replace("-", "−")


def figures_from_summary(summary: Mapping[str, Any], dff_extra: Optional[Mapping[str, float]] = None) -> dict[str, str]:
    """Every quoted figure as the text the docs show, from a reproduce run's ``summary.json`` (and
    the DFF variants of :func:`dff_variants`)."""
    out: dict[str, str] = {}
    c = summary["coupling"]["peak_Nm"]
    for n in ("1", "20", "100"):
        out[f"coupling.peak_N{n}"] = _g(c[n])
    t = summary["table2_scurve"]
    out["table2.scurve_dd"] = _g(t["DDSCARA"]["total_J"])
    out["table2.scurve_red"] = _g(t["Reducer"]["total_J"])
    out["table2.scurve_dd_k3"] = _g(3.0 * t["DDSCARA"]["total_J"])  # k = 3: eq. (29) per phase
    out["table2.scurve_dd_over_red"] = f"{t['DDSCARA']['total_J'] / t['Reducer']['total_J']:.0f}"
    d = summary["table2_dcm"]
    out["table2.dcm_dd"] = _g(d["DDSCARA"]["dcm_total_J"])
    out["table2.dcm_red"] = _g(d["Reducer"]["dcm_total_J"])
    out["table2.saving_dd"] = _f(d["DDSCARA"]["saving_pct"])
    out["table2.saving_red"] = _f(d["Reducer"]["saving_pct"])
    dev = d.get("path_deviation_m", {})
    for k, key in (("DDSCARA", "dd"), ("Reducer", "red")):
        if k in dev:
            out[f"fig10.path_dev_{key}_mm"] = f"{1e3 * float(dev[k]):.0f}"
    b = summary["bode"]
    for key, name in (("without_filters", "off"), ("low_pass_only", "lp"), ("with_filters", "on")):
        e = b[key]
        out[f"bode.pm_{name}"] = _f(e["phase_margin_deg"])
        out[f"bode.fc_{name}"] = f"{e['crossover_Hz']:.0f}"
        out[f"bode.rho_{name}"] = f"{e['spectral_radius']:.4f}"
        out[f"bode.dominant_{name}"] = f"{e['dominant_Hz']:.0f}"
        out[f"bode.gm_{name}"] = _f(e["gain_margin_dB"]) if e.get("gain_margin_dB") is not None else "∞"
        out[f"bode.crossings_{name}"] = ", ".join(
            f"{fx:.0f} Hz ({_f(px)}°)" for fx, px in zip(e.get("crossings_Hz", []), e.get("crossing_phase_margins_deg", [])))
    out["bode.pm_on_shoulder"] = _f(b["axis0_with_filters"]["phase_margin_deg"])
    over = b["over_postures"]
    w = over["scheduled filters"]["worst_phase_margin_deg"]
    out["bode.worst_on_shoulder"], out["bode.worst_on_elbow"] = _f(w[0]), _f(w[1])
    out["bode.worst_on"] = _f(min(w))
    fz = over["frozen at 47°"]["worst_phase_margin_deg"]
    out["bode.worst_frozen_shoulder"], out["bode.worst_frozen_elbow"] = _f(fz[0]), _f(fz[1])
    out["bode.rho_max_on"] = f"{over['scheduled filters']['max_spectral_radius']:.5f}"
    f = summary["dff"]
    # "on" is the paper-default feedforward (DffModel.Elastic); "eq25" the rigid-model one, both in the report.
    for k in (0, 1):
        out[f"dff.ratio{k}"] = _f(f["mae_ratio_off_over_elastic"][k])  # encoder side
        out[f"dff.ratio_eq25_{k}"] = _f(f["mae_ratio_off_over_rigid"][k])
        out[f"dff.link_ratio_on{k}"] = _f(f["mae_link_ratio_off_over_elastic"][k])  # link side
        out[f"dff.link_ratio_eq25_{k}"] = _f(f["mae_link_ratio_off_over_rigid"][k])
        out[f"dff.link_eq25_over_on{k}"] = _f(f["mae_link_ratio_rigid_over_elastic"][k])
        out[f"dff.mae_off{k}"] = _g(f["off"]["mae_deg"][k], 3)
        out[f"dff.mae_on{k}"] = _g(f["elastic"]["mae_deg"][k], 3)
        out[f"dff.mae_eq25_{k}"] = _g(f["rigid"]["mae_deg"][k], 3)
        out[f"dff.mae_link_off{k}"] = _g(f["off"]["mae_link_deg"][k], 3)
        out[f"dff.mae_link_on{k}"] = _g(f["elastic"]["mae_link_deg"][k], 3)
        out[f"dff.mae_link_eq25_{k}"] = _g(f["rigid"]["mae_link_deg"][k], 3)
    for k in (0, 1):
        out[f"dff.sim_loss_on{k}"] = _g(f["elastic"]["copper_loss_J"][k])
        out[f"dff.ref_loss{k}"] = _g(t["DDSCARA"][f"axis{k}_J"])
    for k, v in (dff_extra or {}).items():
        out[f"dff.{k}"] = _f(v)
    q = summary["square"]["by_tm"]
    reds = [v["loss_reduction_pct"] for v in q.values()]
    out["square.loss_red_min"], out["square.loss_red_max"] = f"{min(reds):.0f}", f"{max(reds):.0f}"
    for tm, v in q.items():
        key = tm.replace(".", "")
        out[f"square.loss_red_{key}"] = _f(v["loss_reduction_pct"])
        out[f"square.loss_s_{key}"] = _f(sum(v["loss_scurve_J"]))
        out[f"square.loss_d_{key}"] = _f(sum(v["loss_dcm_J"]))
        for k in (0, 1):
            out[f"square.mae_s_{key}_{k}"] = _g(v["mae_scurve_deg"][k], 2)
            out[f"square.mae_d_{key}_{k}"] = _g(v["mae_dcm_deg"][k], 2)
            out[f"square.mae_dec_{key}_{k}"] = _f(v["mae_decrease_pct"][k])
        if "loss_dcm_smooth_J" in v:  # the DCM with zero boundary currents and the current-rate limit
            out[f"square.loss_red_sm_{key}"] = _f(v["loss_reduction_dcm_smooth_pct"])
            out[f"square.loss_sm_{key}"] = _f(sum(v["loss_dcm_smooth_J"]))
            out[f"square.rate_sm_{key}"] = f"{v['dcm_smooth_max_current_rate_A_s']:.0f}"
            for k in (0, 1):
                out[f"square.mae_sm_{key}_{k}"] = _g(v["mae_dcm_smooth_deg"][k], 2)
                out[f"square.mae_dec_sm_{key}_{k}"] = _f(v["mae_decrease_dcm_smooth_pct"][k])
                out[f"square.mae_link_dec_sm_{key}_{k}"] = _f(v["mae_link_decrease_dcm_smooth_pct"][k])
                out[f"square.mae_link_dec_{key}_{k}"] = _f(v["mae_link_decrease_pct"][k])
    if all("loss_reduction_dcm_smooth_pct" in v for v in q.values()):
        sm = [v["loss_reduction_dcm_smooth_pct"] for v in q.values()]
        out["square.loss_red_sm_min"], out["square.loss_red_sm_max"] = f"{min(sm):.0f}", f"{max(sm):.0f}"
    return out


def dff_move(dd: Any, robot: Any, jerk_smoothing: float = 0.0) -> Any:
    """The Fig. 14 move: Table 2's A -> B S-curve (0.4 s, α = β = 0.2; jerk-smoothed if ``jerk_smoothing`` > 0),
    then a 0.1 s rest."""
    from .reproduce import SEED  # noqa: PLC0415

    qa = np.asarray(robot.inverse_kinematics(SEED["table2_A"], 1))
    qb = np.asarray(robot.inverse_kinematics(SEED["table2_B"], 1))
    seq = dd.TrajectorySequence()
    seq.add_move(dd.Trajectory(dd.scurve(qa, qb, SEED["table2_tm"], alpha=SEED["alpha"], beta=SEED["beta"],
                                         jerk_smoothing=jerk_smoothing)))
    seq.add_rest(SEED["square_rest"])
    return dd.Trajectory(seq)


def dff_variants(dd: Any, robot: Any) -> dict[str, float]:
    """What limits the rigid-model DFF (eq. 25, ``DffModel.Rigid``, not the paper-default Elastic one), on the
    Fig. 14 move: MAE(DFF off) / MAE(DFF on) per axis on the rigid
    plant (``PlantConfig.rigid``), on the compliant plant without its flexible base, and on the
    load side of the paper plant (``mae_link_deg``)."""
    from . import simtools as st  # noqa: PLC0415

    traj = dff_move(dd, robot)
    rigid = dd.PlantConfig.rigid()
    nobase = dd.PlantConfig.paper_default(robot)
    nobase.base.enabled = False
    paper = dd.PlantConfig.paper_default(robot)
    out: dict[str, float] = {}
    for name, plant in (("rigid", rigid), ("nobase", nobase), ("paper", paper)):
        logs = [dd.simulate(robot, traj, servo=st.paper_servo(dd, robot, dff=on, dff_model="Rigid"), plant=plant)
                for on in (False, True)]
        r = np.asarray(logs[0].mae_deg) / np.asarray(logs[1].mae_deg)
        out[f"{name}_ratio0"], out[f"{name}_ratio1"] = float(r[0]), float(r[1])
        if name == "paper":
            rl = np.asarray(logs[0].mae_link_deg) / np.asarray(logs[1].mae_link_deg)
            out["link_ratio0"], out["link_ratio1"] = float(rl[0]), float(rl[1])
    return out


#: jerk_smoothing of the model-error runs (the C4 S-curve the Elastic feedforward uses with exact derivatives).
MODEL_ERROR_SMOOTHING = 0.25


def model_error_key(case: str) -> str:
    """The figure-name part of a model-error case: "K x0.8, payload x1.5" -> "K08_P15", "nominal" -> "nominal"."""
    return "_".join(p.replace("payload x", "P").replace("K x", "K").replace(".", "") for p in case.split(", "))


def model_error_figures(dd: Any, robot: Any) -> dict[str, str]:
    """The link-MAE table of docs/servo.md ("Payload estimation"): :func:`ddscara.simtools.model_error_runs` on
    the jerk-smoothed Fig. 14 move. Per case ``me.<case>.<variant><axis>`` (deg), the ratios ``me.<case>.r_e<axis>``
    (rigid / elastic), ``me.<case>.r_ee<axis>`` (rigid / (elastic + estimate)), ``me.<case>.r_rr<axis>``
    ((rigid + estimate) / (elastic + estimate)), the estimate ``me.<case>.mass`` and the plant's payload
    ``me.<case>.plant`` (kg), and the smallest ratios over the cases with an error (``me.min_r_ee``, ``me.min_r_rr``)
    and the largest |estimate − plant| (``me.max_mass_err``, kg)."""
    from . import simtools as st  # noqa: PLC0415

    runs = st.model_error_runs(dd, robot, dff_move(dd, robot, MODEL_ERROR_SMOOTHING))
    out: dict[str, str] = {}
    min_ee, min_rr, max_err = np.inf, np.inf, 0.0
    for case, v in runs.items():
        key = "me." + model_error_key(case)
        mae = {k: np.asarray(v[k]["mae_link_deg"]) for k in ("rigid", "elastic", "rigid_est", "elastic_est")}
        for k in (0, 1):
            for name, m in mae.items():
                out[f"{key}.{name}{k}"] = f"{m[k]:.5f}"
            out[f"{key}.r_e{k}"] = _f(mae["rigid"][k] / mae["elastic"][k])
            out[f"{key}.r_ee{k}"] = _f(mae["rigid"][k] / mae["elastic_est"][k])
            out[f"{key}.r_rr{k}"] = _f(mae["rigid_est"][k] / mae["elastic_est"][k])
        m_hat, truth = v["elastic_est"]["payload_mass"], v["plant_payload_kg"]["mass"]
        out[f"{key}.mass"], out[f"{key}.plant"] = f"{m_hat:.3f}", f"{truth:.3f}"
        max_err = max(max_err, abs(m_hat - truth))
        if case != "nominal":
            min_ee = min(min_ee, float(np.min(mae["rigid"] / mae["elastic_est"])))
            min_rr = min(min_rr, float(np.min(mae["rigid_est"] / mae["elastic_est"])))
    out["me.min_r_ee"], out["me.min_r_rr"], out["me.max_mass_err"] = _f(min_ee), _f(min_rr), f"{max_err:.3f}"
    out.update(square_estimation_figures(dd, robot))
    return out


def square_estimation_figures(dd: Any, robot: Any, tm: float = 0.3) -> dict[str, str]:
    """What ``payload_estimation`` does over the square task's four S-curve moves (tm = 0.3 s, 0.1 s rests), the
    paper servo (Elastic) on the paper plant: ``me.sq.<ref>.<P10|P05>.off<axis>`` / ``.est<axis>`` link MAE (deg)
    and ``.ratio<axis>`` (with / without), for ``ref`` = ``seed`` (the seed's C2 S-curve, paper_default's 400 Hz
    reference filter) and ``c4`` (jerk_smoothing = MODEL_ERROR_SMOOTHING, exact jerk and snap)."""
    from . import simtools as st  # noqa: PLC0415

    _, wq = st.square_waypoints(dd, robot)
    out: dict[str, str] = {}
    for ref, smoothing in (("seed", 0.0), ("c4", MODEL_ERROR_SMOOTHING)):
        traj = st.scurve_sequence(dd, list(wq), tm, jerk_smoothing=smoothing)
        for ps, pkey in ((1.0, "P10"), (0.5, "P05")):
            plant = dd.PlantConfig.paper_default(robot)
            plant.payload_mass_scale = ps
            mae = {}
            for est in (False, True):
                servo = st.paper_servo(dd, robot)
                servo.payload_estimation = est
                if smoothing > 0.0:
                    servo.dff_elastic.reference_filter_cutoff = 0.0
                log = dd.simulate(robot, traj, servo=servo, plant=plant)
                if int(log.faults) != 0:
                    raise RuntimeError(f"servo faulted (square task, {ref}, payload x{ps:g}): {st.faults_text(log.faults)}")
                mae[est] = np.asarray(log.mae_link_deg)
            key = f"me.sq.{ref}.{pkey}"
            for k in (0, 1):
                out[f"{key}.off{k}"], out[f"{key}.est{k}"] = f"{mae[False][k]:.5f}", f"{mae[True][k]:.5f}"
                out[f"{key}.ratio{k}"] = f"{mae[True][k] / mae[False][k]:.2f}"
    return out


def marks(text: str) -> list[tuple[str, str]]:
    """(name, shown text) of every marked figure in ``text``."""
    return [(m.group(1), m.group(2)) for m in MARK.finditer(text)]


def apply(text: str, figs: Mapping[str, str]) -> str:
    """``text`` with every marked span set to its figure; raises KeyError naming an unknown mark."""
    def sub(m: "re.Match[str]") -> str:
        name = m.group(1)
        if name not in figs:
            raise KeyError(f"marked figure {name!r} is not in {FIGURES_JSON} (see ddscara.docfigures)")
        return f"<!-- fig:{name} -->{figs[name]}<!-- /fig -->"

    return MARK.sub(sub, text)


def stale(root: Path, figs: Mapping[str, str]) -> list[str]:
    """One line per marked span of the doc files that differs from ``figs`` (empty: all current)."""
    bad = []
    for rel in DOC_FILES:
        for name, shown in marks((root / rel).read_text()):
            want = figs.get(name)
            if want is None:
                bad.append(f"{rel}: fig:{name} is not a generated figure")
            elif shown != want:
                bad.append(f"{rel}: fig:{name} shows {shown!r}, the generated figure is {want!r}")
    return bad


def main(argv: Optional[list[str]] = None) -> int:
    """Writes docs/figures.json from a reproduce run and updates the marked figures (or checks them)."""
    ap = argparse.ArgumentParser(prog="python -m ddscara.docfigures", description=__doc__.split("\n\n")[0])
    ap.add_argument("run_dir", help="output folder of a full `ddscara reproduce` run (its summary.json)")
    ap.add_argument("--root", default=".", help="repository root (default: .)")
    args = ap.parse_args(argv)
    root = Path(args.root)
    summary = json.loads((Path(args.run_dir) / "summary.json").read_text())
    if not summary.get("ok", False) or summary.get("quick", False):
        print("docfigures: the run is not a complete full run (ok = false or --quick)", file=sys.stderr)
        return 1
    import ddscara as dd  # noqa: PLC0415

    old_path = root / FIGURES_JSON
    extra = dff_variants(dd, dd.Robot.paper_ddscara())
    figs = figures_from_summary(summary, extra)
    figs.update(model_error_figures(dd, dd.Robot.paper_ddscara()))
    atomic_write_text(old_path, json.dumps(figs, indent=1, sort_keys=True, ensure_ascii=False) + "\n")
    changed = []
    for rel in DOC_FILES:
        p = root / rel
        text = p.read_text()
        new = apply(text, figs)
        if new != text:
            atomic_write_text(p, new)
            changed.append(rel)
    print(f"docfigures: wrote {old_path} ({len(figs)} figures); updated {', '.join(changed) or 'no doc file'}")
    return 0


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
