"""The figures README.md, docs/report.md, docs/sim.md and docs/servo.md quote cannot go stale.

1. Every marked figure in those pages (``<!-- fig:NAME -->text<!-- /fig -->``) shows exactly the text
   of docs/figures.json, which ``tools/gen_doc_figures`` writes from a full ``ddscara reproduce`` run.
2. docs/figures.json agrees with a fresh computation, here, of the figures that are cheap to compute:
   the margins and spectral radii of Fig. 13 (from the simulator's own ``frequency_response``, the
   C++ implementation, where the report uses the Python one), the S-curve losses of Table 2 (the
   copper-loss integrator), the coupling torque of Figs. 3-4 and the DFF factors on the other plants.
A code change that moves one of these figures fails here until ``tools/gen_doc_figures`` is rerun.
"""
from __future__ import annotations

import json
import math
import re
from pathlib import Path

import numpy as np
import pytest

import ddscara as dd
from ddscara import docfigures as dfig

ROOT = Path(__file__).resolve().parents[2]
FIGS: dict[str, str] = json.loads((ROOT / dfig.FIGURES_JSON).read_text())
DEG = math.pi / 180.0


def num(name: str) -> tuple[float, float]:
    """(value, half a unit of its last printed digit) of a figure in docs/figures.json."""
    text = FIGS[name].replace("−", "-")
    frac = text.split(".")[1] if "." in text else ""
    digits = len(re.match(r"\d*", frac).group(0))
    return float(text), 0.5 * 10.0 ** (-digits)


def near(name: str, value: float, slack: float = 0.0) -> None:
    shown, half = num(name)
    assert abs(value - shown) <= half * 1.0001 + slack, f"{name}: docs/figures.json says {FIGS[name]}, computed {value:.6g}"


def near_sig(name: str, value: float, digits: int = 3) -> None:
    """For figures printed to ``digits`` significant digits."""
    shown = float(FIGS[name].replace("−", "-"))
    assert f"{value:.{digits}g}" == f"{shown:.{digits}g}", f"{name}: docs/figures.json says {FIGS[name]}, computed {value:.6g}"


def test_every_marked_figure_shows_the_generated_text() -> None:
    assert dfig.stale(ROOT, FIGS) == []
    for rel in dfig.DOC_FILES:
        least = 10 if rel in ("README.md", "docs/report.md", "docs/sim.md") else 1
        assert len(dfig.marks((ROOT / rel).read_text())) >= least, f"{rel} has (almost) no generated figures"


def test_marks_apply_and_unknown_names_fail() -> None:
    text = "PM <!-- fig:a -->1.0<!-- /fig -->° and <!-- fig:b -->x<!-- /fig -->"
    assert dfig.apply(text, {"a": "2.5", "b": "y"}) == "PM <!-- fig:a -->2.5<!-- /fig -->° and <!-- fig:b -->y<!-- /fig -->"
    with pytest.raises(KeyError, match="b"):
        dfig.apply(text, {"a": "2.5"})


@pytest.fixture(scope="module")
def paper() -> tuple:
    robot = dd.Robot.paper_ddscara()
    servo = dd.ServoConfig.paper_default(robot)
    plant = dd.PlantConfig.paper_default(robot)
    return robot, servo, plant


def test_fig13_figures_match_the_simulator(paper: tuple) -> None:
    robot, preset, plant = paper
    off = preset.copy()
    off.filters_enabled = False
    lp = preset.copy()
    for ax in range(2):
        for k in range(1, len(lp.axes[ax].filters)):
            lp.axes[ax].filters[k].enabled = False
    f = np.logspace(0.0, math.log10(3000.0), 600)  # the report's grid (reproduce.Settings)
    th = 47.0 * DEG
    for name, sv in (("off", off), ("lp", lp), ("on", preset)):
        r = dd.frequency_response(robot, sv, plant, theta2=th, axis=1, frequencies=f)
        near(f"bode.pm_{name}", r.phase_margin_deg, 0.02)
        near(f"bode.fc_{name}", r.crossover_hz, 0.02 * r.crossover_hz)
        gm = r.gain_margin_db
        if math.isinf(gm):
            assert FIGS[f"bode.gm_{name}"] == "∞"
        else:
            near(f"bode.gm_{name}", gm, 0.05)
        shown = re.findall(r"([\d.]+) Hz \(([−\d.]+)°\)", FIGS[f"bode.crossings_{name}"])
        assert len(shown) == len(r.crossings_hz), (name, shown, r.crossings_hz)
        for (fx, px), fc, pm in zip(shown, r.crossings_hz, r.crossing_phase_margins_deg):
            assert abs(float(fx) - fc) <= 0.5 + 0.02 * fc and abs(float(px.replace("−", "-")) - pm) <= 0.07
        st = dd.closed_loop_stability(robot, sv, plant, th)
        near(f"bode.rho_{name}", st.spectral_radius)
        near(f"bode.dominant_{name}", st.dominant_frequency, 0.01 * st.dominant_frequency)
    sh = dd.frequency_response(robot, preset, plant, theta2=th, axis=0, frequencies=f)
    near("bode.pm_on_shoulder", sh.phase_margin_deg, 0.02)


def test_table2_and_coupling_figures_match_the_core(paper: tuple) -> None:
    from ddscara.reproduce import SEED, reducer_variant  # noqa: PLC0415

    robot = paper[0]
    qa = np.asarray(robot.inverse_kinematics(SEED["table2_A"], 1))
    qb = np.asarray(robot.inverse_kinematics(SEED["table2_B"], 1))
    for name, r in (("dd", robot), ("red", reducer_variant(dd, robot, 100.0))):
        traj = dd.scurve(qa, qb, SEED["table2_tm"], alpha=SEED["alpha"], beta=SEED["beta"])
        near_sig(f"table2.scurve_{name}", float(np.sum(dd.copper_loss(r, traj))))
    # Figs. 3-4 at N = 1: axis 0 held at 0 while axis 1 moves 0 -> 90° in 0.4 s (S-curve, α = β = 0.2).
    t = np.linspace(0.0, 0.4, 801)
    q, v, a = dd.scurve([0.0, 0.0], [0.0, 0.5 * math.pi], 0.4, alpha=0.2, beta=0.2).sample(t)
    near_sig("coupling.peak_N1", float(np.max(np.abs(np.asarray(robot.motor_torque(q, v, a))[:, 0]))))


def test_dff_variant_figures_match_the_simulator(paper: tuple) -> None:
    got = dfig.dff_variants(dd, paper[0])
    for k, v in got.items():
        near(f"dff.{k}", v)


def test_smooth_dcm_sentence_of_the_report_page_holds() -> None:
    """docs/report.md says the smooth DCM's MAE is below the S-curve's on both axes, link and encoder side, at
    every tm of the full run, and that the default DFF is >= 10x (link) below no DFF: true of docs/figures.json."""
    dec = [float(v.replace("−", "-")) for k, v in FIGS.items()
           if k.startswith(("square.mae_dec_sm_", "square.mae_link_dec_sm_"))]
    assert len(dec) == 16  # 4 tm x 2 axes x 2 sides
    assert min(dec) > 0.0, dec
    assert min(float(FIGS["dff.link_ratio_on0"]), float(FIGS["dff.link_ratio_on1"])) >= 10.0


def test_model_error_table_matches_a_fresh_run() -> None:
    # docs/servo.md's model-error table (payload estimation, issue 13): 36 short simulations, about a second.
    fresh = dfig.model_error_figures(dd, dd.Robot.paper_ddscara())
    assert sorted(fresh) == sorted(k for k in FIGS if k.startswith("me."))
    for name, text in fresh.items():  # one unit of the last printed digit: a value on a rounding edge may flip
        near(name, float(text.replace("−", "-")), slack=2.0 * num(name)[1])
