"""The slowest closed-loop mode on the paper plant (issue 13, item 4): its eigenvalue damping ratio from
closed_loop_stability, checked against an independent time-domain estimate (a matrix-pencil fit of the nonlinear
simulation's response to a step disturbance), and the state it is in over the θ2 grid."""
from __future__ import annotations

import importlib.machinery
import importlib.util
import json
import re
from pathlib import Path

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


# --- The offline feasibility design (step 1 of the task: docs/vibration.md, "State feedback with an observer") ---

_ROOT = Path(__file__).resolve().parents[2]


def _design_tool():
    loader = importlib.machinery.SourceFileLoader("slow_mode_design", str(_ROOT / "tools" / "slow_mode_design"))
    spec = importlib.util.spec_from_loader("slow_mode_design", loader)
    mod = importlib.util.module_from_spec(spec)
    loader.exec_module(mod)
    return mod


@pytest.mark.parametrize("theta2_deg", [0.0, 150.0])
def test_sampled_loop_matrices_are_the_analysed_loop(robot, theta2_deg):
    """sampled_loop_matrices' transition matrix is closed_loop_stability's (same spectral radius and modes), and
    the current-reference injection enters as the current PI's feedthrough Kcp + Kci T into the inverter's delay
    line of its own axis only (voltage_delay_ticks = 1: nothing reaches the plant within the tick)."""
    servo = dd.ServoConfig.paper_default(robot)
    plant = dd.PlantConfig.paper_default(robot)
    th = np.deg2rad(theta2_deg)
    lp = dd.sampled_loop_matrices(robot, servo, plant, th)
    st = dd.closed_loop_stability(robot, servo, plant, th)
    ev = np.linalg.eigvals(lp["phi"])
    assert abs(np.abs(ev).max() - st.spectral_radius) < 1e-9
    f_st, z_st = _slowest(st)
    s = np.log(ev[np.argmin(np.abs(np.abs(np.log(ev.astype(complex))) / lp["period"] / (2 * np.pi) - f_st))]) / lp["period"]
    assert abs(-s.real / abs(s) - z_st) < 1e-6
    n = lp["phi"].shape[0]
    assert lp["phi"].shape == (n, n) and n == 12 + lp["controller_states"] + 2 * plant.voltage_delay_ticks
    G = lp["current_injection"]
    T = lp["period"]
    np.testing.assert_array_equal(G[:12], 0.0)
    for a in range(2):
        c = servo.axes[a]
        d = 12 + lp["controller_states"] + a  # u(k-1) of axis a
        assert G[d, a] == pytest.approx(c.current_gain + c.current_integral_gain * T, rel=1e-12)
        assert G[12 + lp["controller_states"] + (1 - a), a] == 0.0


def test_state_feedback_design_damps_the_slow_modes(robot):
    """The stored design (data/slow_mode_gains.json, tools/slow_mode_design) on the sampled-data loop with its
    observer (ten mechanical states and a torque on each link): at all 13 grid postures stable and every mode
    below 45 Hz at ζ >= 0.2 (issue 13's figure; the cascade alone: 0.034 ... 0.078), at the 12 midpoints
    between them with K interpolated at ζ >= 0.2 (with the observer of the posture and with the knots'
    observers interpolated; 0.229 least), at ±131.25° (between the knots 125 and 137.5°, the least found,
    0.165) at ζ >= 0.16, and stable with ±20 % joint and base stiffness and ±50 % payload on the plant (the
    observer and K nominal)."""
    tool = _design_tool()
    table = json.loads((_ROOT / "data" / "slow_mode_gains.json").read_text())
    servo = dd.ServoConfig.paper_default(robot)
    nominal = dd.PlantConfig.paper_default(robot)
    mids = np.concatenate([0.5 * (GRID[1:] + GRID[:-1]), np.deg2rad([-131.25, 131.25])])
    for th in np.concatenate([GRID, mids]):
        K = tool.gains_at(table, th)
        obs = tool.observer_of(table, robot, servo, th)
        lp = dd.sampled_loop_matrices(robot, servo, nominal, th)
        observers = [obs] if th in GRID else [
            obs, tool.observer_interpolated(robot, servo, table["knots_deg"], th, tool.disturbance_states(table),
                                       table.get("q_disturbance"))]
        for o in observers:
            rho, z_slow, z_fast = tool.summary(tool.augmented(lp, K, o), lp["period"])
            assert rho < 1.0, f"unstable at θ2 = {np.rad2deg(th):.1f}°"
            # ≥ 0.2 at the grid postures (the figure; the design reaches 0.208 at ±150°) and the
            # midpoints; 0.165 at ±131.25° (docs/vibration.md, "A disturbance-torque state in the observer")
            floor = 0.16 if abs(abs(np.rad2deg(th)) - 131.25) < 1e-9 else 0.2
            assert z_slow >= floor, f"ζ {z_slow:.3f} at θ2 = {np.rad2deg(th):.1f}°"
            assert z_fast > 0.0
        if th in GRID:
            for kind, f in tool.MISMATCH:
                lq = dd.sampled_loop_matrices(robot, servo, tool.mismatched(robot, kind, f), th)
                rq = tool.summary(tool.augmented(lq, K, obs), lq["period"])[0]
                assert rq < 1.0, f"{kind} ×{f}: unstable at θ2 = {np.rad2deg(th):.0f}°"


def test_state_feedback_design_holds_the_link_torque_response(robot):
    """The stored design's observer estimates a torque on each link (its model is observable from the two
    encoders: PBH margin well above rounding) and the loop's linear response to a 1 N·m external torque step on
    either link (peak and integral of both link angles over 0.6 s) is no larger than the cascade's at every
    knot (measured: ratio 1.001 at most, ×0.35–0.48 for the peaks at θ2 = 0), where the 10-state design gave
    ×1.4–4 (docs/vibration.md)."""
    tool = _design_tool()
    table = json.loads((_ROOT / "data" / "slow_mode_gains.json").read_text())
    assert tool.disturbance_states(table) == 2
    servo = dd.ServoConfig.paper_default(robot)
    for d in table["knots_deg"]:
        th = float(np.deg2rad(d))
        lp = dd.sampled_loop_matrices(robot, servo, dd.PlantConfig.paper_default(robot), th)
        assert tool.observability_margin(lp, tool.link_torque_columns(robot, servo, th, lp)[:, :2]) > 1e-10
        obs = tool.observer_of(table, robot, servo, th)
        assert np.abs(np.linalg.eigvals(obs[0] - obs[3] @ obs[2])).max() < 1.0
        B = tool.link_torque_input(robot, servo, th, lp, 12)
        on = tool.step_response_figures(tool.augmented(lp, tool.gains_at(table, th), obs), B, lp["period"])
        off = tool.step_response_figures(tool.augmented(lp, np.zeros((2, 12)), obs), B, lp["period"])
        assert np.all(on <= 1.005 * off), (d, on / off)
        if d == 0:
            assert np.all(on[:2] <= 0.5 * off[:2]), on / off


def test_generated_state_feedback_table_is_fresh(robot):
    """include/ddscara/servo/paper_state_feedback_table.hpp holds what tools/slow_mode_design --header computes
    from data/slow_mode_gains.json (observer A, B, L at the knots and K), to 1e-6 relative: regenerate it
    after changing the gains, the servo preset or the plant preset."""
    tool = _design_tool()
    table = json.loads((_ROOT / "data" / "slow_mode_gains.json").read_text())
    want = np.array(tool.table_numbers(robot, dd.ServoConfig.paper_default(robot), table))
    text = tool.HEADER.read_text()
    body = text[text.index("kPaperStateFeedback[") :]
    body = body[body.index("= {") + 3 : body.index("};")]
    got = np.array([float(v) for v in re.findall(r"[-+0-9.eE]+(?:e[-+]?[0-9]+)?", body)]).reshape(want.shape)
    n = 10 + tool.disturbance_states(table)
    assert want.shape[1] == 1 + n * n + 6 * n
    assert f"kStateFeedbackStates == {n}" in text
    cuts = np.cumsum([0, 1, n * n, 2 * n, 2 * n, 2 * n])
    # 1e-6 of each block's largest entry: the Kalman gain of the disturbance-augmented observer (an
    # integrating model, an ill-conditioned Riccati equation) moved by 1.4e-7 relative between runs of
    # the same code (the order of the tests changed LAPACK's rounding); a stale table differs by far more.
    for r in range(want.shape[0]):
        for lo, hi in zip(cuts[:-1], cuts[1:]):  # θ2, A, B, L, K
            scale = np.abs(want[r, lo:hi]).max()
            np.testing.assert_allclose(got[r, lo:hi], want[r, lo:hi], rtol=0, atol=1e-6 * scale)


def test_servo_state_feedback_is_the_offline_design(robot):
    """ServoConfig.state_feedback_enabled (state_feedback.hpp in Servo and ServoLinearModel) on the paper plant:
    closed_loop_stability's loop equals the offline design's (the loop without it, from sampled_loop_matrices,
    closed by the Python observer and K of tools/slow_mode_design): the same spectral radius and least ζ below
    45 Hz at every grid posture, so ζ >= 0.2 there (the cascade alone: 0.034 ... 0.078)."""
    tool = _design_tool()
    table = json.loads((_ROOT / "data" / "slow_mode_gains.json").read_text())
    plant = dd.PlantConfig.paper_default(robot)
    off = dd.ServoConfig.paper_default(robot)
    on = dd.ServoConfig.paper_default(robot)
    on.state_feedback_enabled = True
    for th in GRID:
        st = dd.closed_loop_stability(robot, on, plant, th)
        lp = dd.sampled_loop_matrices(robot, off, plant, th)
        rho, z_slow, _ = tool.summary(tool.augmented(lp, tool.gains_at(table, th), tool.observer_of(table, robot, off, th)),
                                      lp["period"])
        assert st.stable
        assert st.spectral_radius == pytest.approx(rho, abs=1e-9)
        z_cpp = min(m.damping_ratio for m in st.modes if 0.3 < m.frequency < 45.0 and m.damping_ratio < 0.99)
        assert z_cpp == pytest.approx(z_slow, abs=1e-4)
        assert z_cpp >= 0.2
