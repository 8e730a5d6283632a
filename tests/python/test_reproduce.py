"""End to end: `ddscara reproduce --quick` writes the whole report, and its key figures keep their
physical sense. Every check recomputes the figure from the data files the run wrote (CSV), by
formulas written here, rather than trusting the summary the code under test produced:

* coupling (Figs. 3-4): the axis-0 torque equals eq. (19) evaluated here from the robot's
  parameters (parallel-axis folding done here), divided by N;
* Table 2: the DCM loses less than the S-curve on both arms; the S-curve loss re-integrated here;
* Fig. 14: no DFF / rigid / elastic (the default): link- and encoder-side MAE recomputed from the error traces
  agree with the JSON, the JSON's ratios are those of its MAEs, the default DFF is >= 10x below no DFF on the
  link side;
* Fig. 13: the filters raise the phase margin (margins recomputed here from the Bode data);
* Figs. 16-20: both DCMs lose less than the S-curve at every tm (loss re-integrated from the logs); the link
  MAE and the residual vibration per rest recomputed from the logs agree with the summary.
"""
from __future__ import annotations

import csv
import json
import math
import re
import time
from pathlib import Path

import numpy as np
import pytest

import ddscara as dd
from ddscara.cli import main

REPO = Path(__file__).resolve().parents[2]


def load(path: Path) -> dict[str, np.ndarray]:
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    head, body = rows[0], rows[1:]
    return {h: np.array([float(r[k]) for r in body]) for k, h in enumerate(head)}


def load_rows(path: Path) -> list[dict[str, str]]:
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


@pytest.fixture(scope="module")
def run(tmp_path_factory: pytest.TempPathFactory) -> tuple[int, Path, float]:
    out = tmp_path_factory.mktemp("reproduce")
    t0 = time.monotonic()
    code = main(["reproduce", "--quick", "--quiet", "--out", str(out)])
    return code, out, time.monotonic() - t0


def test_every_section_ran_and_files_exist(run: tuple[int, Path, float]) -> None:
    code, out, seconds = run
    md = (out / "report.md").read_text(encoding="utf-8")
    errors = re.findall(r"\*\*ERROR in ([^:]+):\*\* (.*)", md)
    assert code == 0 and not errors, errors
    assert (out / "report.html").stat().st_size > 10_000
    for n in ("summary.json", "robot_used.toml"):
        assert (out / n).is_file()
    linked = re.findall(r"\]\(([^)\s]+\.(?:png|csv|json|toml))\)", md)
    assert len([p for p in linked if p.endswith(".png")]) >= 12
    for p in linked:
        f = out / p
        assert f.is_file(), p
        if p.endswith(".png"):
            assert f.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and f.stat().st_size > 15_000, p
    for sec in ("Figs. 3–4", "Table 2", "Fig. 13", "Fig. 14", "Table 6"):
        assert sec in md
    # Seed comparisons are present as computed sentences.
    assert md.count("> **Agreement:**") + md.count("> **Difference:**") >= 10
    assert seconds < 150, f"quick reproduce took {seconds:.0f} s"


def test_robot_used_is_the_example_file(run: tuple[int, Path, float]) -> None:
    _, out, _ = run
    used = dd.Robot.load(str(out / "robot_used.toml"))
    ref = dd.Robot.load(str(REPO / "data" / "paper_ddscara.toml"))
    np.testing.assert_allclose(used.inertia_coefficients, ref.inertia_coefficients, rtol=1e-12)


def test_coupling_matches_eq19_over_N(run: tuple[int, Path, float]) -> None:
    _, out, _ = run
    d = load(out / "coupling.csv")
    p = dd.Robot.load(str(REPO / "data" / "paper_ddscara.toml")).params
    j0, j1 = p.joints
    # Effective link 2: bare link + payload at the tool point (parallel-axis theorem).
    m = j1.link_mass + p.payload.mass
    lc = (j1.link_mass * j1.com_distance + p.payload.mass * j1.link_length) / m
    inertia = (j1.link_inertia + j1.link_mass * (j1.com_distance - lc) ** 2 + p.payload.inertia
               + p.payload.mass * (j1.link_length - lc) ** 2)
    th2 = np.radians(d["theta2_deg"])
    w2 = np.radians(d["theta2_rate_deg_s"])
    a2 = np.gradient(w2, d["t_s"])
    M12 = m * (lc**2 + j0.link_length * lc * np.cos(th2)) + inertia  # eq. (13)
    h = -m * j0.link_length * lc * np.sin(th2)  # eq. (16)
    tau_d1 = M12 * a2 + h * w2**2  # eq. (19) with θ̇1 = 0
    scale = np.max(np.abs(tau_d1))
    for N in (1, 20, 100):
        err = np.abs(d[f"tau0_N{N}_Nm"] - tau_d1 / N)
        # Finite-difference acceleration is inexact at the jerk-phase corners only.
        assert np.median(err) < 1e-3 * scale / N and np.max(err) < 0.1 * scale / N, N
    peaks = [np.max(np.abs(d[f"tau0_N{N}_Nm"])) for N in (1, 20, 100)]
    assert peaks[0] > peaks[1] > peaks[2]


def test_table2_dcm_below_scurve_and_scurve_loss(run: tuple[int, Path, float]) -> None:
    _, out, _ = run
    rows = {(r["method"], r["structure"]): r for r in load_rows(out / "table2.csv")}
    for arm in ("DDSCARA", "Reducer"):
        assert float(rows[("DCM", arm)]["total_J"]) < float(rows[("S-curve", arm)]["total_J"]), arm
    # The S-curve loss of the table, re-integrated from the currents of Fig. 9 (eq. 29, trapezoid).
    c = load(out / "fig09_10_currents_paths.csv")
    R = {"ddscara": np.asarray(dd.Robot.paper_ddscara().resistance), "reducer": np.asarray(dd.Robot.paper_reducer(100).resistance)}
    for arm in ("ddscara", "reducer"):
        for meth in ("scurve", "dcm"):
            loss = sum(np.trapezoid(c[f"i{k}_{meth}_{arm}_A"] ** 2 * R[arm][k], c["t_s"]) for k in (0, 1))
            table = float(rows[("S-curve" if meth == "scurve" else "DCM", "DDSCARA" if arm == "ddscara" else "Reducer")]
                          ["total_J"])
            assert loss == pytest.approx(table, rel=2e-2), (arm, meth)
        # Both methods end at B.
        assert c[f"x_dcm_{arm}_m"][-1] == pytest.approx(0.275, abs=1e-6)
        assert c[f"y_dcm_{arm}_m"][-1] == pytest.approx(0.27, abs=1e-6)


def test_dff_lowers_mae(run: tuple[int, Path, float]) -> None:
    _, out, _ = run
    d = load(out / "fig14_dff.csv")
    js = json.loads((out / "fig14_dff.json").read_text())
    assert set(js) >= {"off", "rigid", "elastic", "mae_ratio_off_over_rigid", "mae_ratio_off_over_elastic",
                       "mae_link_ratio_off_over_rigid", "mae_link_ratio_off_over_elastic",
                       "mae_ratio_rigid_over_elastic", "mae_link_ratio_rigid_over_elastic"}
    assert js["elastic"]["feedforward"].startswith("Elastic") and js["rigid"]["feedforward"] == "Rigid"
    during = d["t_s"] < 0.5 - 1e-9  # the 0.4 s move and its 0.1 s rest (the MAE leaves the settle out)
    for key in ("off", "rigid", "elastic"):
        for k in (0, 1):
            # MAE recomputed from the 2 kHz traces; the simulator's uses every 20 kHz tick.
            link = np.degrees(np.mean(np.abs(d[f"link_err{k}_{key}_rad"][during])))
            enc = np.degrees(np.mean(np.abs(d[f"err{k}_{key}_rad"][during])))
            assert js[key]["mae_link_deg"][k] == pytest.approx(link, rel=0.05), (key, k)
            assert js[key]["mae_deg"][k] == pytest.approx(enc, rel=0.05), (key, k)
    for key in ("rigid", "elastic"):
        np.testing.assert_allclose(js[f"mae_ratio_off_over_{key}"],
                                   np.divide(js["off"]["mae_deg"], js[key]["mae_deg"]), rtol=1e-9)
        np.testing.assert_allclose(js[f"mae_link_ratio_off_over_{key}"],
                                   np.divide(js["off"]["mae_link_deg"], js[key]["mae_link_deg"]), rtol=1e-9)
    np.testing.assert_allclose(js["mae_link_ratio_rigid_over_elastic"],
                               np.divide(js["rigid"]["mae_link_deg"], js["elastic"]["mae_link_deg"]), rtol=1e-9)
    # Measured: link side off / elastic x52 / x42, rigid / elastic x33 / x17 (the issue's >= 10x and >= 3x).
    assert np.all(np.asarray(js["mae_link_ratio_off_over_elastic"]) >= 10.0)
    assert np.all(np.asarray(js["mae_link_ratio_rigid_over_elastic"]) >= 3.0)


def _phase_margin(f: np.ndarray, mag_db: np.ndarray, phase_deg: np.ndarray) -> float:
    """Smallest 180° + phase over the 0 dB crossings (all lagging here), phase as written (unwrapped)
    — recomputed here."""
    ks = np.nonzero((mag_db[:-1] > 0) != (mag_db[1:] > 0))[0]
    assert len(ks), "no gain crossover"
    assert np.all(np.abs(np.diff(phase_deg)) < 180.0), "phase is not unwrapped"
    pms = []
    for k in ks:
        w = mag_db[k] / (mag_db[k] - mag_db[k + 1])
        pms.append(180.0 + phase_deg[k] + w * (phase_deg[k + 1] - phase_deg[k]))
    return min(pms)


def test_filters_stabilize_the_elbow(run: tuple[int, Path, float]) -> None:
    """Fig. 13 on the elbow at 47°: unfiltered the loop is unstable (negative phase margin, recomputed
    from the written Bode data, and spectral radius > 1), the low-pass alone does not cure it, the
    scheduled filters do (> 30°, stable at every posture of the sweep)."""
    _, out, _ = run
    d = load(out / "fig13_bode.csv")
    f = d["f_Hz"]
    pm_off = _phase_margin(f, d["mag_no_filters_dB"], d["phase_no_filters_deg"])
    pm_lp = _phase_margin(f, d["mag_low_pass_only_dB"], d["phase_low_pass_only_deg"])
    pm_on = _phase_margin(f, d["mag_filters_dB"], d["phase_filters_deg"])
    assert pm_off < 0 and pm_lp < 0 and pm_on > 30.0, (pm_off, pm_lp, pm_on)
    m = json.loads((out / "fig13_margins.json").read_text())
    assert not m["without_filters"]["stable"] and m["without_filters"]["spectral_radius"] > 1.0
    assert m["with_filters"]["stable"] and m["with_filters"]["phase_margin_deg"] == pytest.approx(pm_on, abs=0.5)
    sweep = m["over_postures"]
    assert sweep["scheduled filters"]["stable_everywhere"] and not sweep["without filters"]["stable_everywhere"]
    assert min(sweep["scheduled filters"]["worst_phase_margin_deg"]) > 30.0
    # The filters lower the elbow's loop gain at its 272 Hz resonance by more than 10 dB.
    k = np.argmin(np.abs(f - 272.0))
    assert d["mag_filters_dB"][k] < d["mag_no_filters_dB"][k] - 10.0


def _interp_logf(f: np.ndarray, y: np.ndarray, fx: float) -> float:
    """y at frequency fx, linear in log f (the grid is log-spaced)."""
    return float(np.interp(math.log10(fx), np.log10(f), y))


def test_every_fig13_margin_follows_from_the_bode_curve(run: tuple[int, Path, float]) -> None:
    """Each loop's margins in fig13_margins.json, recomputed here from fig13_bode.csv: every listed
    crossing is a 0 dB crossing of the written magnitude and no crossing is missing; the phase margin
    is 180° + the written phase at the stated crossover (within 1°), the smallest over the crossings,
    and the crossing-by-crossing margins match too; the gain margin is -|L| [dB] at the -180°
    crossings (negative and at a crossing with |L| > 1 for an unstable loop); no peak sensitivity is
    given for an unstable loop."""
    _, out, _ = run
    d = load(out / "fig13_bode.csv")
    m = json.loads((out / "fig13_margins.json").read_text())
    f = d["f_Hz"]
    for key, col in (("without_filters", "no_filters"), ("low_pass_only", "low_pass_only"), ("with_filters", "filters")):
        e, mag, ph = m[key], d[f"mag_{col}_dB"], d[f"phase_{col}_deg"]
        ks = np.nonzero((mag[:-1] > 0) != (mag[1:] > 0))[0]
        assert len(e["crossings_Hz"]) == len(ks), (key, e["crossings_Hz"], f[ks])
        for k, fx, pmx in zip(ks, e["crossings_Hz"], e["crossing_phase_margins_deg"]):
            assert f[k] <= fx <= f[k + 1], (key, fx)
            phx = _interp_logf(f, ph, fx)
            assert pmx == pytest.approx(180.0 + phx if phx <= 0 else 180.0 - phx, abs=1.0), (key, fx)
        phc = _interp_logf(f, ph, e["crossover_Hz"])
        assert abs(_interp_logf(f, mag, e["crossover_Hz"])) < 0.5, (key, "the crossover is not a 0 dB crossing")
        assert e["phase_margin_deg"] == pytest.approx(180.0 + phc if phc <= 0 else 180.0 - phc, abs=1.0), key
        assert e["phase_margin_deg"] == pytest.approx(min(e["crossing_phase_margins_deg"]), abs=1e-6), key
        assert e["crossover_phase_deg"] == pytest.approx(phc, abs=1.0), key
        # Gain margin: |L| where the written phase crosses -180° (mod 360°).
        lvl = np.floor((ph + 180.0) / 360.0)
        at = []
        for j in np.nonzero(lvl[:-1] != lvl[1:])[0]:
            target = max(lvl[j], lvl[j + 1]) * 360.0 - 180.0
            w = (target - ph[j]) / (ph[j + 1] - ph[j])
            at.append(mag[j] + w * (mag[j + 1] - mag[j]))
        unstable = e["phase_margin_deg"] < 0
        assert unstable == (not e["stable"]), key  # Nyquist agrees with the exact sampled-data verdict here
        cand = [-x for x in at if x > 0] if unstable else [-x for x in at if x < 0]
        gm = e["gain_margin_dB"]
        if not cand:
            assert gm is None, (key, gm)  # ±inf is written as null
        else:
            assert gm == pytest.approx(max(cand) if unstable else min(cand), abs=0.2), (key, gm, at)
        if unstable:
            assert gm is not None and gm < 0, (key, "an unstable loop has a negative gain margin")
            assert e["peak_sensitivity_dB"] is None, key
        else:
            s_db = 20 * np.log10(np.max(1.0 / np.abs(1.0 + 10 ** (mag / 20) * np.exp(1j * np.radians(ph)))))
            assert e["peak_sensitivity_dB"] == pytest.approx(s_db, abs=0.2), key


def test_square_task_dcm_loses_less(run: tuple[int, Path, float]) -> None:
    _, out, _ = run
    R = np.asarray(dd.Robot.paper_ddscara().resistance)
    tms = [0.3, 0.4]
    by = json.loads((out / "square_summary.json").read_text())["by_tm"]
    vib = load_rows(out / "residual_vibration.csv")
    rest = 0.1
    for tm in tms:
        loss = {}
        for meth in ("scurve", "dcm", "dcm_smooth"):
            g = load(out / f"square_log_{meth}_tm{int(round(tm * 1000))}.csv")
            loss[meth] = sum(np.trapezoid(g[f"i{k}_A"] ** 2 * R[k], g["t_s"]) for k in (0, 1))
            # The closed loop tracked the task: the error stays small against the motion.
            span = np.ptp(g["q_ref0_rad"]) + np.ptp(g["q_ref1_rad"])
            assert np.max(np.abs(g["q_ref0_rad"] - g["q0_rad"])) < 0.05 * span
            # Link-side MAE recomputed from the logged link angle (2 kHz trace vs every tick).
            during = g["t_s"] < 4 * (tm + rest) - 1e-9
            for k in (0, 1):
                link = np.degrees(np.mean(np.abs(g[f"q_ref{k}_rad"] - g[f"q_link{k}_rad"])[during]))
                assert by[f"{tm:g}"][f"mae_link_{meth}_deg"][k] == pytest.approx(link, rel=0.05), (meth, tm, k)
            # Residual vibration: the peak link error in each 100 ms rest, bracketed by the maxima over the
            # rest shrunk and grown by 1 ms (the rest's end samples are found from the reference velocity).
            name = {"scurve": "S-curve", "dcm": "DCM", "dcm_smooth": "DCM smooth"}[meth]
            rows = [r for r in vib if r["method"] == name and float(r["tm_s"]) == tm]
            assert len(rows) == 4, (meth, tm)
            for r in rows:
                t0 = int(r["rest"]) * (tm + rest) + tm
                for k in (0, 1):
                    e = np.degrees(np.abs(g[f"q_ref{k}_rad"] - g[f"q_link{k}_rad"]))
                    inner = e[(g["t_s"] >= t0 + 1e-3) & (g["t_s"] <= t0 + rest - 1e-3)].max()
                    outer = e[(g["t_s"] >= t0 - 1e-3) & (g["t_s"] <= t0 + rest + 1e-3)].max()
                    assert inner - 1e-7 <= float(r[f"peak_link_error{k}_deg"]) <= outer + 1e-7, (meth, tm, k)  # CSV digits
        assert loss["dcm"] < loss["scurve"], (tm, loss)
        assert loss["dcm_smooth"] < loss["scurve"], (tm, loss)
    rows = load_rows(out / "fig20_losses.csv")
    for r in rows:
        assert float(r["loss_dcm_J"]) < float(r["loss_scurve_J"])
        assert float(r["loss_dcm_smooth_J"]) < float(r["loss_scurve_J"])


def test_reruns_are_byte_identical(tmp_path: Path) -> None:
    a, b = tmp_path / "a", tmp_path / "b"
    for d in (a, b):
        assert main(["reproduce", "--quick", "--quiet", "--only", "coupling", "table2_scurve", "--out", str(d)]) == 0
    names = sorted(p.name for p in a.iterdir())
    assert names == sorted(p.name for p in b.iterdir()) and "report.html" in names
    for n in names:
        assert (a / n).read_bytes() == (b / n).read_bytes(), n
    assert not [p for p in a.iterdir() if p.name.startswith(".")], "temporary files left behind"


def test_missing_component_fails_loudly(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """A section whose API is absent is an error in the report and a non-zero exit, never a skip."""
    from ddscara import reproduce as rp

    class Without:
        def __init__(self, mod: object, hidden: str) -> None:
            self._m, self._h = mod, hidden

        def __getattr__(self, n: str) -> object:
            if n == self._h:
                raise AttributeError(n)
            return getattr(self._m, n)

    res = rp.run(dd.Robot.paper_ddscara(), tmp_path, rp.Settings.make(quick=True, sections=("coupling", "bode")),
                 quiet=True, dd=Without(dd, "frequency_response"))
    assert not res.ok and [k for k, _ in res.errors] == ["bode"]
    md = (tmp_path / "report.md").read_text(encoding="utf-8")
    assert "**ERROR in Bode plot and filters (Fig. 13):**" in md and "`ddscara.frequency_response`" in md
    assert "ERROR in this run" in (tmp_path / "report.html").read_text(encoding="utf-8")
    assert math.isfinite(res.summary["coupling"]["peak_Nm"]["1"])


def test_run_leaves_the_robot_untouched(tmp_path: Path) -> None:
    """The study derives other arms (N = 20, 100; the reducer arm) from the robot; the robot itself
    must come out unchanged (its parameters and its model)."""
    from ddscara import reproduce as rp

    r = dd.Robot.paper_ddscara()
    before = (r.to_toml(), r.inertia_coefficients, np.asarray(r.ratio).tolist())
    res = rp.run(r, tmp_path, rp.Settings.make(quick=True, sections=("coupling", "table2_scurve")), quiet=True)
    assert res.ok
    assert (r.to_toml(), r.inertia_coefficients, np.asarray(r.ratio).tolist()) == before
