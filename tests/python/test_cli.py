"""Command-line tests: every command, its --help, its outputs checked by independent paths, and
bad input (unreachable point, bad file, wrong units) -> one clear line on stderr, exit status != 0,
no traceback."""
from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import ddscara as dd
from ddscara.cli import main

REPO = Path(__file__).resolve().parents[2]
ROBOT = REPO / "data" / "paper_ddscara.toml"
HAVE_PLANNER = hasattr(dd, "plan_ptp")
HAVE_SIM = all(hasattr(dd, n) for n in ("simulate", "ServoConfig", "PlantConfig", "frequency_response"))
A, B = "0.18,0.10", "0.275,0.27"


def run_cli(capsys: pytest.CaptureFixture[str], *argv: str) -> tuple[int, str, str]:
    """Runs main() in-process and returns (status, stdout, stderr)."""
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def assert_one_line_error(code: int, err: str, *needles: str) -> None:
    """A user error: non-zero status, exactly one stderr line naming the problem, no traceback."""
    assert code != 0
    lines = [ln for ln in err.strip().splitlines() if ln.strip()]
    assert len(lines) == 1, err
    assert "Traceback" not in err
    assert lines[0].startswith("ddscara")
    for n in needles:
        assert n.lower() in lines[0].lower(), (n, lines[0])


# ----------------------------------------------------------------------------- help
@pytest.mark.parametrize("cmd", ["reproduce", "plan", "simulate", "bode", "tune-filters", "defaults"])
def test_help_has_an_example(cmd: str, capsys: pytest.CaptureFixture[str]) -> None:
    assert main([cmd, "--help"]) == 0
    out = capsys.readouterr().out
    assert "examples:" in out and f"ddscara {cmd}" in out


def test_no_command_prints_usage(capsys: pytest.CaptureFixture[str]) -> None:
    code, _, err = run_cli(capsys)
    assert code == 2 and "usage" in err


def test_module_entry_point_and_exit_code() -> None:
    """`python -m ddscara` behaves like the console script (user error -> 2, one line, no traceback)."""
    r = subprocess.run([sys.executable, "-m", "ddscara", "plan", "--from", "1,1", "--to", B, "--tm", "0.4",
                        "--method", "scurve"], capture_output=True, text=True, env=os.environ.copy(), timeout=60)
    assert r.returncode == 2
    assert "Traceback" not in r.stderr and "unreachable" in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1


# ----------------------------------------------------------------------------- plan
def test_plan_scurve_outputs_agree_with_independent_evaluations(tmp_path: Path,
                                                                capsys: pytest.CaptureFixture[str]) -> None:
    traj_csv, pvt_csv, dff_csv = tmp_path / "m.csv", tmp_path / "pvt.csv", tmp_path / "dff.csv"
    code, out, err = run_cli(capsys, "plan", "--from", A, "--to", B, "--tm", "0.4", "--method", "scurve",
                             "--rate", "2000", "--out", str(traj_csv), "--pvt", str(pvt_csv), "--pvt-period", "0.007",
                             "--dff", str(dff_csv), "--json", "--robot", str(ROBOT))
    assert code == 0, err
    info = json.loads(out)
    d = np.genfromtxt(traj_csv, delimiter=",", names=True)
    r = dd.Robot.load(str(ROBOT))
    # End points are A and B (forward kinematics of the written angles, independent of the IK used).
    np.testing.assert_allclose([d["x_m"][0], d["y_m"][0]], [0.18, 0.10], atol=1e-9)
    np.testing.assert_allclose([d["x_m"][-1], d["y_m"][-1]], [0.275, 0.27], atol=1e-9)
    assert d["t_s"][-1] == pytest.approx(0.4) and np.allclose(np.diff(d["t_s"]), 1 / 2000)
    # Loss printed = ∫ (i² R) dt of the written currents (trapezoid on 2 kHz samples, eq. 29).
    R = np.asarray(r.resistance)
    loss = [np.trapezoid(d[f"i{k}_A"] ** 2 * R[k], d["t_s"]) for k in (0, 1)]
    np.testing.assert_allclose(info["copper_loss_J"], loss, rtol=2e-4)
    # RMS and peak agree with the samples.
    np.testing.assert_allclose(info["peak_current_A"], [np.abs(d["i0_A"]).max(), np.abs(d["i1_A"]).max()], rtol=1e-3)
    # DFF table = motor torque / Kt (eq. 25 by another binding, motor_torque of eqs. 21-22).
    f = np.genfromtxt(dff_csv, delimiter=",", names=True)
    q = np.c_[d["q0_rad"], d["q1_rad"]]
    v = np.c_[d["v0_rad_s"], d["v1_rad_s"]]
    a = np.c_[d["a0_rad_s2"], d["a1_rad_s2"]]
    i_ref = np.asarray(r.motor_torque(q, v, a)) / np.asarray(r.torque_constant)
    np.testing.assert_allclose(np.c_[f["i_ff0_A"], f["i_ff1_A"]], i_ref, rtol=1e-6, atol=1e-7)  # CSV keeps 10 digits
    # PVT: a controller's cubic Hermite interpolation (SciPy) of the points reproduces the trajectory.
    from scipy.interpolate import CubicHermiteSpline

    p = np.genfromtxt(pvt_csv, delimiter=",", names=True)
    assert p["t_s"][-1] == pytest.approx(0.4) and p["t_s"][0] == 0.0
    np.testing.assert_allclose(np.cumsum(p["dt_ms"]) / 1e3, p["t_s"], atol=1e-12)
    for k in (0, 1):
        spl = CubicHermiteSpline(p["t_s"], p[f"p{k}_deg"], p[f"v{k}_deg_s"])
        err_deg = np.max(np.abs(spl(d["t_s"]) - np.degrees(d[f"q{k}_rad"])))
        assert err_deg < 1e-3, err_deg
        assert err_deg <= info["pvt_max_interpolation_error_deg"] * 1.5 + 1e-9


def test_plan_accepts_units_and_joint_coordinates(capsys: pytest.CaptureFixture[str]) -> None:
    code, out_m, _ = run_cli(capsys, "plan", "--from", A, "--to", B, "--tm", "0.4", "--method", "scurve", "--json")
    assert code == 0
    code, out_mm, _ = run_cli(capsys, "plan", "--from", "180mm,100mm", "--to", "27.5cm,270mm", "--tm", "0.4",
                              "--method", "scurve", "--json")
    assert code == 0
    a, b = json.loads(out_m), json.loads(out_mm)
    assert a["copper_loss_total_J"] == pytest.approx(b["copper_loss_total_J"], rel=1e-12)
    qa, qb = np.degrees(a["q_start_rad"]), np.degrees(a["q_end_rad"])
    code, out_j, _ = run_cli(capsys, "plan", "--joint", "--from", f"{qa[0]},{qa[1]}", "--to",
                             f"{qb[0]}deg,{np.radians(qb[1])}rad", "--tm", "0.4", "--method", "scurve", "--json")
    assert code == 0
    assert json.loads(out_j)["copper_loss_total_J"] == pytest.approx(a["copper_loss_total_J"], rel=1e-9)


@pytest.mark.skipif(not HAVE_PLANNER, reason="extension built without the planner (ddscara.plan_ptp)")
def test_plan_dcm_beats_scurve(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    code, out, err = run_cli(capsys, "plan", "--from", A, "--to", B, "--tm", "0.4", "--segments", "30", "--json",
                             "--out", str(tmp_path / "dcm.csv"))
    assert code == 0, err
    dcm = json.loads(out)
    code, out, _ = run_cli(capsys, "plan", "--from", A, "--to", B, "--tm", "0.4", "--method", "scurve", "--json")
    sc = json.loads(out)
    assert dcm["copper_loss_total_J"] < sc["copper_loss_total_J"]
    # The planner's own objective and the independent evaluator agree.
    assert dcm["planner_objective_J"] == pytest.approx(dcm["copper_loss_total_J"], rel=2e-2)
    d = np.genfromtxt(tmp_path / "dcm.csv", delimiter=",", names=True)
    np.testing.assert_allclose([d["x_m"][-1], d["y_m"][-1]], [0.275, 0.27], atol=1e-6)


@pytest.mark.skipif(not HAVE_PLANNER, reason="extension built without the planner (ddscara.plan_ptp)")
def test_plan_dcm_infeasible_motion_time(capsys: pytest.CaptureFixture[str]) -> None:
    code, out, err = run_cli(capsys, "plan", "--from", A, "--to", B, "--tm", "0.01")
    assert code == 1
    assert_one_line_error(code, err, "infeasible", "shortest feasible tm")


def test_plan_dcm_without_planner_fails_loudly(capsys: pytest.CaptureFixture[str],
                                              monkeypatch: pytest.MonkeyPatch) -> None:
    """A build without the planner: simulated by hiding plan_ptp from the package."""
    import ddscara

    for mod in (ddscara, ddscara._ddscara):
        if hasattr(mod, "plan_ptp"):
            monkeypatch.delattr(mod, "plan_ptp")
    code, _, err = run_cli(capsys, "plan", "--from", A, "--to", B, "--tm", "0.4")
    assert code == 3
    assert_one_line_error(code, err, "plan_ptp")


# ----------------------------------------------------------------------------- bad input
@pytest.mark.parametrize(
    "argv,needles",
    [
        (["--from", "0.5,0.3", "--to", B], ["unreachable", "outside the workspace"]),
        (["--from", "0.3,-0.3", "--to", B], ["unreachable"]),
        (["--from", "180,100", "--to", B], ["unreachable", "metres"]),  # mm given as m
        (["--from", "30deg,100", "--to", B], ["angle", "lengths"]),  # wrong unit kind
        (["--joint", "--from", "0.1m,20", "--to", "10,20"], ["length", "angles"]),
        (["--from", "0.18furlong,0.1", "--to", B], ["unknown length unit"]),
        (["--joint", "--from", "200,0", "--to", "10,20"], ["joint 0", "limits"]),
        (["--from", "0.18", "--to", B], ["two comma-separated values"]),
        (["--from", "abc,0.1", "--to", B], ["not a number"]),
        (["--from", A, "--to", A], ["same point"]),
    ],
)
def test_plan_bad_points(argv: list[str], needles: list[str], capsys: pytest.CaptureFixture[str]) -> None:
    code, _, err = run_cli(capsys, "plan", *argv, "--tm", "0.4", "--method", "scurve")
    assert code == 2
    assert_one_line_error(code, err, *needles)


@pytest.mark.parametrize(
    "argv,needles",
    [
        (["--tm", "-0.4"], ["--tm", "> 0"]),
        (["--tm", "fast"], ["not a number"]),
        (["--tm", "0.4", "--method", "magic"], ["invalid choice"]),
        (["--tm", "0.4", "--alpha", "0.9", "--beta", "0.5"], ["alpha"]),
        (["--tm", "0.4", "--rate", "0"], ["--rate"]),
    ],
)
def test_plan_bad_options(argv: list[str], needles: list[str], capsys: pytest.CaptureFixture[str]) -> None:
    code, _, err = run_cli(capsys, "plan", "--from", A, "--to", B, "--method", "scurve", *argv)
    assert code == 2
    assert_one_line_error(code, err, *needles)


def test_bad_robot_files(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    missing = tmp_path / "nope.toml"
    code, _, err = run_cli(capsys, "plan", "--from", A, "--to", B, "--tm", "0.4", "--method", "scurve",
                           "--robot", str(missing))
    assert_one_line_error(code, err, "no such file", "nope.toml")
    syntax = tmp_path / "syntax.toml"
    syntax.write_text("[joint0\nratio = 1\n")
    code, _, err = run_cli(capsys, "reproduce", "--robot", str(syntax), "--out", str(tmp_path / "o"))
    assert_one_line_error(code, err, "syntax.toml", "line 1")
    bad_value = tmp_path / "ratio.toml"
    bad_value.write_text('preset = "paper_ddscara"\n[joint0]\nratio = 0.5\n')
    code, _, err = run_cli(capsys, "plan", "--from", A, "--to", B, "--tm", "0.4", "--method", "scurve",
                           "--robot", str(bad_value))
    assert_one_line_error(code, err, "ratio.toml", "joint0.ratio", "0.5", ">= 1")
    typo = tmp_path / "typo.toml"
    typo.write_text('[joint1]\nlink_lenght = 0.2\n')
    code, _, err = run_cli(capsys, "plan", "--from", A, "--to", B, "--tm", "0.4", "--method", "scurve",
                           "--robot", str(typo))
    assert_one_line_error(code, err, "joint1.link_lenght", "unknown key")
    wrong_type = tmp_path / "units.toml"
    wrong_type.write_text('[joint0]\nlink_length = "200 mm"\n')  # units belong in docs, not in values
    code, _, err = run_cli(capsys, "plan", "--from", A, "--to", B, "--tm", "0.4", "--method", "scurve",
                           "--robot", str(wrong_type))
    assert_one_line_error(code, err, "joint0.link_length", "expected a number")
    # No output directory was created by the failed reproduce.
    assert not (tmp_path / "o").exists()


def test_example_robot_file_is_the_paper_platform() -> None:
    """data/paper_ddscara.toml gives every field and loads to the paper preset (compared over the
    complete serialization, so a field added to the format later is compared too)."""
    import tomllib

    def flat(d: dict, prefix: str = "") -> dict:
        out = {}
        for k, v in d.items():
            if isinstance(v, dict):
                out.update(flat(v, f"{prefix}{k}."))
            else:
                out[f"{prefix}{k}"] = v
        return out

    a = flat(tomllib.loads(dd.Robot.load(str(ROBOT)).to_toml()))
    b = flat(tomllib.loads(dd.Robot.paper_ddscara().to_toml()))
    assert a.keys() == b.keys()
    for k in a:
        if isinstance(a[k], (int, float)) and not isinstance(a[k], bool):
            assert a[k] == pytest.approx(b[k], rel=1e-12, abs=1e-15), k
        else:
            assert a[k] == b[k], k
    # The file states every field explicitly: it does not rely on a preset for any value.
    text = ROBOT.read_text()
    assert 'preset = "none"' in text
    given = flat(tomllib.loads(text))
    missing = [k for k in a if k not in given and k != "preset"]
    assert not missing, f"data/paper_ddscara.toml does not set {missing}"


def test_reproduce_unknown_section(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    code, _, err = run_cli(capsys, "reproduce", "--only", "everything", "--out", str(tmp_path))
    assert_one_line_error(code, err, "unknown section", "coupling")


# ----------------------------------------------------------------------------- simulate / bode / tune
@pytest.mark.skipif(not HAVE_SIM, reason="extension built without the servo/simulator")
def test_simulate_square_task(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    code, out, err = run_cli(capsys, "simulate", "--task", "square", "--tm", "0.4", "--out", str(tmp_path / "s"))
    assert code == 0, err
    m = json.loads((tmp_path / "s" / "metrics.json").read_text())
    log = np.genfromtxt(tmp_path / "s" / "log.csv", delimiter=",", names=True)
    # MAE reported = mean |position reference - q| (encoder side; the motor-side reference with the default
    # Elastic feedforward) and mean |q_ref - q_link| (link side) of the written log over the task (independent
    # recomputation, degrees).
    during = log["t_s"] <= m["trajectory_duration_s"]
    for k in (0, 1):
        mae = np.mean(np.abs(log[f"pos_ref{k}_rad"] - log[f"q{k}_rad"])[during]) / (np.pi / 180)
        assert m["mae_deg"][k] == pytest.approx(mae, rel=0.05)
        mae_link = np.mean(np.abs(log[f"q_ref{k}_rad"] - log[f"q_link{k}_rad"])[during]) / (np.pi / 180)
        assert m["mae_link_deg"][k] == pytest.approx(mae_link, rel=0.05)
    assert (tmp_path / "s" / "simulate.png").stat().st_size > 10_000


@pytest.mark.skipif(not HAVE_SIM, reason="extension built without the servo/simulator")
def test_simulate_trajectory_file(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    traj = tmp_path / "move.csv"
    code, _, err = run_cli(capsys, "plan", "--from", A, "--to", B, "--tm", "0.4", "--method", "scurve",
                           "--out", str(traj))
    assert code == 0, err
    code, out, err = run_cli(capsys, "simulate", "--trajectory", str(traj), "--out", str(tmp_path / "s"))
    assert code == 0, err
    m = json.loads((tmp_path / "s" / "metrics.json").read_text())
    assert max(m["mae_deg"]) < 1.0  # a tracked move, not a runaway


def test_simulate_bad_trajectory_file(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    bad = tmp_path / "bad.csv"
    bad.write_text("t_s,q0_rad,q1_rad\n0,0,0\n0.1,zero,0\n")
    code, _, err = run_cli(capsys, "simulate", "--trajectory", str(bad), "--out", str(tmp_path / "s"))
    assert code in (2, 3)
    if code == 2:
        assert_one_line_error(code, err, "bad.csv", "line 3")
    else:
        assert_one_line_error(code, err, "lacks")


@pytest.mark.skipif(not HAVE_SIM or not hasattr(dd, "tune_filters"), reason="extension lacks ddscara.tune_filters")
def test_bode_shows_the_unstable_unfiltered_elbow_and_tune_filters_reproduces_the_preset(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """bode (default: the elbow at 47°): unfiltered the loop is unstable (negative phase margin,
    spectral radius > 1), with the preset's scheduled filters it is stable with > 30° of margin;
    tune-filters from the defaults writes schedules with the same margins."""
    code, out, err = run_cli(capsys, "bode", "--points", "400", "--out", str(tmp_path / "b0"))
    assert code == 0, err
    assert "UNSTABLE" in out
    assert "slowest mode" in out and "ζ = " in out  # issue 13: the slowest closed-loop mode beside the radius
    preset = json.loads((tmp_path / "b0" / "margins.json").read_text())
    assert preset["axis"] == 1
    assert preset["without_filters"]["phase_margin_deg"] < 0 and not preset["without_filters"]["stable"]
    assert preset["without_filters"]["spectral_radius"] > 1.0
    assert preset["with_filters"]["phase_margin_deg"] > 30 and preset["with_filters"]["stable"]
    servo = tmp_path / "servo.toml"
    code, out, err = run_cli(capsys, "tune-filters", "--servo", str(servo))
    assert code == 0, err
    assert "loop stable at every grid posture" in out and "NOT" not in out
    code, _, err = run_cli(capsys, "bode", "--points", "400", "--servo", str(servo), "--out", str(tmp_path / "b1"))
    assert code == 0, err
    tuned = json.loads((tmp_path / "b1" / "margins.json").read_text())
    assert tuned["with_filters"]["phase_margin_deg"] == pytest.approx(preset["with_filters"]["phase_margin_deg"],
                                                                      abs=0.5)
    d = np.genfromtxt(tmp_path / "b1" / "bode.csv", delimiter=",", names=True)
    assert np.all(np.diff(d["f_Hz"]) > 0)


def test_bode_bad_posture(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    code, _, err = run_cli(capsys, "bode", "--theta2", "400", "--out", str(tmp_path))
    assert code in (2, 3)
    assert_one_line_error(code, err, "theta2" if code == 2 else "lacks")


@pytest.mark.skipif(not HAVE_SIM or not hasattr(dd, "tune_filters_detailed"), reason="extension lacks tune_filters_detailed")
def test_tune_filters_refuses_an_unstable_result(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """With every peak below --min-frequency ignored no filter is placed and the unfiltered elbow is
    unstable: nothing is written unless --force."""
    servo = tmp_path / "servo.toml"
    code, _, err = run_cli(capsys, "tune-filters", "--servo", str(servo), "--min-frequency", "5000")
    assert code != 0
    assert_one_line_error(code, err, "NOT stable")
    assert not servo.exists()
    code, _, err = run_cli(capsys, "tune-filters", "--servo", str(servo), "--min-frequency", "5000", "--force")
    assert code == 0, err
    assert servo.is_file()


@pytest.mark.skipif(not HAVE_SIM or not hasattr(dd, "tune_filters"), reason="extension lacks ddscara.tune_filters")
def test_tune_filters_writes_schedule(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    servo = tmp_path / "servo.toml"
    code, out, err = run_cli(capsys, "tune-filters", "--servo", str(servo), "--theta2", "10:130:5")
    assert code == 0, err
    text = servo.read_text()
    assert "theta2" in text
    # The written file loads back and the Bode command accepts it.
    code, _, err = run_cli(capsys, "bode", "--servo", str(servo), "--points", "100", "--out", str(tmp_path / "b"))
    assert code == 0, err


# ----------------------------------------------------------------------------- defaults / config files
HAVE_SERVO = hasattr(dd, "ServoConfig")


@pytest.mark.skipif(not HAVE_SERVO, reason="extension built without the servo (ddscara.ServoConfig)")
def test_defaults_servo_file_round_trips(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from ddscara import config

    f = tmp_path / "servo.toml"
    code, out, err = run_cli(capsys, "defaults", "servo", "--out", str(f))
    assert code == 0, err
    text = f.read_text()
    assert "position_gain" in text and "[[axes.filters.slots]]" in text and "# Kpp [1/s]" in text
    r = dd.Robot.paper_ddscara()
    loaded = config.load_servo(r, f)
    assert config.to_dict(loaded) == config.to_dict(dd.ServoConfig.paper_default(r))
    # A partial file changes only what it names (the second axis here).
    part = tmp_path / "part.toml"
    part.write_text("dff_enabled = false\n[[axes]]\n[[axes]]\nposition_gain = 12.5\n")
    cfg = config.load_servo(r, part)
    assert cfg.dff_enabled is False and cfg.axes[1].position_gain == 12.5
    assert cfg.axes[0].position_gain == dd.ServoConfig.paper_default(r).axes[0].position_gain
    # The schedule written is the schedule read: same filter response at a posture.
    w = np.linspace(50.0, 3000.0, 64)
    a = loaded.axes[0].filters.response(w, 0.8, 20000.0)
    b = dd.ServoConfig.paper_default(r).axes[0].filters.response(w, 0.8, 20000.0)
    np.testing.assert_allclose(a, b, rtol=1e-12)


@pytest.mark.skipif(not HAVE_SERVO, reason="extension built without the servo (ddscara.ServoConfig)")
@pytest.mark.parametrize(
    "text,needles",
    [
        ("dff_enabeld = false\n", ["dff_enabeld", "unknown key"]),
        ("dff_enabled = 1\n", ["dff_enabled", "true or false"]),
        ("[[axes]]\nposition_gain = \"60 1/s\"\n", ["axes[0].position_gain", "expected a number"]),
        ("[[axes]]\n[[axes]]\n[[axes]]\n", ["axes", "at most 2"]),
        ("current_loop_rate = \n", ["servo.toml"]),
    ],
)
def test_bad_servo_files(text: str, needles: list[str], tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    f = tmp_path / "servo.toml"
    f.write_text(text)
    code, _, err = run_cli(capsys, "bode", "--servo", str(f), "--out", str(tmp_path / "b"))
    assert code in (2, 3)
    if code == 2:
        assert_one_line_error(code, err, *needles)
    else:  # the simulator is not built; the servo file is then checked through the Python API
        from ddscara import config

        with pytest.raises(ValueError) as e:
            config.load_servo(dd.Robot.paper_ddscara(), f)
        for n in needles:
            assert n.lower() in str(e.value).lower()


def test_defaults_robot_is_the_robot_file(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    code, out, _ = run_cli(capsys, "defaults", "robot")
    assert code == 0
    f = tmp_path / "r.toml"
    f.write_text(out)
    np.testing.assert_allclose(dd.Robot.load(str(f)).inertia_coefficients, dd.Robot.paper_ddscara().inertia_coefficients,
                               rtol=1e-15)


@pytest.mark.skipif(not HAVE_PLANNER, reason="extension built without the planner (ddscara.CollocationTrajectory)")
def test_trajectory_file_replays_the_planned_move(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """`simulate --trajectory` plays the file as the cubic Hermite interpolant of its samples: it
    passes through the S-curve (closed form) between samples and carries the same copper loss."""
    from ddscara.commands import read_trajectory_csv, trajectory_from_samples

    f = tmp_path / "m.csv"
    code, out, _ = run_cli(capsys, "plan", "--from", A, "--to", B, "--tm", "0.4", "--method", "scurve", "--out", str(f),
                           "--json")
    assert code == 0
    r = dd.Robot.paper_ddscara()
    tr = trajectory_from_samples(dd, r, read_trajectory_csv(str(f)))
    ref = dd.scurve(r.inverse_kinematics([0.18, 0.10]), r.inverse_kinematics([0.275, 0.27]), 0.4)
    t = np.linspace(0.0, 0.4, 977)  # off the 1 kHz sample grid
    np.testing.assert_allclose(tr.sample(t)[0], ref.sample(t)[0], atol=1e-8)
    assert float(np.sum(dd.copper_loss(r, tr))) == pytest.approx(json.loads(out)["copper_loss_total_J"], rel=1e-6)
    bad = tmp_path / "gap.csv"
    bad.write_text(f.read_text().replace("\n0.001,", "\n0.0015,", 1))
    code, _, err = run_cli(capsys, "simulate", "--trajectory", str(bad), "--out", str(tmp_path / "s"))
    assert_one_line_error(code, err, "uniformly spaced")


@pytest.mark.skipif(not HAVE_SIM, reason="extension built without the servo/simulator")
def test_example_servo_and_plant_files_are_the_paper_defaults() -> None:
    """data/servo_paper.toml and data/plant_paper.toml load, validate, and equal the paper defaults
    (if this fails after a retuning: `ddscara defaults servo --out data/servo_paper.toml` and
    `ddscara defaults plant --out data/plant_paper.toml`)."""
    from ddscara import config

    r = dd.Robot.load(str(ROBOT))
    servo = config.load_servo(r, REPO / "data" / "servo_paper.toml")
    plant = config.load_plant(r, REPO / "data" / "plant_paper.toml")
    servo.validate()
    plant.validate()
    assert config.to_dict(servo) == config.to_dict(dd.ServoConfig.paper_default(r)), "regenerate data/servo_paper.toml"
    assert config.to_dict(plant) == config.to_dict(dd.PlantConfig.paper_default(r)), "regenerate data/plant_paper.toml"


@pytest.mark.skipif(not HAVE_SIM, reason="extension built without the servo/simulator")
def test_bad_plant_file(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    f = tmp_path / "plant.toml"
    f.write_text("[[joints]]\nstiffness = -5.0\n")
    code, _, err = run_cli(capsys, "bode", "--plant", str(f), "--out", str(tmp_path / "b"))
    assert_one_line_error(code, err, "stiffness", "-5", "> 0")
