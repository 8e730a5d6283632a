"""ddscara.plan_ptp / plan_sequence against an independent CasADi formulation of the same
Hermite-Simpson transcription (tests/python/casadi_hs_reference.py), plus API checks."""
from __future__ import annotations

import math
import os
import re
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


def _random_moves(robot, count, seed):
    rng = np.random.default_rng(seed)
    lo = 0.8 * np.array([robot.params.joints[i].position_min for i in range(2)])
    hi = 0.8 * np.array([robot.params.joints[i].position_max for i in range(2)])
    return [(rng.uniform(lo, hi), rng.uniform(lo, hi), float(rng.uniform(0.3, 0.6))) for _ in range(count)]


@pytest.mark.parametrize("solver", ["band", "mumps"])
def test_plans_from_four_threads_equal_serial_plans(solver):
    # Debian's sequential MUMPS is not thread-safe; the planner serializes its MUMPS calls behind a
    # process-wide lock and releases the GIL. Before that, this crashed the interpreter. With "band"
    # (the default) the Ipopt solves take no lock.
    import threading
    robots = [dd.Robot.paper_ddscara(), dd.Robot.paper_reducer(100.0)]
    moves = _random_moves(robots[0], 24, 5)
    o = dd.PlanOptions()
    o.linear_solver = solver

    def one(k):
        a, b, tm = moves[k]
        return dd.plan_ptp(robots[k % 2], a, b, tm, segments=20, options=o)

    serial = [one(k) for k in range(len(moves))]
    wq = [moves[0][0], moves[0][1], moves[1][1]]
    seq_serial = dd.plan_sequence(robots[0], wq, 0.4, segments=20, options=o)
    out = [None] * len(moves)
    seqs = [None] * 4
    errors = []

    def worker(t):
        try:
            for k in range(t, len(moves), 4):
                out[k] = one(k)
            seqs[t] = dd.plan_sequence(robots[0], wq, 0.4, segments=20, options=o)
        except Exception as e:  # pragma: no cover - reported below
            errors.append(e)

    threads = [threading.Thread(target=worker, args=(t,)) for t in range(4)]
    for th in threads:
        th.start()
    for th in threads:
        th.join()
    assert not errors
    for s, p in zip(serial, out):
        assert p.status == s.status and p.iterations == s.iterations and p.newton_kkt == s.newton_kkt
        assert np.array_equal(p.z, s.z)
    assert {p.newton_kkt for p in serial} == {True, False}  # both solve paths ran in parallel
    for s in seqs:
        assert s.move_losses == seq_serial.move_losses


def test_bad_options_and_estimate_are_errors():
    robot = dd.Robot.paper_ddscara()
    qa, qb = table2(robot)
    for name in ("MA97", "Ma97", "ma27"):
        o = dd.PlanOptions()
        o.linear_solver = name
        with pytest.raises(dd.ConfigError, match=f'linear_solver = "{name}"'):
            dd.plan_ptp(robot, qa, qb, 0.4, options=o)
    # Another scaling would make Ipopt load an HSL library whose MA27 replaces the band solver's.
    o = dd.PlanOptions()
    o.ipopt_string_options = {"linear_system_scaling": "mc19"}
    with pytest.raises(dd.ConfigError, match=r'linear_system_scaling\] = "mc19"'):
        dd.plan_ptp(robot, qa, qb, 0.4, options=o)
    o.ipopt_string_options = {"linear_system_scaling": "slack-based"}  # needs no HSL: accepted
    o.cold_newton = False
    assert dd.plan_ptp(robot, qa, qb, 0.4, segments=20, options=o).ok
    o = dd.PlanOptions()
    o.tol = float("nan")
    with pytest.raises(dd.ConfigError, match="tol = nan"):
        dd.plan_ptp(robot, qa, qb, 0.4, options=o)
    o = dd.PlanOptions()
    o.ipopt_num_options = {"tol": float("nan")}
    with pytest.raises(dd.ConfigError, match=r"ipopt_num_options\[tol\]"):
        dd.plan_ptp(robot, qa, qb, 0.4, options=o)
    with pytest.raises(dd.ConfigError, match="q_start"):
        dd.estimate_min_motion_time(robot, (float("nan"), 0.0), qb)


def test_reusable_planner_solve_and_warm():
    robot = dd.Robot.paper_ddscara()
    qa, qb = table2(robot)
    qb2 = robot.inverse_kinematics((0.278, 0.266), 1)
    planner = dd.Planner(robot, segments=30)
    assert planner.options.segments == 30
    first = planner.solve(qa, qb, 0.4)
    assert first.ok and first.path == "newton_cold"
    assert math.isclose(first.loss, dd.plan_ptp(robot, qa, qb, 0.4, segments=30).loss, rel_tol=1e-12)
    o = dd.PlanOptions()
    o.cold_newton = False
    cold = dd.plan_ptp(robot, qa, qb2, 0.4, segments=30, options=o)
    for _ in range(3):  # the same object re-used
        warm = planner.solve_warm(qa, qb2, 0.4, first)
        assert warm.ok and warm.path == "newton_warm"
        assert math.isclose(warm.loss, cold.loss, rel_tol=1e-8)
        assert np.allclose(warm.q[-1], qb2, atol=1e-12)
    with pytest.raises(dd.ConfigError, match="segments"):
        dd.Planner(robot, segments=20).solve_warm(qa, qb2, 0.4, first)
    with pytest.raises(dd.ConfigError, match="linear_solver"):
        bad = dd.PlanOptions()
        bad.linear_solver = "MA97"
        dd.Planner(robot, options=bad)


def test_plan_and_simulate_in_threads():
    # Planning (Ipopt + MUMPS) and simulating (SUNDIALS) at once in separate threads.
    import threading
    robot = dd.Robot.paper_ddscara()
    qa, qb = table2(robot)
    move = dd.scurve(qa, qb, 0.3)
    ref_sim = dd.simulate(robot, move, settle_time=0.02)
    o = dd.PlanOptions()
    o.cold_newton = False
    ref_plan = dd.plan_ptp(robot, qa, qb, 0.4, segments=20, options=o)
    out, errors = {}, []

    def plan(k):
        try:
            out[k] = [dd.plan_ptp(robot, qa, qb, 0.4, segments=20, options=o) for _ in range(4)]
        except Exception as e:  # pragma: no cover
            errors.append(e)

    def sim(k):
        try:
            out[k] = [dd.simulate(robot, move, settle_time=0.02) for _ in range(2)]
        except Exception as e:  # pragma: no cover
            errors.append(e)

    threads = [threading.Thread(target=f, args=(k,)) for k, f in enumerate((plan, plan, sim, sim))]
    for th in threads:
        th.start()
    for th in threads:
        th.join()
    assert not errors
    for k in (0, 1):
        assert all(np.array_equal(p.z, ref_plan.z) for p in out[k])
    assert all(len(s.t) == len(ref_sim.t) for k in (2, 3) for s in out[k])


def test_random_moves_never_worse_than_casadi():
    # Issue 14 item 2: on random moves the default planner (whatever path solves: certified
    # Newton-KKT from eq. (33) or the S-curve, Ipopt, second start) ends at an objective no worse than
    # the CasADi reference from eq. (33); the gaps are printed (pytest -s).
    sys.path.insert(0, os.path.join(os.path.dirname(__file__), "..", "bench", "planner"))
    import random_moves_bench as rmb
    robot = dd.Robot.paper_ddscara()
    moves = rmb.random_moves(robot, 8, 3)
    gaps, paths = [], []
    for a, b, tm in moves:
        c = ref.solve(robot, a, b, tm, segments=20, width=0.1, tol=1e-9)
        p = dd.plan_ptp(robot, a, b, tm, segments=20)
        if c["status"] != "Solve_Succeeded":
            continue
        assert p.ok, p.message
        gaps.append((p.loss - c["objective"]) / c["objective"])
        paths.append(p.path)
        # The same problem (same bounds, same end points): the plan is feasible for the reference too.
        assert p.max_defect < 1e-6
    print("objective gaps vs CasADi:", ["%.1e" % g for g in gaps], paths)
    assert len(gaps) >= 6
    assert max(gaps) <= 1e-6


@pytest.mark.parametrize("move", [
    ((1.0293859530067109, 1.4882530752769618), (-0.830977997332504, -2.1448995651682625), 0.45005903996180585),
    ((1.6754309748990823, 2.3461764807337335), (-0.22712846667258724, -1.4103613948056415), 0.34038075863882344),
])
def test_no_worse_local_optimum_than_casadi_on_moves_where_one_start_is_not_enough(move):
    # Two random moves (seed 15 of random_moves_bench.py) where Ipopt 3.11 + MUMPS from eq. (33) ends in a
    # slightly worse local optimum than CasADi's Ipopt 3.14 from the same start (measured 7e-5 and
    # 3e-4 relative). The second start from the S-curve reaches the reference's: on the Ipopt path
    # (cold_newton off) Ipopt's own (best_of_two_starts), by default the interior point's. With the
    # default linear solver ("band") the single start may already reach it; the default planner must
    # reach it with either solver.
    robot = dd.Robot.paper_ddscara()
    a, b, tm = move
    c = ref.solve(robot, a, b, tm, segments=50, width=0.1, tol=1e-9)
    assert c["status"] == "Solve_Succeeded"

    def options(**fields):
        o = dd.PlanOptions()
        o.tol = o.constr_viol_tol = 1e-9
        for k, v in fields.items():
            setattr(o, k, v)
        return o

    mumps = {"linear_solver": "mumps"}
    first = dd.plan_ptp(robot, a, b, tm, segments=50,
                        options=options(cold_newton=False, best_of_two_starts=False, **mumps))
    assert first.ok and first.loss > c["objective"] * (1 + 1e-5)  # the single start is worse
    two = dd.plan_ptp(robot, a, b, tm, segments=50, options=options(cold_newton=False, **mumps))
    assert two.ok and two.path == "ipopt_scurve_start" and two.inertia_certified
    assert two.loss <= c["objective"] * (1 + 1e-9)
    plan = dd.plan_ptp(robot, a, b, tm, segments=50, options=options(**mumps))
    assert plan.ok and plan.inertia_certified, plan.message
    assert plan.loss <= c["objective"] * (1 + 1e-9), plan.message
    # With MUMPS: the interior point from the S-curve is the second start, and its optimum is kept over
    # Ipopt's worse one from eq. (33).
    assert plan.path == "newton_interior_point" and "the interior-point result is kept" in plan.message, plan.message
    default = dd.plan_ptp(robot, a, b, tm, segments=50, options=options())
    assert default.ok and default.inertia_certified, default.message
    assert default.loss <= c["objective"] * (1 + 1e-9), default.message


def _tol9(**fields):
    o = dd.PlanOptions()
    o.segments = 50
    o.tol = o.constr_viol_tol = 1e-9
    for k, v in fields.items():
        setattr(o, k, v)
    return o


def _reference_stays_at(robot, a, b, tm, plan):
    """CasADi's transcription (its Ipopt 3.14), started at the plan's z: the objective it converges to."""
    prob = ref.build(robot, a, b, tm, 50, width=0.1, tol=1e-9)
    w = ref.run(prob, x0=np.asarray(plan.z).ravel())
    assert w["status"] == "Solve_Succeeded"
    return w["objective"]


def test_the_scurve_second_start_is_needed_where_the_first_result_does_not_look_poor():
    # Seed 16, move 28 of random_moves_bench.py (N = 50; docs/planner.md, "When is the second start needed").
    # Every Newton-path attempt is refused; Ipopt from eq. (33) ends at J1 = 66.97 J, 0.63 x the S-curve guess's
    # objective (not "poor"), where CasADi's Ipopt from the same start ends too. best_of_two_starts' second
    # start (Ipopt from the S-curve) reaches 66.43 J (-0.8 %). A rule that skipped the second start on this
    # move would keep the worse optimum.
    robot = dd.Robot.paper_ddscara()
    a, b, tm = (-2.3788179972573755, 0.29266402685180326), (-0.3408395600671237, 0.7140016808981069), 0.348616171349082
    c = ref.solve(robot, a, b, tm, segments=50, width=0.1, tol=1e-9)
    assert c["status"] == "Solve_Succeeded"
    one = dd.plan_ptp(robot, a, b, tm, options=_tol9(best_of_two_starts=False))
    two = dd.plan_ptp(robot, a, b, tm, options=_tol9())
    assert one.ok and one.path == "ipopt", one.message
    assert abs(one.loss - c["objective"]) <= 1e-6 * c["objective"]  # the same local optimum as the reference
    assert two.ok and two.path == "ipopt_scurve_start" and two.inertia_certified, two.message
    assert two.loss < one.loss * (1 - 5e-3)
    # Independent of our solver: the reference started at the second start's point stays at its objective.
    assert abs(_reference_stays_at(robot, a, b, tm, two) - two.loss) <= 1e-6 * two.loss


@pytest.mark.parametrize("move, lower", [
    # seed 18 move 18: Ipopt from eq. (33) (the second start) is 41 % below the interior point's S-curve start
    (((0.7933409448238073, -0.7733888206088304), (2.573688687898317, 0.3638398916203438), 0.4837762132830052),
     "ipopt"),
    # seed 17 move 19: the interior point's S-curve start is 61 % below Ipopt from eq. (33) and CasADi's
    (((-1.8291281075638541, 1.008111066925982), (2.3259189677270506, -0.3848802130803082), 0.48161000383940644),
     "interior_point"),
])
def test_interior_point_branch_needs_both_starts(move, lower):
    # With the band solver a converged interior-point S-curve start is followed by Ipopt from eq. (33) and the
    # lower objective kept. Neither start dominates (random moves seeds 14-23: each was the lower one by
    # 1e-3 to 1.6 relative on some moves, at J / J_s-curve from 0.18 to 0.72: docs/planner.md, "When is the
    # second start needed"), so skipping either one loses an optimum on one of these two moves.
    robot = dd.Robot.paper_ddscara()
    a, b, tm = move
    c = ref.solve(robot, a, b, tm, segments=50, width=0.1, tol=1e-9)
    assert c["status"] == "Solve_Succeeded"
    plan = dd.plan_ptp(robot, a, b, tm, options=_tol9())
    assert plan.ok and plan.inertia_certified, plan.message
    ipopt = dd.plan_ptp(robot, a, b, tm, options=_tol9(cold_newton=False, second_start=False))  # eq. (33) alone
    assert ipopt.ok
    if lower == "ipopt":
        assert plan.path == "ipopt", plan.message
        m = re.search(r"the interior point reached J = ([0-9.e+-]+) J", plan.message)
        assert m, plan.message
        assert float(m.group(1)) > 1.3 * plan.loss
        assert abs(plan.loss - ipopt.loss) <= 1e-9 * ipopt.loss
        assert plan.loss <= c["objective"] * (1 + 1e-9)
    else:
        assert plan.path == "newton_interior_point" and "the interior-point result is kept" in plan.message, plan.message
        assert plan.loss < 0.5 * ipopt.loss and plan.loss < 0.5 * c["objective"]
        assert abs(_reference_stays_at(robot, a, b, tm, plan) - plan.loss) <= 1e-6 * plan.loss


def _ipopt_only(solver, segments=30, **fields):
    """Options of one Ipopt solve from eq. (33) (no Newton path, no second start), tol 1e-9."""
    o = dd.PlanOptions()
    o.segments = segments
    o.tol = o.constr_viol_tol = 1e-9
    o.cold_newton = False
    o.second_start = False
    o.linear_solver = solver
    for k, v in fields.items():
        setattr(o, k, v)
    return o


@pytest.mark.parametrize("preset", ["paper_ddscara", "paper_reducer"])
def test_mumps_workspace_default_changes_memory_not_the_solution(preset):
    # The Ipopt path sets mumps_mem_percent = 10 instead of Ipopt's 1000 (speed: MUMPS allocates
    # 11x its workspace estimate at every factorization otherwise). Claimed in docs/planner.md: only
    # memory changes, so Ipopt-only solves (cold Newton and the second start off) take the same
    # iterations to the same optimum as with Ipopt's default, on both presets; the reference
    # objective is CasADi's (its own Ipopt 3.14 + MUMPS, default options) from the same start.
    sys.path.insert(0, os.path.join(os.path.dirname(__file__), "..", "bench", "planner"))
    import random_moves_bench as rmb
    robot = getattr(dd.Robot, preset)()
    checked = 0
    for a, b, tm in rmb.random_moves(robot, 4, 14):
        # linear_solver "mumps": the option is MUMPS' (the default "band" never calls it).
        fast, ipopt_default = (dd.plan_ptp(robot, a, b, tm, options=_ipopt_only("mumps", ipopt_int_options=extra))
                               for extra in ({}, {"mumps_mem_percent": 1000}))
        assert fast.ok == ipopt_default.ok
        if not fast.ok:
            continue
        checked += 1
        assert fast.iterations == ipopt_default.iterations
        assert abs(fast.loss - ipopt_default.loss) <= 1e-12 * abs(ipopt_default.loss)
        c = ref.solve(robot, a, b, tm, segments=30, width=0.1, tol=1e-9)
        if c["status"] == "Solve_Succeeded":
            assert fast.loss <= c["objective"] * (1 + 1e-6)
    assert checked >= 3


@pytest.mark.parametrize("preset", ["paper_ddscara", "paper_reducer"])
def test_band_linear_solver_matches_mumps_and_casadi(preset):
    # linear_solver = "band": our banded LDLᵀ behind Ipopt's MA27 interface (docs/planner.md). Ipopt-only
    # solves end with the same status; on well-conditioned moves (MUMPS needs <= 60 iterations) they take
    # the same iterations to the same optimum. Ill-conditioned ones can part ways through round-off (seed 15
    # move 3 here, 90 iterations: Ipopt only with band ends in a local minimum 0.66 % higher); the default
    # planner with band must still be no worse than the default planner with MUMPS or than CasADi's optimum
    # (its own Ipopt 3.14 + MUMPS; on move 1 both default planners keep a certified Newton optimum 0.3 % above it).
    sys.path.insert(0, os.path.join(os.path.dirname(__file__), "..", "bench", "planner"))
    import random_moves_bench as rmb
    robot = getattr(dd.Robot, preset)()
    checked = 0
    for a, b, tm in rmb.random_moves(robot, 4, 15):
        mumps, band = (dd.plan_ptp(robot, a, b, tm, options=_ipopt_only(solver)) for solver in ("mumps", "Band"))
        assert band.status == mumps.status
        if not mumps.ok:
            continue
        assert band.inertia_certified
        if mumps.iterations <= 60:
            checked += 1
            assert band.iterations == mumps.iterations
            assert abs(band.loss - mumps.loss) <= 1e-9 * abs(mumps.loss)
        o = dd.PlanOptions()
        o.segments = 30
        o.tol = o.constr_viol_tol = 1e-9
        o.linear_solver = "mumps"
        default_mumps = dd.plan_ptp(robot, a, b, tm, options=o)
        o.linear_solver = "band"
        default = dd.plan_ptp(robot, a, b, tm, options=o)
        assert default.ok and default.inertia_certified
        c = ref.solve(robot, a, b, tm, segments=30, width=0.1, tol=1e-9)
        refs = [default_mumps.loss] + ([c["objective"]] if c["status"] == "Solve_Succeeded" else [])
        assert default.loss <= max(refs) * (1 + 1e-8)
    assert checked >= 3


def test_a_newton_result_only_the_scurve_start_reached_gets_ipopt_from_eq33() -> None:
    # Seed 16 move 10 of random_moves_bench.py (session 8): the cold Newton start from eq. (33) fails, the one from
    # the S-curve guess converges and is certified at J = 2.3622 J, 1.7 % above Ipopt's from eq. (33) (2.3233 J, also
    # CasADi's optimum). Such a result now gets Ipopt from eq. (33) as its second start.
    sys.path.insert(0, os.path.join(os.path.dirname(__file__), "..", "bench", "planner"))
    import random_moves_bench as rmb

    robot = dd.Robot.paper_ddscara()
    a, b, tm = rmb.random_moves(robot, 30, 16)[10]
    o = dd.PlanOptions()
    o.segments = 50
    o.tol = o.constr_viol_tol = 1e-9
    d = dd.plan_ptp(robot, a, b, tm, options=o)
    oi = dd.PlanOptions()
    oi.segments = 50
    oi.tol = oi.constr_viol_tol = 1e-9
    oi.cold_newton = False
    oi.second_start = False
    i = dd.plan_ptp(robot, a, b, tm, options=oi)
    assert d.ok and i.ok
    assert d.loss <= i.loss * (1.0 + 1e-9), (d.loss, i.loss, d.path, d.message)
    assert "second start from eq. (33)" in d.message, d.message
