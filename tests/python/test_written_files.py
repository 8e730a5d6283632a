"""What the command line writes and prints says what happened, in the terms of the file or the run:

* servo / plant TOML files (``ddscara defaults``, ``ddscara tune-filters``) carry comments written for
  the file, not the Python API's docstrings (no "live references", no "assign ... back", Python
  booleans or numpy shapes), and load back to the same configuration;
* ``ddscara simulate`` of a bare ``plan`` output says how many samples came in, how long the settle
  was and how many samples it logged, and the logged DFF current through the settle is the end
  point's at rest (τ(q_end, 0, 0) / Kt, recomputed here from the model), not the last sample's.
"""
from __future__ import annotations

import csv
import re
from pathlib import Path

import numpy as np
import pytest

import ddscara as dd
from ddscara.cli import main

API_WORDS = re.compile(r"live reference|assign|a copy|tuple|\(2,\)|\(self|CurrentInput\.", re.I)
PY_BOOL = re.compile(r"\bTrue\b|\bFalse\b")  # case matters: TOML writes true / false


def run(capsys: pytest.CaptureFixture[str], *argv: str) -> tuple[int, str]:
    code = main(list(argv))
    return code, capsys.readouterr().out


def comments(text: str) -> list[str]:
    return [ln.split("#", 1)[1] for ln in text.splitlines() if "#" in ln and not ln.lstrip().startswith("#")]


@pytest.mark.parametrize("what", ["servo", "plant"])
def test_defaults_comments_are_written_for_the_file(what: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / f"{what}.toml"
    code, _ = run(capsys, "defaults", what, "--out", str(out))
    assert code == 0
    text = out.read_text()
    cs = comments(text)
    assert len(cs) > 10
    bad = [c for c in cs if API_WORDS.search(c) or PY_BOOL.search(c)]
    assert not bad, bad
    if what == "servo":
        assert any("one table per axis" in c for c in cs)
        # The file loads back (comments and all) to the defaults.
        from ddscara import config as cfgmod  # noqa: PLC0415

        robot = dd.Robot.paper_ddscara()
        back = cfgmod.load_servo(robot, out)
        assert cfgmod.config_toml(back) == cfgmod.config_toml(dd.ServoConfig.paper_default(robot))


@pytest.mark.skipif(not hasattr(dd, "simulate"), reason="extension lacks ddscara.simulate")
def test_simulate_of_a_plan_says_what_it_did(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    move = tmp_path / "move.csv"
    code, _ = run(capsys, "plan", "--from", "0.18,0.10", "--to", "0.275,0.27", "--tm", "0.35", "--out", str(move))
    assert code == 0
    with open(move, newline="") as f:
        rows = list(csv.DictReader(f))
    n_in, T = len(rows), float(rows[-1]["t_s"])
    code, out = run(capsys, "simulate", "--trajectory", str(move), "--out", str(tmp_path / "sim"))
    assert code == 0
    with open(tmp_path / "sim" / "log.csv", newline="") as f:
        log = list(csv.DictReader(f))
    t = np.array([float(r["t_s"]) for r in log])
    settle = t[-1] - T
    assert f"input {n_in} samples, {T:.3f} s" in out, out
    assert f"{settle:.3f} s settle" in out and f"logged {len(log)} samples" in out, out
    assert settle > 0.1  # the simulator's default settle (0.2 s)
    # Through the settle the reference holds the end point at rest (q_ref = q_end, v = a = 0), although the
    # trajectory may end with a != 0. The default (elastic) DFF current is then the rest current of eq. (25)
    # (q_end, v = 0, a = 0, from the model here) plus its model's base ringing (20 Hz, ζ = 0.03: measured
    # ±1.2 A about a mean within 0.1 A of the rest current); it is not held at the last sample's a.
    robot = dd.Robot.paper_ddscara()
    q_end = np.array([[float(rows[-1]["q0_rad"]), float(rows[-1]["q1_rad"])]])
    i_rest = np.asarray(robot.feedforward_current(q_end, np.zeros((1, 2)), np.zeros((1, 2))))[0]
    late = t > T + 0.01
    qref = np.c_[[float(r["q_ref0_rad"]) for r in log], [float(r["q_ref1_rad"]) for r in log]][late]
    np.testing.assert_allclose(qref, np.broadcast_to(q_end[0], qref.shape), atol=1e-9)
    iff = np.c_[[float(r["i_ff0_A"]) for r in log], [float(r["i_ff1_A"]) for r in log]][late]
    np.testing.assert_allclose(iff.mean(axis=0), i_rest, atol=0.25)
    a_end = np.array([float(rows[-1]["a0_rad_s2"]), float(rows[-1]["a1_rad_s2"])])
    i_last = np.asarray(robot.feedforward_current(q_end, np.zeros((1, 2)), a_end[None, :]))[0]
    if np.max(np.abs(i_last - i_rest)) > 1.0:  # holding the last sample would have given this one
        assert np.max(np.abs(iff.mean(axis=0) - i_last)) > 0.5
