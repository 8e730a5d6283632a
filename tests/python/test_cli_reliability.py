"""Reliability of the command line (issue 10): output caps, Ctrl-C, interrupted reports, limits of the
S-curve, one-line errors for bad input, section dependencies, and fuzzing of the file readers and the
argument parser."""
from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
import tracemalloc
from pathlib import Path

import numpy as np
import pytest

import ddscara as dd
from ddscara import caps
from ddscara import reproduce as rp
from ddscara.cli import main
from ddscara.commands import time_grid

from test_cli import A, B, HAVE_PLANNER, HAVE_SIM, assert_one_line_error, run_cli

REPO = Path(__file__).resolve().parents[2]


def _env() -> dict[str, str]:
    env = os.environ.copy()
    env["DDSCARA_NO_PROGRESS"] = "1"
    return env


def _stray(folder: Path) -> list[str]:
    """Temporaries of the atomic writers and of the report's staging folder under ``folder``."""
    return sorted(str(p.relative_to(folder)) for p in folder.rglob("*")
                  if p.name.endswith(".tmp") or ".partial-" in p.name or ".old-" in p.name)


# ----------------------------------------------------------------------------- output caps
def test_cap_count_is_the_allocated_length() -> None:
    """caps.samples predicts the length of the grid the commands allocate, without allocating it."""
    for tm, rate in [(0.4, 1000.0), (0.4001, 1000.0), (1.0, 3.0), (0.3, 1e-3), (2.5, 997.0), (1e-3, 1e4)]:
        assert caps.samples(tm, rate) == len(time_grid(tm, rate)), (tm, rate)
    assert caps.samples(1e300, 1e300) > caps.MAX_TRAJECTORY_SAMPLES


@pytest.mark.parametrize(
    "argv,needles",
    [
        (["plan", "--from", A, "--to", B, "--method", "scurve", "--tm", "1e6"], ["--tm 1e+06 s", "1000000"]),
        (["plan", "--from", A, "--to", B, "--method", "scurve", "--tm", "0.4", "--rate", "1e9"],
         ["--rate 1e+09 Hz", "1000000"]),
        (["plan", "--from", A, "--to", B, "--method", "scurve", "--tm", "0.4", "--pvt", "p.csv",
          "--pvt-period", "1e-9"], ["--pvt-period 1e-09 s", "100000"]),
        (["plan", "--from", A, "--to", B, "--tm", "0.4", "--segments", "10000000"], ["--segments 10000000", "1000"]),
        (["simulate", "--task", "square", "--tm", "1e6"], ["--tm 1e+06 s", "simulated time", "300"]),
        (["simulate", "--task", "square", "--segments", "99999999", "--method", "dcm"], ["--segments", "1000"]),
        (["bode", "--points", "1000000000"], ["--points 1000000000", "100000"]),
        (["tune-filters", "--servo", "s.toml", "--theta2", "0:100:100000000"], ["--theta2", "postures", "16"]),
        (["reproduce", "--tm", "1e6", "--out", "r"], ["--tm 1e+06 s", "300"]),
        (["reproduce", "--segments", "50000", "--out", "r"], ["--segments 50000", "1000"]),
    ],
)
def test_output_sizes_are_capped_before_allocating(argv: list[str], needles: list[str], tmp_path: Path,
                                                   monkeypatch: pytest.MonkeyPatch,
                                                   capsys: pytest.CaptureFixture[str]) -> None:
    """Every option that sets an output's length is checked against its documented cap: one line
    naming the option, the value and the cap, exit 2, and less than 50 MB allocated on the way."""
    monkeypatch.chdir(tmp_path)
    tracemalloc.start()
    try:
        t0 = time.monotonic()
        code, _, err = run_cli(capsys, *argv)
        seconds = time.monotonic() - t0
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert code == 2
    assert_one_line_error(code, err, "above the cap", *needles)
    assert peak < 50e6, f"{peak / 1e6:.0f} MB allocated before the check"
    assert seconds < 10.0
    assert not any(tmp_path.iterdir()), "nothing is written"


def test_simulate_trajectory_file_duration_is_capped(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    f = tmp_path / "long.csv"
    cols = "t_s,q0_rad,q1_rad,v0_rad_s,v1_rad_s,a0_rad_s2,a1_rad_s2\n"
    f.write_text(cols + "".join(f"{t},0,1,0,0,0,0\n" for t in (0.0, 1e6, 2e6)))
    code, _, err = run_cli(capsys, "simulate", "--trajectory", str(f), "--out", str(tmp_path / "s"))
    assert_one_line_error(code, err, "--trajectory", "long.csv", "simulated time", "above the cap of 300")
    assert code == 2
    big = tmp_path / "big.csv"
    with open(big, "wb") as fh:  # sparse: no disk used
        fh.write(cols.encode())
        fh.truncate(caps.MAX_TRAJECTORY_FILE_BYTES + 1)
    tracemalloc.start()
    try:
        code, _, err = run_cli(capsys, "simulate", "--trajectory", str(big), "--out", str(tmp_path / "s"))
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert_one_line_error(code, err, "--trajectory", "big.csv", "bytes", f"above the cap of {caps.MAX_TRAJECTORY_FILE_BYTES}")
    assert peak < 50e6


# ----------------------------------------------------------------------------- S-curve limits
def test_scurve_over_the_limits_is_an_error_naming_the_limit(capsys: pytest.CaptureFixture[str]) -> None:
    """tm = 0.02 s needs about 1000 A from 30 A drives: exit 1 naming the limits and the shortest
    tm that fits; --allow-over-limit writes it with a warning. The suggested tm is checked against
    an independent evaluation of the currents (eq. 25) and torques of the S-curve."""
    robot = dd.Robot.load(str(REPO / "data" / "paper_ddscara.toml"))
    code, out, err = run_cli(capsys, "plan", "--from", A, "--to", B, "--tm", "0.02", "--method", "scurve")
    assert code == 1 and out == ""
    assert_one_line_error(code, err, "exceeds", "joints[0].peak_current = 30 A", "torque_limit", "--allow-over-limit")
    tmin = float(err.split("from tm = ")[1].split(" s")[0])
    code, out, err = run_cli(capsys, "plan", "--from", A, "--to", B, "--tm", "0.02", "--method", "scurve",
                             "--allow-over-limit", "--json")
    assert code == 0
    assert "warning" in err and "peak_current" in err and len(err.strip().splitlines()) == 1
    info = json.loads(out)
    peak = np.asarray(info["peak_current_A"])
    lim = np.array([j.peak_current for j in robot.params.joints])
    assert np.any(peak > 10 * lim)
    assert any("peak_current" in m for m in info["limits_exceeded"])

    q0 = robot.inverse_kinematics(np.array([0.18, 0.10]), 1)
    q1 = robot.inverse_kinematics(np.array([0.275, 0.27]), 1)

    def worst_ratio(tm: float) -> float:
        tr = dd.Trajectory(dd.scurve(q0, q1, tm, alpha=0.2, beta=0.2))
        t = np.linspace(0.0, tm, 40001)
        q, v, a = (np.asarray(x) for x in tr.sample(t))
        i = np.abs(np.asarray(robot.feedforward_current(q, v, a))).max(axis=0)
        tau = np.abs(np.asarray(robot.motor_torque(q, v, a))).max(axis=0)
        return float(max(np.max(i / lim), np.max(tau / [j.torque_limit for j in robot.params.joints])))

    assert worst_ratio(tmin * 1.01) <= 1.0 < worst_ratio(tmin * 0.99)
    code, _, err = run_cli(capsys, "plan", "--from", A, "--to", B, "--tm", f"{tmin * 1.01}", "--method", "scurve")
    assert code == 0 and err == ""


# ----------------------------------------------------------------------------- clear errors
@pytest.mark.skipif(not (HAVE_SIM and HAVE_PLANNER), reason="extension lacks the planner or the simulator")
def test_simulate_square_dcm_infeasible_is_one_line(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    code, _, err = run_cli(capsys, "simulate", "--task", "square", "--tm", "0.05", "--method", "dcm",
                           "--segments", "10", "--out", str(tmp_path / "s"))
    assert code == 1
    assert_one_line_error(code, err, "tm = 0.05")
    assert not (tmp_path / "s").exists()


@pytest.mark.parametrize(
    "argv,option",
    [
        (["plan", "--from", A, "--to", B, "--tm", "0.4", "--method", "scurve", "--alpha", "a"], "--alpha"),
        (["plan", "--from", A, "--to", B, "--tm", "0.4", "--method", "scurve", "--beta", "nan"], "--beta"),
        (["plan", "--from", A, "--to", B, "--tm", "a"], "--tm"),
        (["plan", "--from", A, "--to", B, "--tm", "0.4", "--rate", "inf"], "--rate"),
        (["bode", "--theta2", "a"], "--theta2"),
        (["bode", "--theta2", "nan"], "--theta2"),
        (["bode", "--points", "a"], "--points"),
        (["tune-filters", "--servo", "x.toml", "--min-frequency", "a"], "--min-frequency"),
        (["tune-filters", "--servo", "x.toml", "--min-frequency", "nan"], "--min-frequency"),
        (["reproduce", "--tm", "0.3", "a"], "--tm"),
        (["simulate", "--task", "square", "--tm", "a"], "--tm"),
    ],
)
def test_bad_numbers_name_the_option(argv: list[str], option: str, tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                     capsys: pytest.CaptureFixture[str]) -> None:
    monkeypatch.chdir(tmp_path)
    code, _, err = run_cli(capsys, *argv)
    assert code == 2
    assert_one_line_error(code, err, option)


@pytest.mark.skipif(not HAVE_SIM, reason="extension built without the servo/simulator")
@pytest.mark.parametrize("text,needles", [
    ('current_offset = ["a", 0.0]', ["current_offset", '"a"', "expected 2 numbers"]),
    ("current_offset = [nan, 0.0]", ["current_offset", "finite"]),
    ('current_offset = "x"', ["current_offset", "expected 2 numbers"]),
])
def test_bad_array_in_a_config_file_names_the_key(text: str, needles: list[str], tmp_path: Path,
                                                  capsys: pytest.CaptureFixture[str]) -> None:
    """'could not convert string to float' named neither the file nor the key."""
    f = tmp_path / "plant.toml"
    f.write_text(text + "\n")
    code, _, err = run_cli(capsys, "bode", "--plant", str(f), "--out", str(tmp_path / "b"))
    assert code == 2
    assert_one_line_error(code, err, "plant.toml", *needles)
    assert "could not convert" not in err


@pytest.mark.parametrize(
    "argv",
    [
        ["plan", "--from", A, "--to", B, "--tm", "0.4", "--method", "scurve", "--out", "/proc/x"],
        ["plan", "--from", A, "--to", B, "--tm", "0.4", "--method", "scurve", "--pvt", "/proc/x"],
        ["defaults", "robot", "--out", "/proc/x"],
        ["defaults", "robot", "--out", "/proc/self/nonexistent/x"],
    ],
)
def test_unwritable_output_names_the_given_path(argv: list[str], capsys: pytest.CaptureFixture[str]) -> None:
    code, _, err = run_cli(capsys, *argv)
    assert code == 2
    given = argv[argv.index("--out") + 1] if "--out" in argv else argv[argv.index("--pvt") + 1]
    assert_one_line_error(code, err, f"cannot write {given}")
    assert ".tmp" not in err and "Errno" not in err


# ----------------------------------------------------------------------------- reproduce
def test_reproduce_only_runs_what_a_section_needs(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert rp.with_needs(["table2_dcm"]) == ("table2_scurve", "table2_dcm")
    assert rp.with_needs(["square", "coupling"]) == ("coupling", "square")
    if not HAVE_PLANNER:
        pytest.skip("extension built without the planner")
    out = tmp_path / "r"
    code, _, err = run_cli(capsys, "reproduce", "--quick", "--quiet", "--only", "table2_dcm", "--out", str(out))
    assert code == 0, err
    s = json.loads((out / "summary.json").read_text())
    assert s["ok"] and s["sections"] == ["table2_scurve", "table2_dcm"]
    assert s["table2_dcm"]["DDSCARA"]["dcm_total_J"] < s["table2_scurve"]["DDSCARA"]["total_J"]


def _umask() -> int:
    m = os.umask(0)
    os.umask(m)
    return m


def _snapshot(folder: Path) -> dict[str, bytes]:
    return {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


def _other_robot_file(tmp_path: Path) -> Path:
    """The example robot with a heavier elbow link (so every file of a run differs)."""
    text = (REPO / "data" / "paper_ddscara.toml").read_text()
    assert "link_mass = 0.73 " in text
    f = tmp_path / "heavier.toml"
    f.write_text(text.replace("link_mass = 0.73 ", "link_mass = 0.93 ", 1))
    return f


def _other_robot(tmp_path: Path) -> "dd.Robot":
    return dd.Robot.load(str(_other_robot_file(tmp_path)))


def test_interrupted_reproduce_leaves_the_previous_report(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """A Ctrl-C in the middle of a run (after it wrote files) leaves the previous report folder
    byte for byte, and no staging folder; a complete run then replaces it without old leftovers,
    keeping files of other origin."""
    out = tmp_path / "report"
    robot = dd.Robot.paper_ddscara()
    res = rp.run(robot, out, rp.Settings.make(quick=True, sections=("coupling",)), quiet=True)
    assert res.ok and res.report_md == out / "report.md"
    (out / "my_notes.txt").write_text("mine")
    before = _snapshot(out)
    assert "coupling.json" in before and "manifest.json" in before
    assert ".partial-" not in before["report.md"].decode() + before["report.html"].decode()
    assert out.stat().st_mode & 0o777 == 0o777 & ~_umask()

    def interrupted(ctx: rp.Context, rep: rp.Report) -> None:
        (ctx.path("half.csv")).write_text("1,2\n")
        raise KeyboardInterrupt

    other = _other_robot(tmp_path)  # a different robot_used.toml
    monkeypatch.setattr(rp, "SECTIONS", [("coupling", "Coupling", rp.section_coupling),
                                         ("table2_scurve", "interrupted", interrupted)])
    with pytest.raises(KeyboardInterrupt):
        rp.run(other, out, rp.Settings.make(quick=True, sections=("coupling", "table2_scurve")), quiet=True)
    assert _snapshot(out) == before
    assert _stray(tmp_path) == []
    monkeypatch.undo()

    res = rp.run(other, out, rp.Settings.make(quick=True, sections=("table2_scurve",)), quiet=True)
    assert res.ok
    after = _snapshot(out)
    assert "coupling.json" not in after, "files of the previous run are not mixed in"
    assert after["my_notes.txt"] == b"mine" and "table2_scurve.csv" in after
    assert json.loads(after["manifest.json"])["files"] == sorted(set(after) - {"manifest.json", "my_notes.txt"})
    assert _stray(tmp_path) == []


def _interrupt(argv: list[str], cwd: Path, after: float, started=None) -> tuple[int, float, str]:
    """Starts ``python -m ddscara argv``, sends SIGINT after ``after`` s (counted from when ``started()``
    first returns true, if given: a sign that the command has reached its long phase); (status, s to
    exit, stderr)."""
    p = subprocess.Popen([sys.executable, "-m", "ddscara", *argv], cwd=cwd, env=_env(), stdout=subprocess.PIPE,
                         stderr=subprocess.PIPE, text=True)
    if started is not None:
        deadline = time.monotonic() + 60.0
        while not started() and p.poll() is None and time.monotonic() < deadline:
            time.sleep(0.02)
    time.sleep(after)
    assert p.poll() is None, "the command ended before the interrupt: make it longer"
    t0 = time.monotonic()
    p.send_signal(signal.SIGINT)
    try:
        _, err = p.communicate(timeout=30)
    except subprocess.TimeoutExpired:
        p.kill()
        p.communicate()
        raise
    return p.returncode, time.monotonic() - t0, err


@pytest.mark.skipif(not HAVE_SIM, reason="extension built without the servo/simulator")
def test_sigint_stops_a_long_simulation_within_a_second(tmp_path: Path) -> None:
    """Ctrl-C during a long closed-loop simulation (inside the extension): exit 130 within 1.5 s, one
    line on stderr, and no file of the run (no log, no temporary)."""
    code, seconds, err = _interrupt(["simulate", "--task", "square", "--tm", "60", "--out", "sim"], tmp_path, 4.0)
    assert code == 130, err
    assert seconds < 1.5
    assert err.strip().endswith("interrupted") and "Traceback" not in err
    assert not (tmp_path / "sim").exists() and _stray(tmp_path) == []


def test_sigint_while_writing_a_large_table(tmp_path: Path) -> None:
    """Ctrl-C while a large trajectory table is formatted and written (pure Python): exit 130 within
    1.5 s and neither the file nor a temporary beside it."""
    code, seconds, err = _interrupt(["plan", "--from", A, "--to", B, "--tm", "999", "--method", "scurve",
                                     "--allow-over-limit", "--out", "big.csv"], tmp_path, 4.0)
    assert code == 130, err
    assert seconds < 1.5
    assert not (tmp_path / "big.csv").exists() and _stray(tmp_path) == []


def test_sigint_during_reproduce_keeps_the_previous_report(tmp_path: Path) -> None:
    """A real Ctrl-C in the middle of `reproduce` (the square task: planner and simulator calls, which
    release the GIL): exit 130 within 1.5 s, the previous folder intact. (The bode section's
    frequency-response and tuner calls hold the GIL; they stop within a second once the extension
    polls for signals in those loops.)"""
    out = tmp_path / "r"
    assert main(["reproduce", "--quick", "--quiet", "--only", "coupling", "--out", str(out)]) == 0
    before = _snapshot(out)
    robot = _other_robot_file(tmp_path)
    code, seconds, err = _interrupt(["reproduce", "--quick", "--quiet", "--only", "square", "--robot", str(robot),
                                     "--out", str(out)], tmp_path, 0.5,
                                    started=lambda: any(tmp_path.glob(".r.partial-*")))
    assert code == 130, err
    assert seconds < 1.5
    assert _snapshot(out) == before
    assert _stray(tmp_path) == []


def test_report_into_the_working_directory_and_through_a_link(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """`--out .` and a --out that is a symbolic link: the files land in the folder itself (it is not
    swapped away from under the shell or the link), files of other origin stay, stale run files go."""
    robot = dd.Robot.paper_ddscara()
    work = tmp_path / "work"
    work.mkdir()
    (work / "mine.txt").write_text("mine")
    monkeypatch.chdir(work)
    assert rp.run(robot, Path("."), rp.Settings.make(quick=True, sections=("coupling",)), quiet=True).ok
    assert (work / "coupling.json").is_file() and (work / "mine.txt").read_text() == "mine"
    real = tmp_path / "real"
    real.mkdir()
    link = tmp_path / "link"
    link.symlink_to(real, target_is_directory=True)
    for sections in (("coupling",), ("table2_scurve",)):
        assert rp.run(robot, link, rp.Settings.make(quick=True, sections=sections), quiet=True).ok
    assert link.is_symlink()
    files = sorted(p.name for p in real.iterdir())
    assert "table2_scurve.csv" in files and "coupling.json" not in files
    assert _stray(tmp_path) == []


def test_deferred_holds_an_interrupt_until_the_block_ends() -> None:
    """Under the CLI's guard, a SIGINT inside `deferred()` lets the block finish, then interrupts."""
    from ddscara import interrupt

    done = []
    before = signal.getsignal(signal.SIGINT)
    with pytest.raises(KeyboardInterrupt):
        with interrupt.cli_guard():
            with interrupt.deferred():
                os.kill(os.getpid(), signal.SIGINT)
                time.sleep(0.05)  # the handler has run by now (pending), the block goes on
                done.append("renamed")
            done.append("after")  # not reached: the interrupt is raised when the block ends
    assert done == ["renamed"]
    assert signal.getsignal(signal.SIGINT) is before, "the guard restored the handler"
    assert signal.set_wakeup_fd(-1) == -1, "the guard restored the wakeup fd"
