"""Servo bindings: Bi-Quad against SciPy (bilinear + freqz), PCHIP against SciPy, editable
ServoConfig, and the Servo stepped from Python (faults, never NaN)."""
from __future__ import annotations

import math

import numpy as np
import pytest

import ddscara as dd

signal = pytest.importorskip("scipy.signal")
interpolate = pytest.importorskip("scipy.interpolate")

FS = 20000.0
TWO_PI = 2 * math.pi


def analog_eq24(wz, xz, wp, xp):
    """(num, den) of eq. (24) in s, written out independently."""
    g = wp**2 / wz**2
    return [g, g * 2 * xz * wz, g * wz**2], [1.0, 2 * xp * wp, wp**2]


CASES = [
    (dd.FilterType.Notch, TWO_PI * 272.0, 0.0, TWO_PI * 272.0, 0.25),
    (dd.FilterType.Notch, TWO_PI * 3000.0, 0.05, TWO_PI * 3000.0, 0.4),
    (dd.FilterType.Biquad, TWO_PI * 74.0, 0.05, TWO_PI * 90.0, 0.3),
    (dd.FilterType.Biquad, TWO_PI * 500.0, 0.7, TWO_PI * 400.0, 0.1),
    (dd.FilterType.LowPass, 0.0, 0.0, TWO_PI * 1000.0, 0.7),
    (dd.FilterType.LowPass, 0.0, 0.0, TWO_PI * 7000.0, 0.5),
]


@pytest.mark.parametrize("case", CASES)
def test_biquad_matches_scipy_bilinear_with_prewarp(case):
    typ, wz, xz, wp, xp = case
    f = dd.Biquad(wz if typ != dd.FilterType.LowPass else wp, xz, wp, xp, FS, type=typ)
    if typ == dd.FilterType.LowPass:
        num, den = [0.0, 0.0, wp**2], [1.0, 2 * xp * wp, wp**2]
        w0 = wp
    else:
        wpp = wz if typ == dd.FilterType.Notch else wp
        num, den = analog_eq24(wz, xz, wpp, xp)
        w0 = wz if xz <= xp else wpp
    # Prewarping: s = K (z-1)/(z+1), K = w0 / tan(w0 T / 2); SciPy's bilinear uses K = 2 fs'.
    K = w0 / math.tan(w0 / (2 * FS))
    bz, az = signal.bilinear(num, den, fs=K / 2)
    b, a = f.coefficients
    np.testing.assert_allclose(b, bz, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(a, az, rtol=1e-9, atol=1e-12)
    assert f.prewarp_frequency == pytest.approx(w0, rel=1e-15)
    # Response through freqz on a frequency grid [rad/s -> rad/sample].
    w = np.linspace(1.0, 0.45 * FS * TWO_PI, 400)
    _, h_ref = signal.freqz(bz, az, worN=w / FS)
    np.testing.assert_allclose(f.response(w), h_ref, rtol=1e-8, atol=1e-10)
    # Exactly the analog eq. (24) at the prewarp frequency.
    _, h_an = signal.freqs(num, den, worN=[w0])
    assert abs(f.response(w0) - h_an[0]) < 1e-10 * (1 + abs(h_an[0]))
    assert abs(f.analog_response(w0) - h_an[0]) < 1e-12 * (1 + abs(h_an[0]))


def test_biquad_filter_matches_scipy_lfilter_for_every_structure():
    rng = np.random.default_rng(1)
    x = rng.standard_normal(5000)
    for structure in ("svf", "df1", "df2t"):
        f = dd.Biquad(TWO_PI * 74.0, 0.05, TWO_PI * 80.0, 0.3, FS, structure=structure)
        b, a = f.coefficients
        np.testing.assert_allclose(f.filter(x), signal.lfilter(b, a, x), rtol=1e-9, atol=1e-11)


def test_notch_depth_and_errors():
    w0 = TWO_PI * 272.0
    f = dd.Biquad.notch(w0, 0.05, 0.25, FS)
    assert abs(f.response(w0)) == pytest.approx(0.2, rel=1e-9)  # ξz/ξp
    assert abs(dd.Biquad.notch(w0, 0.0, 0.25, FS).response(w0)) < 1e-9
    with pytest.raises(dd.ConfigError, match=r"xp = 0 .*unstable"):
        dd.Biquad(w0, 0.0, w0, 0.0, FS)
    with pytest.raises(dd.ConfigError, match=r"wz = .*0\.45 fs"):
        dd.Biquad(TWO_PI * 9000.0, 0.0, TWO_PI * 100.0, 0.3, FS)
    with pytest.raises(ValueError):  # ConfigError is a ValueError
        dd.Biquad(-1.0, 0.0, 100.0, 0.3, FS)


def test_pchip_schedule_matches_scipy():
    th = np.array([-2.6, -1.5, -0.4, 0.82, 1.5, 2.6])
    wz = np.array([900.0, 1000.0, 1400.0, 1710.0, 1600.0, 1500.0])  # rise, peak, fall
    xz = np.array([0.05, 0.05, 0.05, 0.05, 0.05, 0.05])
    wp = wz * 1.1
    xp = np.array([0.2, 0.25, 0.3, 0.3, 0.28, 0.2])
    knots = np.column_stack([th, wz, xz, wp, xp])
    s = dd.PostureSchedule.pchip(knots)
    np.testing.assert_array_equal(s.knots, knots)
    t = np.linspace(-3.0, 3.0, 777)
    got = s.evaluate_array(t)
    tc = np.clip(t, th[0], th[-1])
    for j, col in enumerate([wz, xz, wp, xp]):
        ref = interpolate.PchipInterpolator(th, col)(tc)
        np.testing.assert_allclose(got[:, j], ref, rtol=1e-12, atol=1e-12)


def test_servo_config_fields_are_live_and_validated():
    robot = dd.Robot.paper_ddscara()
    cfg = dd.ServoConfig.paper_default(robot)
    assert cfg.current_loop_rate == 20000.0 and cfg.outer_loop_divider == 1
    assert cfg.dff_enabled and cfg.velocity_ff_enabled and cfg.back_emf_decoupling and cfg.filters_enabled
    ax = cfg.axes[0]
    # Design rule: Kcp = L wc, Kci = R wc with wc = 2π·1 kHz (Table 4 R, assumed L of the preset).
    jp = robot.params.joints[0]
    assert ax.current_gain == pytest.approx(jp.inductance * TWO_PI * 1000.0)
    assert ax.current_integral_gain == pytest.approx(jp.resistance * TWO_PI * 1000.0)
    cfg.axes[0].velocity_gain = 12.5
    assert cfg.axes[0].velocity_gain == 12.5
    cfg.axis(1).following_error_limit = 0.05
    assert cfg.axes[1].following_error_limit == 0.05
    # Filter banks (Section III-B): the 2 kHz low-pass, then the Bi-Quads tune_filters placed on the paper
    # plant (paper_filter_schedule.hpp). The elbow's sits at the seed's 272 Hz at θ2 = 47° (Fig. 13).
    slots = cfg.axes[1].filters.slots
    assert slots[0].type == dd.FilterType.LowPass and slots[1].type == dd.FilterType.Biquad
    assert cfg.axes[1].filters.active_count() >= 2
    th47 = math.radians(47.0)
    p = slots[1].schedule.evaluate(th47)
    assert p.wz / TWO_PI == pytest.approx(272.0, rel=0.03) and p.wp < p.wz
    # Editing a schedule in place.
    cfg.axes[0].filters[1].schedule = dd.PostureSchedule.constant(dd.BiquadParams(TWO_PI * 300, 0.0, TWO_PI * 300, 0.2))
    assert cfg.axes[0].filters.slots[1].schedule.evaluate(0.3).wz == pytest.approx(TWO_PI * 300)
    n = cfg.axes[0].filters.active_count()
    cfg.axes[0].filters[1].enabled = False
    assert cfg.axes[0].filters.active_count() == n - 1
    cfg.axes[0].filters[1].enabled = True
    h = cfg.axes[0].filters.response(np.array([TWO_PI * 300.0]), 0.3, cfg.current_loop_rate)
    assert abs(h[0]) < 1e-6
    cfg.validate()
    bad = cfg.copy()
    bad.axes[1].continuous_current = 100.0
    with pytest.raises(dd.ConfigError, match=r"axes\[1\]\.continuous_current = 100"):
        dd.Servo(robot, bad)
    cfg.validate()  # the copy is independent


def test_servo_steps_trips_and_never_nans():
    robot = dd.Robot.paper_ddscara()
    cfg = dd.ServoConfig.paper_default(robot)
    servo = dd.Servo(robot, cfg)
    assert servo.dt == pytest.approx(5e-5)
    out = servo.step([0.001, 0.0], [0.0, 0.0], [0.0, 0.0], [0, 0], [0.0, 0.0])
    assert out.faults == 0
    assert out.voltage_q.shape == (2,) and np.all(np.isfinite(out.voltage_q))
    assert out.current_ref[0] > 0  # positive error -> positive current
    out = servo.step([float("nan"), 0.0], [0.0, 0.0], [0.0, 0.0], [0, 0], [0.0, 0.0])
    assert out.faults & int(dd.ServoFault.NonFiniteInput)
    assert "NonFiniteInput" in out.fault_names
    np.testing.assert_array_equal(out.voltage_q, [0.0, 0.0])
    out = servo.step([0.0, 0.0], [0.0, 0.0], [0.0, 0.0], [0, 0], [0.0, 0.0])
    assert out.faults != 0  # latched
    servo.reset([0.0, 0.0])
    out = servo.step([0.0, 0.0], [0.0, 0.0], [0.0, 0.0], [0, 0], [0.0, 0.0], encoder_ok=[True, False])
    assert dd.fault_names(out.faults) == ["EncoderFault"]
    np.testing.assert_array_equal(out.voltage_q, [0.0, 0.0])
    # Encoder scale: counts * 2π / (cpr N).
    cpr = cfg.axes[0].encoder_counts_per_rev
    assert servo.counts_to_link(0, cpr) == pytest.approx(TWO_PI)


def test_servo_phase_current_input():
    robot = dd.Robot.paper_ddscara()
    cfg = dd.ServoConfig.paper_default(robot)
    cfg.current_input = dd.CurrentInput.PhaseCurrents
    cfg.axes[0].pole_pairs = 8
    servo = dd.Servo(robot, cfg)
    counts = [123456, 0]
    th_e = 8 * TWO_PI * counts[0] / cfg.axes[0].encoder_counts_per_rev
    iq, idd = 3.0, -1.0
    ialpha = idd * math.cos(th_e) - iq * math.sin(th_e)
    ibeta = idd * math.sin(th_e) + iq * math.cos(th_e)
    pc = np.array([[ialpha, -0.5 * ialpha + math.sqrt(3) / 2 * ibeta], [0.0, 0.0]])
    q = [servo.counts_to_link(0, counts[0]), 0.0]
    servo.reset(q)
    out = servo.step(q, [0, 0], [0, 0], counts, [0, 0], phase_currents=pc)
    assert out.faults == 0
    assert out.current_q_measured[0] == pytest.approx(iq, abs=1e-9)
    assert out.current_d_measured[0] == pytest.approx(idd, abs=1e-9)
    assert out.voltage_d[0] > 0  # drives i_d = -1 A back to 0


def test_servo_dq_decoupling_fields():
    """dq_decoupling (on by default) and the per-axis inductance it uses, taken from the robot's joints."""
    robot = dd.Robot.paper_ddscara()
    cfg = dd.ServoConfig.paper_default(robot)
    assert cfg.dq_decoupling
    for i in (0, 1):
        assert cfg.axes[i].inductance == robot.params.joints[i].inductance
    cfg.current_input = dd.CurrentInput.PhaseCurrents
    cfg.axes[1].inductance = 0.0
    with pytest.raises(dd.ConfigError, match=r"axes\[1\]\.inductance = 0 is invalid: must be > 0 H"):
        dd.Servo(robot, cfg)
    cfg.dq_decoupling = False  # not used: accepted
    dd.Servo(robot, cfg)


def test_fitted_polynomial_schedule_matches_numpy_polyfit():
    rng = np.random.default_rng(3)
    th = np.linspace(-2.5, 2.5, 15)
    wz = 1500 + 120 * th - 35 * th**2 + rng.normal(0, 5, th.size)
    pts = np.column_stack([th, wz, np.full_like(th, 0.05), 1.1 * wz, 0.3 + 0.01 * th])
    s = dd.PostureSchedule.fit_polynomial(pts, 2)
    assert s.mode == dd.ScheduleMode.Polynomial
    ref = np.polynomial.polynomial.polyfit(th, wz, 2)
    np.testing.assert_allclose(s.coefficients[0, :3], ref, rtol=1e-9)
    np.testing.assert_allclose(s.coefficients[0, 3:], 0.0, atol=1e-9)
    t = np.linspace(-2.5, 2.5, 50)
    np.testing.assert_allclose(s.evaluate_array(t)[:, 0], np.polynomial.polynomial.polyval(t, ref), rtol=1e-10)


def test_safe_state_gates_off_and_i2t_survives_reset():
    """pwm_enabled is False in the safe state; reset() does not give back a fresh i²t budget."""
    robot = dd.Robot.paper_ddscara()
    cfg = dd.ServoConfig.paper_default(robot)
    cfg.dff_enabled = False
    assert cfg.axes[0].encoder_count_modulus == 0 and cfg.axes[0].i2t_reset_level == pytest.approx(0.5)
    servo = dd.Servo(robot, cfg)
    cur = [0.0, 0.0]
    out = None
    for _ in range(30000):  # blocked rotor, 0.05 rad error: 30 A until i²t trips (~1.01 s)
        out = servo.step([0.05, 0.0], [0, 0], [0, 0], [0, 0], cur)
        cur = list(out.current_ref) if out.pwm_enabled else [0.0, 0.0]
        if out.faults:
            break
    assert out.fault_names == ["I2t"] and not out.pwm_enabled and not out.saturated
    assert 1.0 <= servo.i2t_level[0] < 1.001
    servo.reset([0.0, 0.0])
    out = servo.step([0.05, 0.0], [0, 0], [0, 0], [0, 0], [0.0, 0.0])
    assert out.fault_names == ["I2t"]  # still latched: level ~1 > 0.5
    np.testing.assert_array_equal(out.voltage_q, [0.0, 0.0])
    # 1.5 s at zero current cools it by Ic²/E_max = 1/3 per second: below 0.5, reset clears it.
    for _ in range(30002):
        servo.step([0.0, 0.0], [0, 0], [0, 0], [0, 0], [0.0, 0.0])
    assert servo.i2t_level[0] < 0.5
    servo.reset([0.0, 0.0])
    out = servo.step([0.0, 0.0], [0, 0], [0, 0], [0, 0], [0.0, 0.0])
    assert out.faults == 0 and out.pwm_enabled
