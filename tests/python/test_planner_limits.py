"""The planner's limit options from Python (issues 13 item 3, 14 item 5): bound, pickled, effective."""
from __future__ import annotations

import pickle

import numpy as np
import pytest

import ddscara as dd


def test_limit_options_round_trip_through_pickle():
    o = dd.PlanOptions()
    assert (o.zero_boundary_current, o.max_current_rate, o.rms_current_limit, o.duty_cycle_rest,
            o.peak_current_limit) == (False, 0.0, False, 0.0, False)  # the seed's formulation by default
    o.zero_boundary_current, o.max_current_rate, o.rms_current_limit = True, 250.0, True
    o.duty_cycle_rest, o.peak_current_limit = 0.3, True
    p = pickle.loads(pickle.dumps(o))
    assert (p.zero_boundary_current, p.max_current_rate, p.rms_current_limit, p.duty_cycle_rest,
            p.peak_current_limit) == (True, 250.0, True, 0.3, True)


def test_zero_boundary_current_and_rate_limit_from_python(robot):
    qa, qb = robot.inverse_kinematics((0.18, 0.10), 1), robot.inverse_kinematics((0.275, 0.27), 1)
    free = dd.plan_ptp(robot, qa, qb, 0.4, segments=20)
    o = dd.PlanOptions()
    o.segments, o.zero_boundary_current, o.max_current_rate = 20, True, 150.0
    p = dd.plan_ptp(robot, qa, qb, 0.4, options=o)
    assert p.ok, p.message
    assert np.all(p.tau[0] == 0.0) and np.all(p.tau[-1] == 0.0)
    # Rate rows: the end slopes of the quadratic per segment, over Kt.
    kt = np.array([j.torque_constant for j in robot.params.joints])
    h = p.tm / p.segments
    tk, tmid, t1 = p.tau[0:-1:2], p.tau[1::2], p.tau[2::2]
    slopes = np.concatenate([(-3 * tk + 4 * tmid - t1) / h, (tk - 4 * tmid + 3 * t1) / h]) / kt
    assert np.max(np.abs(slopes)) <= 150.0 * (1 + 1e-7)
    assert p.loss > free.loss
    assert p.max_limit_violation <= 150.0 * 2e-8
    with pytest.raises(dd.ConfigError, match=r"max_current_rate = -1 is invalid: must be >= 0 A/s"):
        o.max_current_rate = -1.0
        dd.plan_ptp(robot, qa, qb, 0.4, options=o)


def _max_rate(p, robot) -> float:
    """Largest |di/dt| [A/s] of the planned quadratic torque interpolant (its end slopes per segment, over Kt)."""
    kt = np.array([j.torque_constant for j in robot.params.joints])
    h = p.tm / p.segments
    tk, tmid, t1 = p.tau[0:-1:2], p.tau[1::2], p.tau[2::2]
    return float(np.max(np.abs(np.concatenate([(-3 * tk + 4 * tmid - t1) / h, (tk - 4 * tmid + 3 * t1) / h]) / kt)))


def test_warm_solves_never_accept_an_active_limit_row_on_a_fast_path(robot):
    """The warm fast path refuses (a) a previous plan whose rate limit was active and (b) a warm Newton result
    that newly violates it; both come back from Ipopt within the limit."""
    qa, qb = robot.inverse_kinematics((0.18, 0.10), 1), robot.inverse_kinematics((0.275, 0.27), 1)
    free = dd.plan_ptp(robot, qa, qb, 0.4, segments=20)
    r_free = _max_rate(free, robot)
    o = dd.PlanOptions()
    o.segments = 20
    # (b) limit 5 % above what the move needs: inactive at qb, the fast path plans it ...
    o.max_current_rate = 1.05 * r_free
    planner = dd.Planner(robot, o)
    first = planner.solve(qa, qb, 0.4)
    assert first.ok and first.path.startswith("newton"), (first.path, first.message)
    # ... and a move 30 % longer needs more: the warm Newton result would break the limit.
    qc = qa + 1.3 * (np.asarray(qb) - np.asarray(qa))
    assert _max_rate(dd.plan_ptp(robot, qa, qc, 0.4, segments=20), robot) > o.max_current_rate  # it would
    second = planner.solve_warm(qa, qc, 0.4, first)
    assert second.ok, second.message
    assert not second.path.startswith("newton"), second.path
    assert _max_rate(second, robot) <= o.max_current_rate * (1 + 1e-7)
    # (a) from that plan, whose limit is active, a neighbouring end point: no warm Newton either.
    third = planner.solve_warm(qa, qc + 1e-3, 0.4, second)
    assert third.ok and not third.path.startswith("newton"), third.path
    assert _max_rate(third, robot) <= o.max_current_rate * (1 + 1e-7)
