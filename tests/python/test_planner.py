"""ddscara.plan_ptp / plan_sequence against an independent CasADi formulation of the same
Hermite-Simpson transcription (tests/python/casadi_hs_reference.py), plus API checks."""
from __future__ import annotations

import math
import os
import sys

import numpy as np
import pytest

import ddscara as dd

sys.path.insert(0, os.path.dirname(__file__))
casadi = pytest.importorskip("casadi")
import casadi_hs_reference as ref  # noqa: E402

A_XY = (0.18, 0.10)
B_XY = (0.275, 0.27)


def table2(robot):
    return robot.inverse_kinematics(A_XY, 1), robot.inverse_kinematics(B_XY, 1)


def tight():
    o = dd.PlanOptions()
    o.tol = 1e-10
    o.constr_viol_tol = 1e-10
    return o


@pytest.mark.parametrize("cold_newton", [True, False])
@pytest.mark.parametrize("name", ["ddscara", "reducer"])
def test_same_optimum_as_casadi_at_n100(name, cold_newton):
    robot = dd.Robot.paper_ddscara() if name == "ddscara" else dd.Robot.paper_reducer(100.0)
    qa, qb = table2(robot)
    # The reference's independent model constants agree with the core's.
    a, b, c, _ = ref.model_constants(robot.params)
    assert np.allclose((a, b, c), robot.inertia_coefficients, rtol=1e-12)
    r = ref.solve(robot, qa, qb, 0.4, segments=100, width=0.1, tol=1e-10)
    assert r["status"] == "Solve_Succeeded"
    o = tight()
    o.cold_newton = cold_newton  # both cold paths: certified Newton-KKT (when it applies) and Ipopt
    plan = dd.plan_ptp(robot, qa, qb, 0.4, segments=100, options=o)
    assert plan.status == dd.PlanStatus.Solved
    if not cold_newton:
        assert not plan.newton_kkt
    assert abs(plan.loss - r["objective"]) <= 1e-6 * r["objective"]
    assert np.allclose(plan.loss_per_axis, r["loss_per_axis"], rtol=1e-6)
    # Same point, too (same local optimum).
    assert np.max(np.abs(plan.z.ravel() - r["z"])) < 1e-5
    assert plan.max_defect < 1e-9 and r["max_defect"] < 1e-9


def test_plan_api_shapes_and_physics():
    robot = dd.Robot.paper_ddscara()
    qa, qb = table2(robot)
    plan = dd.plan_ptp(robot, qa, qb, 0.4, segments=30)
    assert plan.ok and str(plan.status) == "solved"
    assert plan.iterations > 0 and plan.solve_time > 0.0
    assert plan.t.shape == (61,) and plan.q.shape == (61, 2) and plan.v.shape == (61, 2) and plan.tau.shape == (61, 2)
    assert math.isclose(plan.t[-1], 0.4)
    assert np.allclose(plan.q[0], qa) and np.allclose(plan.q[-1], qb)
    assert np.allclose(plan.v[[0, -1]], 0.0)
    assert np.all(np.abs(plan.tau) <= robot.torque_limit + 1e-9)
    assert math.isclose(plan.loss, float(np.sum(plan.loss_per_axis)), rel_tol=1e-12)
    # Simpson loss recomputed here from the returned torques.
    h = 0.4 / 30
    w = np.zeros(61)
    w[0::2] = 2 * h / 6
    w[[0, -1]] = h / 6
    w[1::2] = 4 * h / 6
    i = plan.tau / robot.torque_constant
    assert np.allclose(plan.loss_per_axis, (w[:, None] * i**2 * robot.resistance).sum(axis=0), rtol=1e-12)
    # The interpolant is a ddscara.Trajectory for copper_loss (exact Coulomb sign there, hence the
    # looser tolerance; the C++ test checks 1e-3 with the same smoothing).
    traj = plan.trajectory
    assert math.isclose(traj.duration, 0.4)
    loss = dd.copper_loss(robot, traj)
    assert np.allclose(loss, plan.loss_per_axis, rtol=5e-3)
    q, v, a = dd.Trajectory(traj).sample(np.array([0.0, 0.2, 0.4]))
    assert q.shape == (3, 2) and np.allclose(q[0], qa)
    # Below the S-curve (alpha = beta = 0.2, Table 5).
    s = dd.scurve(qa, qb, 0.4, 0.2, 0.2)
    assert plan.loss < 0.95 * float(np.sum(dd.copper_loss(robot, s)))


def test_warm_start_and_guess():
    robot = dd.Robot.paper_ddscara()
    qa, qb = table2(robot)
    first = dd.plan_ptp(robot, qa, qb, 0.4, segments=30)
    qb2 = robot.inverse_kinematics((0.278, 0.267), 1)
    o = dd.PlanOptions()
    o.cold_newton = False
    cold = dd.plan_ptp(robot, qa, qb2, 0.4, segments=30, options=o)
    warm = dd.plan_ptp(robot, qa, qb2, 0.4, segments=30, warm_start=first)
    assert warm.ok and math.isclose(warm.loss, cold.loss, rel_tol=1e-8)
    assert warm.iterations < cold.iterations and warm.newton_kkt
    again = dd.plan_ptp(robot, qa, qb, 0.4, segments=30, guess=first.z)
    assert again.ok and math.isclose(again.loss, first.loss, rel_tol=1e-8) and not again.newton_kkt
    with pytest.raises(dd.ConfigError):
        dd.plan_ptp(robot, qa, qb, 0.4, segments=30, guess=np.zeros((5, 6)))


def test_bad_input_and_infeasible():
    robot = dd.Robot.paper_ddscara()
    qa, qb = table2(robot)
    for tm in (0.0, -1.0, float("nan")):
        with pytest.raises(dd.ConfigError, match="tm"):
            dd.plan_ptp(robot, qa, qb, tm)
    with pytest.raises(dd.ConfigError, match="segments"):
        dd.plan_ptp(robot, qa, qb, 0.4, segments=1)
    with pytest.raises(dd.ConfigError, match="q_start"):
        dd.plan_ptp(robot, (float("nan"), 0.0), qb, 0.4)
    o = dd.PlanOptions()
    o.linear_solver = "ma97"
    with pytest.raises(dd.ConfigError, match="ma97"):
        dd.plan_ptp(robot, qa, qb, 0.4, options=o)
    with pytest.raises(dd.ConfigError, match="unreachable"):
        dd.plan_ptp_xy(robot, A_XY, (0.5, 0.0), 0.4)
    assert math.isclose(dd.plan_ptp_xy(robot, A_XY, B_XY, 0.4, segments=20).loss,
                        dd.plan_ptp(robot, qa, qb, 0.4, segments=20).loss, rel_tol=1e-12)
    est = dd.estimate_min_motion_time(robot, qa, qb)
    plan = dd.plan_ptp(robot, qa, qb, 0.25 * est, segments=20)
    assert plan.status == dd.PlanStatus.Infeasible and not plan.ok
    assert math.isclose(plan.estimated_min_tm, est) and "estimated shortest" in plan.message


def test_square_sequence_beats_scurve():
    robot = dd.Robot.paper_ddscara()
    corners = [(0.10, 0.05), (0.30, 0.05), (0.30, 0.25), (0.10, 0.25), (0.10, 0.05)]
    wq = [robot.inverse_kinematics(c, 1) for c in corners]
    seq = dd.plan_sequence(robot, wq, 0.4, rest=0.1, segments=20)
    assert seq.ok and len(seq.move_losses) == 4
    assert all(s == dd.PlanStatus.Solved for s in seq.move_statuses)
    assert seq.loss < seq.scurve_loss
    assert math.isclose(seq.trajectory.duration, 2.0)
    # The S-curve side re-evaluated through the generic evaluator.
    assert np.allclose(dd.copper_loss(robot, seq.scurve), seq.scurve_loss_per_axis, rtol=5e-3)
