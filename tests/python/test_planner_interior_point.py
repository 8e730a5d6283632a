"""The interior-point fast path (path "newton_interior_point", issue 14 item 1): a primal-dual
interior-point iteration on the banded KKT system, accepted when its two starts agree and the KKT
inertia is certified. Reference: ddscara's Ipopt-only path (cold_newton = False) run tight and without
Ipopt's bound relaxation, so that both solve exactly the same bounded NLP."""
from __future__ import annotations

import re

import numpy as np
import pytest

import ddscara as dd

# Moves of tests/bench/planner/random_moves_bench.py (seed 14; move numbers in the comments).
MOVE_6 = ([2.277253848771251, 1.1912215174355358], [2.5498178774715297, 1.223896727347213], 0.5729829315610656)
MOVE_12 = ([-0.1820323127449135, 0.38146797259554255], [2.659534324785271, 1.8702422596201185],
           0.30051045802083665)
MOVE_28 = ([0.6763318397664602, -2.225665646356426], [-2.41565162528635, -1.6419019210334795],
           0.40467857716428657)
MOVE_9 = ([-1.1705890817375297, 0.7276996859263836], [0.9934870612935289, 0.8900874413111666],
          0.5985884055439328)


@pytest.fixture(scope="module")
def robot():
    return dd.Robot.paper_ddscara()


def plan(robot, move, **kw):
    # With MUMPS: there the interior point's own start from eq. (33) confirms its S-curve start and the path
    # is accepted (with the default band solver Ipopt from eq. (33) is always the second start, and keeps
    # the plan on a tie: test_band_solver_makes_ipopt_the_second_start).
    kw.setdefault("linear_solver", "mumps")
    o = dd.PlanOptions()
    o.segments = 50
    for k, v in kw.items():
        setattr(o, k, v)
    a, b, tm = move
    return dd.plan_ptp(robot, np.array(a), np.array(b), tm, options=o)


def ipopt_reference(robot, move):
    return plan(robot, move, cold_newton=False, second_start=False, tol=1e-11, constr_viol_tol=1e-11,
                ipopt_num_options={"bound_relax_factor": 0.0})


@pytest.mark.parametrize("move", [MOVE_6, MOVE_12, MOVE_28], ids=["move6", "move12", "move28"])
def test_interior_point_agrees_with_ipopt(robot, move):
    d = plan(robot, move)
    assert d.ok and d.path == "newton_interior_point", d.message
    assert d.newton_kkt and d.inertia_certified
    assert d.kkt_residual < 1e-8 and d.max_defect < 1e-9 and d.max_bound_violation <= 0.0
    ref = ipopt_reference(robot, move)
    assert ref.ok and ref.path == "ipopt"
    assert abs(d.loss - ref.loss) <= 1e-7 * abs(ref.loss)
    assert np.max(np.abs(np.array(d.z) - np.array(ref.z))) <= 1e-7


@pytest.mark.parametrize("move, axis, side", [(MOVE_12, 1, "max"), (MOVE_28, 1, "min")], ids=["move12", "move28"])
def test_interior_point_with_an_active_position_bound(robot, move, axis, side):
    # The eq. (31) box is cut by the joint limit here: the optimum runs along the limit.
    d = plan(robot, move)
    assert d.ok and d.path == "newton_interior_point" and d.inertia_certified, d.message
    limit = getattr(robot.params.joints[axis], "position_" + side)
    q = np.asarray(d.q)[:, axis]
    reached = q.max() if side == "max" else q.min()
    assert abs(reached - limit) < 1e-9
    m = re.search(r"(\d+) active bounds", d.message)
    assert m and int(m.group(1)) >= 1, d.message
    ref = ipopt_reference(robot, move)
    assert abs(d.loss - ref.loss) <= 1e-7 * abs(ref.loss)


def test_interior_point_refuses_when_its_starts_disagree(robot):
    # From the S-curve guess the interior-point iteration ends in a worse local minimum on this move
    # (J = 13.91 J against Ipopt's 13.78 J) and from eq. (33) in another (13.89 J): refused, and Ipopt
    # from eq. (33), the second start, gives the lower objective that is kept.
    d = plan(robot, MOVE_9)
    assert d.ok and d.path == "ipopt", d.message
    assert "interior point: from eq. (33) J = " in d.message and "the interior point reached J = " in d.message
    assert "second start from the S-curve" not in d.message  # the interior point's S-curve start stands in
    ref = plan(robot, MOVE_9, cold_newton=False, second_start=False)
    assert d.loss <= ref.loss * (1 + 1e-9)


def test_interior_point_can_be_switched_off(robot):
    d = plan(robot, MOVE_12, cold_interior_point=False)
    assert d.ok and d.path != "newton_interior_point"
    assert "interior point" not in d.message


def test_band_solver_makes_ipopt_the_second_start(robot):
    # The default linear solver ("band"): the interior point from the S-curve converges, Ipopt from eq. (33)
    # runs at once as the second start (no interior-point start from eq. (33)), and the lower optimum is
    # kept - here the same one, so Ipopt's (the tie rule).
    d = plan(robot, MOVE_6, linear_solver="band")
    assert d.ok and d.inertia_certified, d.message
    assert d.path == "ipopt" and "from eq. (33) not run" in d.message, d.message
    m = plan(robot, MOVE_6)
    assert m.path == "newton_interior_point", m.message
    assert abs(d.loss - m.loss) <= 1e-7 * abs(m.loss)
