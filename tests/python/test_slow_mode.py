"""The slowest closed-loop mode on the paper plant (issue 13, item 4): its eigenvalue damping ratio from
closed_loop_stability, checked against an independent time-domain estimate (a matrix-pencil fit of the nonlinear
simulation's response to a step disturbance), and the state it is in over the θ2 grid."""
from __future__ import annotations

import numpy as np
import pytest

import ddscara as dd
from ddscara import vibration as vib

GRID = np.deg2rad(np.linspace(-150.0, 150.0, 13))


def _slowest(st) -> tuple[float, float]:
    """(natural frequency [Hz], ζ) of the lowest-frequency mode that oscillates (ζ < 0.99).

    Not StabilityResult.slowest_mode_*: that takes the lowest *damped* frequency, and at θ2 = −75° rounding
    splits a double real eigenvalue into a pair with ζ = 1.0000 and a damped frequency of 0.05 Hz, which it then
    reports as the slowest mode (ζ 1.0) instead of the 14.4 Hz one."""
    osc = [(m.frequency, m.damping_ratio) for m in st.modes if m.damping_ratio < 0.99 and m.frequency > 0.3]
    return min(osc)


def _linear_plant(robot):
    """paper_default servo and plant with what the linear analysis leaves out removed from the simulation:
    no friction (Coulomb is omitted by the linearization; viscous too here, on both sides), 2^30-count encoders
    (quantization negligible against a 2 N·m step)."""
    servo = dd.ServoConfig.paper_default(robot)
    plant = dd.PlantConfig.paper_default(robot)
    plant.friction_scale = 0.0
    cpr = 2**30
    plant.encoder_counts_per_rev = [cpr, cpr]
    for a in servo.axes:
        a.encoder_counts_per_rev = cpr
    return servo, plant


def _simulated_modes(robot, servo, plant, theta2, t_step=0.05, skip=0.02, duration=0.4):
    """Modes of the shoulder current after a 2 N·m step of external torque on link 0 at rest at (0, θ2):
    the samples from `skip` after the step on, decimated to 1 kHz, fitted by damped_modes (order 12)."""
    q0 = np.array([0.0, theta2])
    opts = dd.SimOptions()
    opts.settle_time = t_step + skip + duration
    opts.log_every = 1
    opts.faults.external_torque_time = t_step
    opts.faults.external_torque = np.array([2.0, 0.0])
    lg = dd.simulate(robot, dd.scurve(q0, q0, 0.05), servo=servo, plant=plant, options=opts)
    assert lg.faults == 0
    t = np.asarray(lg.t)
    y = np.asarray(lg.current)[:, 0]
    sel = (t >= t_step + skip) & (t < t_step + skip + duration)
    return vib.damped_modes(y[sel][::20], 20 * (t[1] - t[0]), order=12)


# At 150° the slow mode's eigenvalue is ill-conditioned (|z| - 1 = -1e-4 against a matrix norm of 4e6):
# closed_loop_stability balances the matrix before its eigenvalues (unbalanced, it gave ζ 0.039 where the
# simulation rings at 0.034; docs/vibration.md, 'Conditioning of the eigenvalue ζ').


@pytest.mark.parametrize("theta2_deg", [0.0, 150.0])
def test_eigenvalue_damping_agrees_with_simulated_decay(robot, theta2_deg):
    """The slowest mode's frequency and ζ from closed_loop_stability's eigenvalues against the matrix-pencil
    fit of the simulated (nonlinear, integrated) response at two postures: frequency within 1 %, ζ within
    5 % + 0.001. (Unbalanced eigenvalues of the 20 kHz transition matrix gave ζ 0.039 at 150° against the
    simulation's 0.034, outside this tolerance; docs/vibration.md.)"""
    servo, plant = _linear_plant(robot)
    th = np.deg2rad(theta2_deg)
    st = dd.closed_loop_stability(robot, servo, plant, th)
    assert st.stable
    f_eig, z_eig = _slowest(st)
    assert 10.0 < f_eig < 20.0
    fit = _simulated_modes(robot, servo, plant, th)
    k = int(np.argmin(np.abs(fit.frequency - f_eig)))
    assert abs(fit.frequency[k] - f_eig) < 0.01 * f_eig
    assert abs(fit.damping_ratio[k] - z_eig) < 0.05 * z_eig + 0.001


def test_slowest_mode_over_the_grid(robot):
    """paper_default on the paper plant over the 13-posture θ2 grid: stable everywhere, the slowest mode between
    10 and 20 Hz. Issue 13 asks for ζ >= 0.2; what the preset has is 0.034 (±150°) ... 0.078, and no tuning of
    the cascade reaches 0.2 (docs/vibration.md). This asserts the floor it has, so that a change that makes
    the mode even less damped fails here; raise it when the mode is damped."""
    servo = dd.ServoConfig.paper_default(robot)
    plant = dd.PlantConfig.paper_default(robot)
    zetas = []
    for th in GRID:
        st = dd.closed_loop_stability(robot, servo, plant, th)
        assert st.stable, f"unstable at θ2 = {np.rad2deg(th):.0f}°"
        f, z = _slowest(st)
        assert 10.0 < f < 20.0
        zetas.append(z)
    assert np.all(np.asarray(zetas) >= 0.03)


def test_slowest_mode_is_even_in_theta2(robot):
    """The plant and the filter schedules are even in θ2, so is the slowest mode: ζ(−θ2) = ζ(θ2) within 1e-3
    (balanced eigenvalues agree to 1e-4; the unbalanced ones give 0.064 at −75° against 0.077 at +75°)."""
    servo = dd.ServoConfig.paper_default(robot)
    plant = dd.PlantConfig.paper_default(robot)
    zetas = np.array([_slowest(dd.closed_loop_stability(robot, servo, plant, th))[1] for th in GRID])
    np.testing.assert_allclose(zetas, zetas[::-1], atol=1e-3)
