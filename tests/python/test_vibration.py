"""ddscara.vibration: peak link error during the rests of a closed-loop run."""
from __future__ import annotations

import numpy as np
import pytest

import ddscara as dd
from ddscara import vibration as vib


def _synthetic() -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Two moves of 0.3 s, each followed by a 0.1 s rest, sampled at 1 kHz; during the rests the link rings
    with known amplitudes (first rest: 2e-4 / 1e-4 rad on axis 0 / 1; second: 5e-5 / 3e-4 rad)."""
    t = np.arange(0.0, 0.8 + 1e-9, 1e-3)
    v_ref = np.zeros((t.size, 2))
    moving = ((t > 0.0) & (t < 0.3)) | ((t > 0.4) & (t < 0.7))
    v_ref[moving] = [1.0, -0.5]
    q_ref = np.cumsum(v_ref, axis=0) * 1e-3
    q_link = q_ref.copy()
    q_link[moving] += 1e-2  # a large error while moving must not count
    amps = {0: (2e-4, 1e-4), 1: (5e-5, 3e-4)}
    for k, (a, b) in enumerate(((0.3, 0.4), (0.7, 0.8))):
        sel = (t >= a) & (t <= b)
        ring = np.exp(-(t[sel] - a) * 5.0) * np.cos(2 * np.pi * 15.0 * (t[sel] - a))
        q_link[sel, 0] += amps[k][0] * ring
        q_link[sel, 1] -= amps[k][1] * ring
    return t, q_ref, v_ref, q_link


def test_rest_intervals_finds_the_rests():
    t, _, v_ref, _ = _synthetic()
    iv = vib.rest_intervals(t, v_ref, min_duration=0.05)
    assert iv.shape == (2, 2)
    np.testing.assert_allclose(iv, [[0.3, 0.4], [0.7, 0.8]], atol=1.5e-3)
    # The single resting sample at t = 0 is shorter than any positive min_duration.
    assert vib.rest_intervals(t, v_ref, min_duration=0.0).shape[0] == 3


def test_residual_vibration_peaks_match_the_injected_rings():
    t, q_ref, v_ref, q_link = _synthetic()
    r = vib.residual_vibration(t, q_ref, q_link, vib.rest_intervals(t, v_ref))
    # The ring starts at its peak (cos 0 = 1, envelope 1) at the first resting sample.
    np.testing.assert_allclose(r.peak_link_error, [[2e-4, 1e-4], [5e-5, 3e-4]], rtol=1e-9)
    np.testing.assert_allclose(r.peak_time, [[0.3, 0.3], [0.7, 0.7]], atol=1.5e-3)
    np.testing.assert_allclose(r.peak_link_error_deg, np.rad2deg(r.peak_link_error))


def test_window_and_errors():
    t, q_ref, v_ref, q_link = _synthetic()

    class Log:
        pass

    lg = Log()
    lg.t, lg.q_ref, lg.v_ref, lg.q_link = t, q_ref, v_ref, q_link
    # From 10 ms into each rest on, the ring is below its e^{-0.05} envelope.
    iv = vib.rest_intervals(t, v_ref) + [0.010, 0.0]
    r = vib.residual_vibration_of_log(lg, intervals=iv, window=0.05)
    assert np.all(r.peak_link_error < np.array([[2e-4, 1e-4], [5e-5, 3e-4]]) * np.exp(-0.05))
    np.testing.assert_allclose(r.intervals[:, 1] - r.intervals[:, 0], 0.05, atol=1e-12)
    with pytest.raises(ValueError, match="window = 0"):
        vib.residual_vibration_of_log(lg, window=0.0)
    with pytest.raises(ValueError, match="min_duration = -1"):
        vib.rest_intervals(t, v_ref, min_duration=-1.0)
    with pytest.raises(ValueError, match="same number of samples"):
        vib.rest_intervals(t[:-1], v_ref)
    empty = vib.residual_vibration(t, q_ref, q_link, np.array([[5.0, 6.0]]))
    assert np.all(np.isnan(empty.peak_link_error))


def test_square_task_residual_vibration_rigid_below_compliant(robot):
    """On the simulator: the square task's four rests are found, and the rigid plant (no joint or base
    compliance) leaves less residual link error than the compliant paper plant on both axes."""
    task = dd.square_task(robot, 0.4)
    servo = dd.ServoConfig.paper_default(robot)
    # The same rigid-model feedforward (eq. 25) on both plants: exact for the rigid one; the Elastic default
    # would assume a compliance the rigid plant does not have.
    servo.dff_model = dd.DffModel.Rigid
    res = {}
    for name, plant in (("paper", dd.PlantConfig.paper_default(robot)), ("rigid", dd.PlantConfig.rigid())):
        lg = dd.simulate(robot, task, servo=servo, plant=plant)
        r = vib.residual_vibration_of_log(lg, window=0.1)
        assert r.intervals.shape == (4, 2)
        np.testing.assert_allclose(r.intervals[:, 0], [0.4, 0.9, 1.4, 1.9], atol=2e-4)
        assert np.all(np.isfinite(r.peak_link_error))
        res[name] = r.peak_link_error.max(axis=0)
    assert np.all(res["rigid"] < res["paper"])


def test_damped_modes_recovers_synthetic_modes():
    """Two damped oscillations, a decaying real pole and an offset, sampled at 1 kHz: the matrix pencil
    returns the two oscillatory modes exactly (noise-free) and ignores the real ones."""
    dt = 1e-3
    k = np.arange(400)
    t = k * dt
    modes = [(12.0, 0.05, 1.0), (31.0, 0.2, 0.4)]  # f [Hz], ζ, amplitude
    y = 0.3 + 0.7 * np.exp(-25.0 * t)
    for f, z, a in modes:
        wn = 2 * np.pi * f
        y += a * np.exp(-z * wn * t) * np.cos(wn * np.sqrt(1 - z * z) * t + 0.3)
    m = vib.damped_modes(y, dt, order=6)
    np.testing.assert_allclose(m.frequency, [12.0, 31.0], rtol=1e-6)
    np.testing.assert_allclose(m.damping_ratio, [0.05, 0.2], rtol=1e-6)
    np.testing.assert_allclose(m.amplitude, [1.0, 0.4], rtol=1e-6)
    with pytest.raises(ValueError, match="order = 200 is invalid"):
        vib.damped_modes(y, dt, order=200)
    with pytest.raises(ValueError, match="dt = 0"):
        vib.damped_modes(y, 0.0, order=6)
