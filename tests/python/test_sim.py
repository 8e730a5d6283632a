"""Tests of the simulator bindings (bindings/python/sim_py.cpp): closed-loop runner, square task,
frequency response and filter placement. Motions are short (the 20 kHz servo is kept)."""
from __future__ import annotations

import math

import numpy as np
import pytest

import ddscara as dd

if not hasattr(dd, "simulate"):
    pytest.skip("extension built without the simulator", allow_module_level=True)


def _fold(m, lc, inertia, length, body):
    mt = m + body.mass
    c = (m * lc + body.mass * length) / mt
    return mt, c, inertia + m * (lc - c) ** 2 + body.inertia + body.mass * (length - c) ** 2


def axis0_inertia_locked(params, theta2):
    """M11(θ2) + J0 from the raw parameters (eqs. 11-14, written here independently of C++)."""
    j0, j1 = params.joints[0], params.joints[1]
    m0, c0, i0 = _fold(j0.link_mass, j0.com_distance, j0.link_inertia, j0.link_length, params.elbow_body)
    m1, c1, i1 = _fold(j1.link_mass, j1.com_distance, j1.link_inertia, j1.link_length, params.payload)
    L1 = j0.link_length
    a = m0 * c0**2 + i0 + m1 * (L1**2 + c1**2) + i1
    b = m1 * L1 * c1
    return a + 2 * b * math.cos(theta2) + j0.rotor_inertia * j0.ratio**2


@pytest.fixture
def move(robot):
    q = dd.square_task_joint_targets(robot)
    return dd.scurve(q[0], q[1], 0.2)


def test_simulate_log_and_metrics(robot, move):
    log = dd.simulate(robot, move, settle_time=0.05)
    n = len(log.t)
    assert n == log.ticks + 1
    for name in ("q_ref", "q", "q_link", "following_error", "velocity", "current", "current_ref", "current_ff",
                 "voltage"):
        assert getattr(log, name).shape == (n, 2), name
    assert log.status == dd.SimStatus.Ok and log.faults == 0 and log.fault_names == []
    assert np.all(np.isfinite(log.current))
    # Metrics recomputed from the arrays (rectangle rule for the MAE, trapezoid for the loss).
    T = move.duration
    k = log.t < T - 1e-12
    # Encoder side: against the reference the position loop tracked (paper_default's Elastic feedforward: the
    # motor-side q_ref + deflection); link side: against the link reference.
    e = np.degrees(np.abs(log.position_reference - log.q))
    np.testing.assert_allclose(log.mae_deg, e[k].mean(axis=0), rtol=1e-9)
    np.testing.assert_allclose(log.max_error_deg, e[k].max(axis=0), rtol=1e-9)
    np.testing.assert_allclose(log.mae_link_deg, np.degrees(np.abs(log.q_ref - log.q_link))[k].mean(axis=0), rtol=1e-9)
    kk = log.t <= T + 1e-12
    loss = robot.params.copper_loss_phase_factor * np.trapezoid(log.current[kk] ** 2, log.t[kk], axis=0) * robot.resistance
    np.testing.assert_allclose(log.copper_loss, loss, rtol=1e-6)
    np.testing.assert_allclose(log.peak_current, np.abs(log.current).max(axis=0), rtol=1e-12)
    # The simulated copper loss is close to eq. (29) evaluated on the reference (DFF does most).
    ref = np.asarray(dd.copper_loss(robot, move))
    assert np.all(log.copper_loss > 0.9 * ref) and np.all(log.copper_loss < 1.6 * ref)


def test_dff_reduces_error(robot, move):
    servo = dd.ServoConfig.paper_default(robot)
    on = dd.simulate(robot, move, servo=servo, settle_time=0.02)
    servo.dff_enabled = False
    off = dd.simulate(robot, move, servo=servo, settle_time=0.02)
    ratio = off.mae_deg / on.mae_deg
    assert np.all(ratio > 2.0), ratio


def test_list_of_moves_and_rests(robot):
    q = dd.square_task_joint_targets(robot)
    m1 = dd.scurve(q[0], q[1], 0.1)
    m2 = dd.scurve(q[1], q[0], 0.1)
    log = dd.simulate(robot, [m1, 0.03, m2], settle_time=0.01)
    assert log.t[-1] == pytest.approx(0.23 + 0.01, abs=1e-9)
    i_rest = np.searchsorted(log.t, 0.115)
    np.testing.assert_allclose(log.q_ref[i_rest], q[1], atol=1e-12)
    with pytest.raises(TypeError):
        dd.simulate(robot, [m1, "rest"], settle_time=0.0)


def test_square_task_builder(robot):
    c = dd.square_task_corners()
    assert c.shape == (4, 2)
    sides = np.linalg.norm(np.roll(c, -1, axis=0) - c, axis=1)
    np.testing.assert_allclose(sides, 0.2, atol=1e-12)
    assert np.all(np.linalg.norm(c, axis=1) < 0.4)
    q = dd.square_task_joint_targets(robot)
    for k in range(4):
        np.testing.assert_allclose(robot.forward_kinematics(q[k]), c[k], atol=1e-12)
    task = dd.square_task(robot, 0.3)
    assert task.duration == pytest.approx(1.6)


def test_frequency_response_rigid_inertia(robot):
    servo = dd.ServoConfig.paper_default(robot)
    th2 = 0.82
    fr = dd.frequency_response(robot, servo, dd.PlantConfig.rigid(), theta2=th2, axis=0, frequencies=[2.0, 3.0])
    J = axis0_inertia_locked(robot.params, th2)
    w = 2 * np.pi * fr.f
    ref = robot.torque_constant[0] / (1j * w * J)
    np.testing.assert_allclose(np.abs(fr.plant) / np.abs(ref), 1.0, atol=0.03)
    assert np.abs(fr.closed_loop[0]) == pytest.approx(1.0, abs=0.05)
    np.testing.assert_allclose(fr.open_loop_db, 20 * np.log10(np.abs(fr.open_loop)))


def test_frequency_response_paper_plant_and_tuning(robot):
    plant = dd.PlantConfig.paper_default(robot)
    modes = dd.plant_modes(robot, plant, 47 * np.pi / 180)
    np.testing.assert_allclose(modes, [20.0, 74.0, 272.0], rtol=0.01)
    preset = dd.ServoConfig.paper_default(robot)
    servo = preset.copy()
    servo.filters_enabled = False
    off = dd.frequency_response(robot, servo, plant, theta2=0.82, axis=1)
    assert off.f.shape == off.open_loop.shape
    # The elbow resonance in the loop response, and the unfiltered loop unstable (issue 3's proof,
    # tests/sim/frequency_response_test.cpp has the full version).
    assert any(abs(f / 272.0 - 1) < 0.05 for f, _, _ in off.peaks)
    assert off.phase_margin_deg < 0 and not dd.closed_loop_stability(robot, servo, plant, 0.82).stable
    on = dd.frequency_response(robot, preset, plant, theta2=0.82, axis=1)
    assert on.phase_margin_deg > 30 and dd.closed_loop_stability(robot, preset, plant, 0.82).stable
    # tune_filters from the filter-less base (low-pass kept) gives the preset's margins back.
    base = preset.copy()
    for ax in range(2):
        for k in range(1, len(base.axes[ax].filters)):
            base.axes[ax].filters[k].enabled = False
    res = dd.tune_filters_detailed(robot, base, plant)
    assert res.stable and res.max_spectral_radius < 1.0
    assert res.worst_phase_margin_deg.min() > 30
    assert res.peak_frequencies.shape == (2, 9, 3)
    tuned = res.servo
    np.testing.assert_allclose(dd.frequency_response(robot, tuned, plant, theta2=0.82, axis=1).phase_margin_deg,
                               on.phase_margin_deg, rtol=1e-6)


def test_closed_loop_modes_are_bound_and_follow_from_the_eigenvalues(robot):
    """StabilityResult.modes (issue 13): s = ln(z) / T of each eigenvalue, f = |s| / 2π, ζ = -Re s / |s|,
    recomputed here from the bound eigenvalue; sorted by damped frequency; the summaries name the
    slowest and the least damped mode. The ringing test against the simulated arm is the C++
    ClosedLoopStability.SlowestModeIsTheRingingOfTheSimulatedArm."""
    plant = dd.PlantConfig.paper_default(robot)
    servo = dd.ServoConfig.paper_default(robot)
    st = dd.closed_loop_stability(robot, servo, plant, 47 * np.pi / 180)
    T = 1.0 / servo.current_loop_rate
    assert st.stable and len(st.modes) > 3
    for m in st.modes:
        s = np.log(complex(m.eigenvalue)) / T
        assert m.frequency == pytest.approx(abs(s) / (2 * np.pi), rel=1e-9)
        assert m.damping_ratio == pytest.approx(-s.real / abs(s), rel=1e-9, abs=1e-12)
        assert m.damped_frequency == pytest.approx(abs(s.imag) / (2 * np.pi), rel=1e-9)
    damped = [m.damped_frequency for m in st.modes]
    assert damped == sorted(damped)
    assert st.slowest_mode_frequency == st.modes[0].frequency
    assert st.slowest_mode_damping_ratio == st.modes[0].damping_ratio
    assert st.least_damped_mode_damping_ratio == min(m.damping_ratio for m in st.modes)
    assert 5.0 < st.slowest_mode_frequency < 40.0 and 0.0 < st.slowest_mode_damping_ratio < 1.0


def test_faults_and_errors(robot):
    q0 = np.array([0.2, 0.8])
    hold = dd.scurve(q0, q0 + 0.02, 0.05)
    opt = dd.SimOptions()
    opt.settle_time = 0.02
    opt.faults.nonfinite_current_time = 0.02
    log = dd.simulate(robot, hold, options=opt)
    assert "NonFiniteInput" in log.fault_names
    after = log.t >= log.first_fault_time
    assert np.all(log.voltage[after] == 0.0) and np.all(np.isfinite(log.voltage))
    plant = dd.PlantConfig.paper_default(robot)
    plant.joints[0].stiffness = -1.0  # live reference
    with pytest.raises(ValueError, match="stiffness"):
        plant.validate()
    with pytest.raises(ValueError):
        dd.frequency_response(robot, dd.ServoConfig.paper_default(robot), dd.PlantConfig.paper_default(robot),
                              theta2=0.8, axis=3)


def test_fixed_step_default_and_integrator_option(robot, move):
    """The default plant integrator (Auto) runs one RK4 step per tick on the paper plant and agrees with the
    adaptive ARKODE ESDIRK reference to below one encoder count; a stiffer plant falls back to ESDIRK."""
    plant = dd.PlantConfig.paper_default(robot)
    assert plant.integrator == dd.Integrator.Auto and plant.fixed_substeps == 1
    used, rho = dd.plant_integrator(robot, plant, 5e-5)
    assert used == dd.Integrator.FixedRk4 and 1e3 < rho < 5e4 / 1.0
    fixed = dd.simulate(robot, move, plant=plant, settle_time=0.02)
    ref_plant = dd.PlantConfig.paper_default(robot)
    ref_plant.integrator = dd.Integrator.ArkodeDirk
    ref = dd.simulate(robot, move, plant=ref_plant, settle_time=0.02)
    count = 2 * math.pi / 2**23  # one encoder count, direct drive [rad]
    assert np.abs(fixed.following_error - ref.following_error).max() < count
    np.testing.assert_allclose(fixed.copper_loss, ref.copper_loss, rtol=1e-4)
    stiff = dd.PlantConfig.paper_default(robot)
    stiff.coulomb_width = 1e-4
    used, rho = dd.plant_integrator(robot, stiff, 5e-5)
    assert used == dd.Integrator.ArkodeDirk and rho * 5e-5 > 1.0
    with pytest.raises(dd.ConfigError, match="fixed_substeps"):
        bad = dd.PlantConfig.paper_default(robot)
        bad.fixed_substeps = 0
        bad.validate()
