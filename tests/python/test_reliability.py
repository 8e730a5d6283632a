"""Reliability of the compiled core from Python (issue 10): Ctrl-C reaches Python during long C++
work, simulate runs in parallel threads with the serial result, output sizes are capped, and bad
arguments are errors that name the argument and the value."""
from __future__ import annotations

import math
import os
import signal
import threading
import time
from pathlib import Path

import numpy as np
import pytest

import ddscara as dd
from ddscara import config

DEG = math.pi / 180.0


def _interrupt_after(delay: float) -> list[float]:
    """Sends SIGINT to this process from a helper thread after `delay` s; returns [send time]."""
    sent: list[float] = []

    def fire() -> None:
        time.sleep(delay)
        sent.append(time.monotonic())
        os.kill(os.getpid(), signal.SIGINT)

    threading.Thread(target=fire, daemon=True).start()
    return sent


def _expect_prompt_interrupt(work) -> None:  # type: ignore[no-untyped-def]
    old = signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        sent = _interrupt_after(0.3)
        with pytest.raises(KeyboardInterrupt):
            work()
        latency = time.monotonic() - sent[0]
    finally:
        signal.signal(signal.SIGINT, old)
    print(f"KeyboardInterrupt {latency * 1e3:.0f} ms after SIGINT")
    assert latency < 1.0


def test_ctrl_c_interrupts_a_long_simulate(robot: "dd.Robot") -> None:
    traj = dd.scurve([0.2, 0.8], [0.25, 0.85], 0.1)
    opts = dd.SimOptions()
    opts.log_every = 100
    # 200 s simulated (4e6 ticks): a minute of wall time if nothing looks at signals.
    _expect_prompt_interrupt(lambda: dd.simulate(robot, traj, options=opts, settle_time=200.0))


def test_ctrl_c_interrupts_a_long_frequency_response(robot: "dd.Robot") -> None:
    servo = dd.ServoConfig.paper_default(robot)
    plant = dd.PlantConfig.paper_default(robot)
    _expect_prompt_interrupt(lambda: dd.frequency_response(robot, servo, plant, 1.0, points=1_000_000))


def test_ctrl_c_interrupts_tune_filters(robot: "dd.Robot") -> None:
    servo = dd.ServoConfig.paper_default(robot)
    plant = dd.PlantConfig.paper_default(robot)
    _expect_prompt_interrupt(lambda: dd.tune_filters(robot, servo, plant))


def test_simulate_in_four_threads_matches_serial(robot: "dd.Robot") -> None:
    moves = [dd.scurve([0.1 * k, 0.6], [0.1 * k + 0.08, 0.7 - 0.02 * k], 0.04) for k in range(8)]
    serial = [dd.simulate(robot, m, settle_time=0.02) for m in moves]
    results: dict[int, object] = {}
    errors: list[BaseException] = []

    def worker(t: int) -> None:
        try:
            for k in range(t, len(moves), 4):
                results[k] = dd.simulate(robot, moves[k], settle_time=0.02)
        except BaseException as e:  # noqa: BLE001 - reported below
            errors.append(e)

    threads = [threading.Thread(target=worker, args=(t,)) for t in range(4)]
    for th in threads:
        th.start()
    for th in threads:
        th.join()
    assert not errors
    for k, ref in enumerate(serial):
        got = results[k]
        np.testing.assert_array_equal(got.current, ref.current)  # type: ignore[attr-defined]
        np.testing.assert_array_equal(got.q, ref.q)  # type: ignore[attr-defined]
        np.testing.assert_array_equal(got.copper_loss, ref.copper_loss)  # type: ignore[attr-defined]


def test_simulate_length_is_capped(robot: "dd.Robot") -> None:
    traj = dd.scurve([0.2, 0.8], [0.25, 0.85], 0.1)
    with pytest.raises(dd.ConfigError, match=r"settle_time = 1000000 is invalid.*kMaxSimTicks"):
        dd.simulate(robot, traj, settle_time=1e6)


def test_frequency_grids_are_validated(robot: "dd.Robot") -> None:
    servo = dd.ServoConfig.paper_default(robot)
    plant = dd.PlantConfig.paper_default(robot)
    with pytest.raises(dd.ConfigError, match=r"points = 1 is invalid: must be >= 2"):
        dd.frequency_response(robot, servo, plant, 1.0, points=1)
    with pytest.raises(dd.ConfigError, match=r"frequencies\[1\] = 5 is invalid: must be > frequencies\[0\] = 10"):
        dd.frequency_response(robot, servo, plant, 1.0, frequencies=[10.0, 5.0, 20.0])


def test_array_arguments_of_the_wrong_shape_are_named(robot: "dd.Robot") -> None:
    with pytest.raises(ValueError, match=r"q_start has shape \(3,\): expected \(2,\)"):
        dd.scurve([0.0, 0.0, 0.0], [1.0, 1.0], 0.5)
    with pytest.raises(ValueError, match=r"q_end has shape \(2, 2\)"):
        dd.scurve([0.0, 0.0], np.zeros((2, 2)), 0.5)
    with pytest.raises(TypeError, match=r"q_start must be 2 numbers"):
        dd.scurve("ab", [1.0, 1.0], 0.5)
    with pytest.raises(ValueError, match=r"xy has shape \(3,\)"):
        robot.reachability([0.1, 0.2, 0.3])
    with pytest.raises(ValueError, match=r"q has shape \(1,\)"):
        robot.jacobian([0.1])
    with pytest.raises(ValueError, match=r"link_mass has shape \(3,\)"):
        dd.Robot.from_params(link_length=[0.2, 0.2], com_distance=[0.1, 0.1], link_mass=[1.0, 1.0, 1.0])


def test_scurve_rejects_tiny_tm_and_nan_times() -> None:
    with pytest.raises(dd.ConfigError, match=r"tm = 1e-300 is invalid"):
        dd.scurve([0.0, 0.0], [1.0, 1.0], 1e-300)
    s = dd.scurve([0.1, 0.2], [1.0, 1.0], 0.5)
    with pytest.raises(ValueError, match=r"t = nan is invalid"):
        s.sample(float("nan"))
    with pytest.raises(ValueError, match=r"t = inf is invalid"):
        s.sample(np.array([0.1, np.inf]))


def test_dynamics_options_are_validated(robot: "dd.Robot") -> None:
    z = np.zeros(2)
    with pytest.raises(dd.ConfigError, match=r"coulomb_width = -1 is invalid"):
        robot.motor_torque(z, z, z, coulomb_width=-1.0)
    with pytest.raises(dd.ConfigError, match=r"coulomb_width = nan is invalid"):
        robot.forward_dynamics(z, z, z, coulomb_width=float("nan"))
    traj = dd.scurve([0.0, 0.5], [0.5, 1.0], 0.4)
    with pytest.raises(dd.ConfigError, match=r"rtol = -1 is invalid"):
        dd.copper_loss(robot, traj, rtol=-1.0)


def test_sequence_rejects_discontinuous_moves() -> None:
    seq = dd.TrajectorySequence()
    seq.add_move(dd.scurve([0.0, 0.0], [1.0, 0.5], 0.3))
    with pytest.raises(dd.ConfigError, match=r"must equal the end of the sequence"):
        seq.add_move(dd.scurve([0.0, 0.0], [0.2, 0.2], 0.3))


def _limited_robot(tmp_path: Path) -> "dd.Robot":
    f = tmp_path / "limited.toml"
    f.write_text("[joint1]\nposition_min = -2.6179938779914944\nposition_max = 2.6179938779914944\n")
    return dd.Robot.load(str(f))


def test_inverse_kinematics_respects_joint_limits(tmp_path: Path) -> None:
    robot = _limited_robot(tmp_path)  # elbow ±150°
    r_min, r_max = robot.workspace_annulus()
    assert r_min == pytest.approx(0.4 * math.sin(15 * DEG), abs=1e-12)
    assert r_max == pytest.approx(0.4, abs=1e-12)
    xy = robot.forward_kinematics(np.array([0.3, 177 * DEG]))  # θ2 = 177° on a ±150° arm
    with pytest.raises(ValueError, match=r"outside the workspace \[0.103528, 0.4\] m.*elbow limits \[-150, 150\] deg"):
        robot.inverse_kinematics(xy, 1)
    info = robot.reachability(xy)
    assert not info["reachable"] and info["limiting_joint"] == 1
    for elbow in (0, 5):
        with pytest.raises(ValueError, match=rf"elbow = {elbow} is invalid: must be \+1 or -1"):
            robot.inverse_kinematics([0.2, 0.1], elbow)


def test_robot_load_names_directories_devices_and_unit_slips(tmp_path: Path) -> None:
    with pytest.raises(dd.RobotFileError, match="is a directory"):
        dd.Robot.load(str(tmp_path))
    with pytest.raises(dd.RobotFileError, match="not a regular file"):
        dd.Robot.load("/dev/null")
    mm = tmp_path / "mm.toml"
    mm.write_text("[joint0]\nlink_length = 200\n[joint1]\nlink_length = 200\n")
    with pytest.raises(dd.RobotFileError, match=r"joint0.link_length = 200 is invalid: must be <= 5 m.*millimetres"):
        dd.Robot.load(str(mm))
    assert dd.Robot.load(str(mm), allow_implausible=True).link_length[0] == 200.0
    deg = tmp_path / "deg.toml"
    deg.write_text("[joint1]\nposition_min = -150\nposition_max = 150\n")
    with pytest.raises(dd.RobotFileError, match=r"position_min = -150 is invalid.*degrees: -2.61799"):
        dd.Robot.load(str(deg))
    heavy = tmp_path / "heavy.toml"
    heavy.write_text("[payload]\nmass = 1e30\n")
    with pytest.raises(dd.RobotFileError, match=r"payload.mass = 1e\+30 is invalid") as e:
        dd.Robot.load(str(heavy), allow_implausible=True)
    assert "outweighs the rest of the arm" in str(e.value) and "det(M(θ2) + diag" not in str(e.value)


def test_plant_file_with_three_joints_is_rejected(robot: "dd.Robot", tmp_path: Path) -> None:
    f = tmp_path / "plant.toml"
    f.write_text("".join("[[joints]]\nstiffness = 5000.0\n" for _ in range(3)))
    with pytest.raises(config.ConfigFileError, match=r"joints: at most 2 entries, got 3"):
        config.load_plant(robot, f)
    f.write_text("".join("[[joints]]\nstiffness = 5000.0\n" for _ in range(2)))
    assert config.load_plant(robot, f).joints[1].stiffness == 5000.0


def test_phase_current_servo_without_phase_currents_faults(robot: "dd.Robot") -> None:
    cfg = dd.ServoConfig.paper_default(robot)
    cfg.current_input = dd.CurrentInput.PhaseCurrents
    servo = dd.Servo(robot, cfg)
    servo.reset([0.0, 0.0])
    out = servo.step([0.0, 0.0], [0, 0], [0, 0], [0, 0], [0, 0])  # no phase_currents given
    assert "NonFiniteInput" in dd.fault_names(out.faults)
    assert not out.pwm_enabled
