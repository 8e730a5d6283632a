"""Free final time and the loss–time front (issue 14 item 4): dd.loss_time_front, plan_ptp(tm=None,
loss_budget=...), and ddscara.front (the ``plan --front`` output)."""
from __future__ import annotations

import argparse
import json

import numpy as np
import pytest

import ddscara as dd
from ddscara import front

SEGMENTS = 30


@pytest.fixture
def table2(robot):
    return robot.inverse_kinematics((0.18, 0.10), 1), robot.inverse_kinematics((0.275, 0.27), 1)


def test_front_is_monotone_matches_cold_plans_and_lies_below_the_scurve(robot, table2):
    qa, qb = table2
    f = dd.loss_time_front(robot, qa, qb, (0.3, 0.7), 5, segments=SEGMENTS)
    tm, loss, sl = np.asarray(f.tm), np.asarray(f.loss), np.asarray(f.scurve_loss)
    assert np.allclose(tm, np.linspace(0.3, 0.7, 5))
    assert all(f.ok)
    assert np.all(np.diff(loss) < 0), loss                 # loss decreasing in tm
    assert np.all(sl > loss * 1.2), (sl, loss)              # the S-curve curve above the DCM's
    assert np.all(np.diff(sl) < 0)
    assert "newton_warm" in f.paths                         # warm-started along tm
    for k in range(5):
        cold = dd.plan_ptp(robot, qa, qb, float(tm[k]), segments=SEGMENTS)
        assert cold.ok
        assert loss[k] == pytest.approx(cold.loss, rel=1e-7), (k, f.paths[k], cold.path)
        assert np.allclose(np.asarray(f.loss_per_axis)[k], cold.loss_per_axis, rtol=1e-6)
        # The S-curve figure is the copper-loss integration of Table 5's profile (C++ with the planner's
        # tanh Coulomb width 0.1 rad/s; Python's dd.copper_loss uses the exact sign: they differ by the
        # smoothing, 1e-3 at 0.3 s to 5e-3 at 0.7 s where friction's share is larger).
        s = dd.scurve(qa, qb, float(tm[k]), alpha=0.2, beta=0.2)
        assert sl[k] == pytest.approx(float(np.sum(dd.copper_loss(robot, dd.Trajectory(s)))), rel=1e-2)


def test_front_sizes_are_capped_and_checked(robot, table2):
    qa, qb = table2
    with pytest.raises(dd.ConfigError, match=r"points = 201 is invalid: must be in \[1, 200\]"):
        dd.loss_time_front(robot, qa, qb, (0.3, 0.7), dd.MAX_FRONT_POINTS + 1)
    with pytest.raises(dd.ConfigError, match=r"tm_range\[1\] = 0.2 is invalid"):
        dd.loss_time_front(robot, qa, qb, (0.3, 0.2), 4)
    with pytest.raises(dd.ConfigError, match=r"tm_range\[0\] = 0 is invalid"):
        dd.loss_time_front(robot, qa, qb, (0.0, 0.2), 4)


def test_free_final_time_meets_the_budget_and_a_shorter_tm_exceeds_it(robot, table2):
    qa, qb = table2
    at04 = dd.plan_ptp(robot, qa, qb, 0.4, segments=SEGMENTS)
    budget = 1.5 * at04.loss  # so the answer is a bit below 0.4 s (J ∝ tm^-3: about 0.35 s)
    rel = 1e-3
    p = dd.plan_ptp(robot, qa, qb, tm=None, loss_budget=budget, segments=SEGMENTS, budget_rel_tol=rel)
    assert p.ok, p.message
    assert 0.3 < p.tm < 0.4
    assert p.loss <= budget
    shorter = dd.plan_ptp(robot, qa, qb, p.tm / (1 + 2 * rel), segments=SEGMENTS)
    assert shorter.ok and shorter.loss > budget
    cold = dd.plan_ptp(robot, qa, qb, p.tm, segments=SEGMENTS)  # the returned plan is the cold optimum there
    assert p.loss == pytest.approx(cold.loss, rel=1e-7)


def test_free_final_time_bad_input(robot, table2):
    qa, qb = table2
    with pytest.raises(dd.ConfigError, match="exactly one of them"):
        dd.plan_ptp(robot, qa, qb)
    with pytest.raises(dd.ConfigError, match="exactly one of them"):
        dd.plan_ptp(robot, qa, qb, 0.4, loss_budget=1.0)
    with pytest.raises(dd.ConfigError, match=r"loss_budget = -1 is invalid: must be > 0 J"):
        dd.plan_ptp(robot, qa, qb, tm=None, loss_budget=-1.0)
    with pytest.raises(dd.ConfigError, match="zero length"):
        dd.plan_ptp(robot, qa, qa, tm=None, loss_budget=1.0)


def test_front_command_prints_and_writes_atomically(robot, table2, tmp_path, capsys):
    qa, qb = table2
    args = argparse.Namespace(tm=0.4, front_range="0.35,0.6", front_points=3, segments=20, alpha=0.2, beta=0.2,
                              json=True, front_plot=str(tmp_path / "front.png"), front_csv=str(tmp_path / "f.csv"))
    rc = front.front_command(args, resolve=lambda a: (robot, np.asarray(qa), np.asarray(qb)))
    assert rc == 0
    out = json.loads(capsys.readouterr().out)
    assert np.allclose(out["tm_s"], [0.35, 0.475, 0.6])
    assert np.all(np.diff(out["dcm_loss_J"]) < 0)
    assert (tmp_path / "front.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert (tmp_path / "f.csv").read_text().splitlines()[0].startswith("tm_s,dcm0_J")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["f.csv", "front.png"]  # no temporaries left
    args.json, args.front_plot, args.front_csv = False, None, None
    assert front.front_command(args, resolve=lambda a: (robot, np.asarray(qa), np.asarray(qb))) == 0
    assert "S-curve total" in capsys.readouterr().out


def test_front_command_caps_points_before_planning(robot, table2):
    qa, qb = table2
    args = argparse.Namespace(tm=0.4, front_range=None, front_points=10_000, segments=20)
    called = []
    with pytest.raises(ValueError, match="--front-points 10000: 10000 motion times, above the cap of 200"):
        front.front_command(args, resolve=lambda a: called.append(1) or (robot, qa, qb))
    assert not called
    with pytest.raises(ValueError, match="--front-range"):
        front.parse_range("0.5", 0.4)


def test_plan_front_from_the_command_line(tmp_path):
    """``ddscara plan --front`` through the real parser: exit 0, the CSV has the requested points, the DCM loss
    falls with tm and stays below the S-curve's at every point."""
    from ddscara import cli

    csv_path, png = tmp_path / "front.csv", tmp_path / "front.png"
    code = cli.main(["plan", "--joint", "--from", "-30,118", "--to", "29,31", "--tm", "0.4", "--segments", "20",
                     "--front", "--front-points", "4", "--front-range", "0.3,0.6", "--front-csv", str(csv_path),
                     "--front-plot", str(png)])
    assert code == 0
    assert png.stat().st_size > 0
    rows = np.genfromtxt(csv_path, delimiter=",", names=True)
    assert len(rows) == 4
    tm, dcm, sc = np.sort(rows["tm_s"]), rows["dcm_J"][np.argsort(rows["tm_s"])], rows["scurve_J"][np.argsort(rows["tm_s"])]
    np.testing.assert_allclose(tm[[0, -1]], [0.3, 0.6], rtol=1e-9)
    assert np.all(rows["ok"] == 1)
    assert np.all(np.diff(dcm) < 0) and np.all(dcm < sc)


def test_plan_front_bad_range_is_a_one_line_usage_error(capsys):
    from ddscara import cli

    code = cli.main(["plan", "--joint", "--from", "-30,118", "--to", "29,31", "--tm", "0.4", "--front",
                     "--front-range", "0.6,0.3"])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and "--front-range" in err[0]


@pytest.mark.parametrize("extra, message", [
    (["--out", "x.csv"], "--out not used"),
    (["--method", "scurve"], "--method scurve not used"),
    (["--segments", "1"], "at least 2 segments"),
])
def test_plan_front_refuses_options_it_does_not_use(extra, message, capsys):
    """--front with an option of the single-move plan is a one-line usage error naming it (nothing planned)."""
    from ddscara import cli

    code = cli.main(["plan", "--joint", "--from", "-30,118", "--to", "29,31", "--tm", "0.4", "--front", *extra])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and message in err[0], err


def test_plan_front_same_point_is_a_usage_error(capsys):
    from ddscara import cli

    code = cli.main(["plan", "--joint", "--from", "10,20", "--to", "10,20", "--tm", "0.4", "--front"])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and "same point" in err[0]
