"""Model core against independent references: Pinocchio (dynamics), Ruckig (S-curve), SciPy (quadrature)."""
from __future__ import annotations

import math

import numpy as np
import pytest

import ddscara as dd

pin = pytest.importorskip("pinocchio")
ruckig = pytest.importorskip("ruckig")


# ---------------------------------------------------------------- Pinocchio cross-check
def random_params(rng: np.random.Generator, geared: bool) -> "dd.RobotParams":
    p = dd.Robot.paper_ddscara().params
    joints = p.joints
    for j in joints:
        j.link_length = rng.uniform(0.1, 0.5)
        j.com_distance = rng.uniform(0.02, j.link_length)
        j.link_mass = rng.uniform(0.2, 5.0)
        j.link_inertia = rng.uniform(0.0, 0.05)
        j.rotor_inertia = rng.uniform(0.0, 0.01)
        j.ratio = rng.uniform(1.0, 150.0) if geared else 1.0
        j.viscous = rng.uniform(0.0, 0.1)
        j.coulomb = rng.uniform(0.0, 0.5)
        j.torque_constant = rng.uniform(0.2, 3.0)
    p.joints = joints
    p.elbow_body = dd.LumpedBody(rng.uniform(0, 3), rng.uniform(0, 0.01))
    p.payload = dd.LumpedBody(rng.uniform(0, 3), rng.uniform(0, 0.01))
    return p


def pinocchio_model(p: "dd.RobotParams") -> "pin.Model":
    """The same arm built body by body in Pinocchio: two revolute-z joints, each carrying its bare
    link and its lumped body as separate inertias (no folding), rotor inertia as armature J N²."""
    j0, j1 = p.joints
    model = pin.Model()
    model.gravity = pin.Motion.Zero()

    def body(mass: float, x: float, izz: float) -> "pin.Inertia":
        return pin.Inertia(mass, np.array([x, 0.0, 0.0]), np.diag([1e-9, 1e-9, izz]))

    jid0 = model.addJoint(0, pin.JointModelRZ(), pin.SE3.Identity(), "shoulder")
    model.appendBodyToJoint(jid0, body(j0.link_mass, j0.com_distance, j0.link_inertia), pin.SE3.Identity())
    model.appendBodyToJoint(jid0, body(p.elbow_body.mass, j0.link_length, p.elbow_body.inertia), pin.SE3.Identity())
    placement = pin.SE3(np.eye(3), np.array([j0.link_length, 0.0, 0.0]))
    jid1 = model.addJoint(jid0, pin.JointModelRZ(), placement, "elbow")
    model.appendBodyToJoint(jid1, body(j1.link_mass, j1.com_distance, j1.link_inertia), pin.SE3.Identity())
    model.appendBodyToJoint(jid1, body(p.payload.mass, j1.link_length, p.payload.inertia), pin.SE3.Identity())
    model.armature = np.array([j.rotor_inertia * j.ratio**2 for j in (j0, j1)])
    return model


@pytest.mark.parametrize("geared", [False, True])
def test_dynamics_match_pinocchio(rng: np.random.Generator, geared: bool) -> None:
    for _ in range(3):  # three random parameter sets per case
        p = random_params(rng, geared)
        r = dd.Robot(p)
        model = pinocchio_model(p)
        data = model.createData()
        N = np.array([j.ratio for j in p.joints])
        Bv = np.array([j.viscous for j in p.joints])
        Fc = np.array([j.coulomb for j in p.joints])
        for _ in range(20):
            q, v, a = rng.uniform(-3, 3, 2), rng.uniform(-3, 3, 2), rng.uniform(-30, 30, 2)
            M_pin = pin.crba(model, data, q)
            M_pin = np.triu(M_pin) + np.triu(M_pin, 1).T
            M_ref = M_pin - np.diag(model.armature)
            np.testing.assert_allclose(r.mass_matrix(q), M_ref, rtol=0, atol=1e-10)
            # Link-side torque: RNEA without the armature.
            model_bare = pinocchio_model(p)
            model_bare.armature = np.zeros(2)
            tau_link = pin.rnea(model_bare, model_bare.createData(), q, v, a)
            np.testing.assert_allclose(r.link_torque(q, v, a), tau_link, rtol=0, atol=1e-10)
            # Forward dynamics: link-side generalized force N ∘ (τ - friction of eq. 18).
            tau = rng.uniform(-5, 5, 2)
            gen = N * (tau - Bv * N * v - Fc * np.sign(N * v))
            acc_pin = pin.aba(model, data, q, v, gen)
            np.testing.assert_allclose(r.forward_dynamics(q, v, tau), acc_pin, rtol=1e-10, atol=1e-10)


def test_vectorized_state_functions(robot: "dd.Robot", rng: np.random.Generator) -> None:
    q, v, a = (rng.uniform(-2, 2, (7, 2)) for _ in range(3))
    many = robot.motor_torque(q, v, a)
    assert many.shape == (7, 2)
    for k in range(7):
        np.testing.assert_allclose(many[k], robot.motor_torque(q[k], v[k], a[k]), rtol=0, atol=0)
    assert robot.mass_matrix(q).shape == (7, 2, 2)
    assert robot.forward_kinematics(q).shape == (7, 2)
    i_ff = robot.feedforward_current(q, v, a)
    np.testing.assert_allclose(i_ff, many / np.array([2.0, 0.7]), rtol=1e-14)  # eq. (25), Kt of Table 4
    with pytest.raises(ValueError, match=r"shape \(3,\)"):
        robot.mass_matrix(np.zeros(3))
    with pytest.raises(ValueError, match="rows"):
        robot.motor_torque(q, v[:3], a)


def test_inverse_kinematics_branches_and_errors(robot: "dd.Robot") -> None:
    xy = np.array([[0.18, 0.10], [0.275, 0.27], [0.0, 0.39]])
    for elbow in (+1, -1):
        q = robot.inverse_kinematics(xy, elbow=elbow)
        np.testing.assert_allclose(robot.forward_kinematics(q), xy, atol=1e-12)
        assert np.all(elbow * q[:, 1] >= 0)
    with pytest.raises(ValueError, match="outside the workspace"):
        robot.inverse_kinematics([0.5, 0.3])
    info = robot.reachability([0.5, 0.0])
    assert not info["reachable"] and math.isclose(info["distance_outside"], 0.1, abs_tol=1e-12)


def test_from_params_and_validation() -> None:
    r = dd.Robot.from_params(link_length=(0.3, 0.2), com_distance=(0.15, 0.1), link_mass=(2.0, 1.0))
    a, b, c = r.inertia_coefficients
    assert math.isclose(b, 1.0 * 0.3 * 0.1)
    assert math.isclose(c, 1.0 * 0.1**2)
    assert math.isclose(a, 2.0 * 0.15**2 + 1.0 * (0.3**2 + 0.1**2))
    with pytest.raises(dd.ConfigError, match=r"joints\[0\].ratio = 0.5"):
        dd.Robot.from_params(link_length=(0.3, 0.2), com_distance=(0.15, 0.1), link_mass=(2.0, 1.0), ratio=(0.5, 1))


def test_robot_file_round_trip(tmp_path, robot: "dd.Robot") -> None:
    path = tmp_path / "robot.toml"
    robot.save(str(path))
    again = dd.Robot.load(str(path))
    q, v, a = np.array([0.2, 1.0]), np.array([1.0, -2.0]), np.array([10.0, 5.0])
    np.testing.assert_array_equal(again.motor_torque(q, v, a), robot.motor_torque(q, v, a))
    bad = tmp_path / "bad.toml"
    bad.write_text("[joint1]\nratio = 0.5\n")
    with pytest.raises(dd.RobotFileError, match=r"bad.toml: joint1.ratio = 0.5 is invalid"):
        dd.Robot.load(str(bad))


# ---------------------------------------------------------------- S-curve vs Ruckig
@pytest.mark.parametrize("tm,alpha,beta", [(0.4, 0.2, 0.2), (0.3, 0.2, 0.2), (0.45, 0.4, 0.1), (0.4, 0.1, 0.0),
                                           (0.35, 0.8, 0.2)])
def test_scurve_duration_equals_ruckig_time_optimal(tm: float, alpha: float, beta: float) -> None:
    q0, q1 = np.array([-0.52, 2.06]), np.array([0.51, 0.54])
    traj = dd.scurve(q0, q1, tm, alpha=alpha, beta=beta)
    otg = ruckig.Ruckig(2)
    inp = ruckig.InputParameter(2)
    inp.current_position, inp.target_position = list(q0), list(q1)
    inp.current_velocity = inp.current_acceleration = [0.0, 0.0]
    inp.target_velocity = inp.target_acceleration = [0.0, 0.0]
    inp.max_velocity = list(traj.peak_velocity * (1 + 1e-12))
    inp.max_acceleration = list(traj.peak_acceleration * (1 + 1e-12))
    inp.max_jerk = list(traj.peak_jerk * (1 + 1e-12))
    out = ruckig.Trajectory(2)
    result = otg.calculate(inp, out)
    assert result in (ruckig.Result.Working, ruckig.Result.Finished)
    assert out.duration == pytest.approx(tm, rel=1e-8)
    for t in np.linspace(0, tm, 17):
        p_r, v_r, a_r = out.at_time(t)
        q, v, a = traj.sample(float(t))
        np.testing.assert_allclose(q, p_r, atol=1e-8)
        np.testing.assert_allclose(v, v_r, atol=1e-6)


def test_scurve_errors() -> None:
    with pytest.raises(dd.ConfigError, match="tm = 0 is invalid"):
        dd.scurve([0, 0], [1, 1], 0.0)
    with pytest.raises(dd.ConfigError, match="beta"):
        dd.scurve([0, 0], [1, 1], 0.4, beta=1.0)


def test_sample_shapes() -> None:
    traj = dd.scurve([0, 0], [1, 2], 0.4)
    q, v, a = traj.sample(0.1)
    assert q.shape == v.shape == a.shape == (2,)
    q, v, a = traj.sample(np.linspace(0, 0.4, 11))
    assert q.shape == (11, 2)
    np.testing.assert_allclose(q[-1], [1, 2])


# ---------------------------------------------------------------- copper loss vs SciPy
def test_copper_loss_against_scipy_quad(robot: "dd.Robot") -> None:
    integrate = pytest.importorskip("scipy.integrate")
    qa = robot.inverse_kinematics([0.18, 0.10])
    qb = robot.inverse_kinematics([0.275, 0.27])
    traj = dd.scurve(qa, qb, 0.4)
    kt, res = robot.torque_constant, robot.resistance

    def power(t: float, axis: int) -> float:
        q, v, a = traj.sample(t)
        i = robot.motor_torque(q, v, a)[axis] / kt[axis]
        return i * i * res[axis]

    pts = traj.breakpoints()
    ref = [integrate.quad(power, 0, 0.4, args=(k,), points=pts, epsabs=1e-13, epsrel=1e-12, limit=200)[0] for k in (0, 1)]
    np.testing.assert_allclose(dd.copper_loss(robot, traj), ref, rtol=1e-9)
    seq = dd.TrajectorySequence()
    seq.add_move(traj).add_rest(0.1)
    np.testing.assert_allclose(dd.copper_loss(robot, seq), ref, rtol=1e-9)


def test_params_is_a_copy(robot: "dd.Robot") -> None:
    """Editing robot.params must not change the validated model behind its precomputed coefficients."""
    before = robot.motor_torque([0.1, 0.5], [1.0, 1.0], [5.0, 5.0])
    p = robot.params
    p.payload = dd.LumpedBody(9.0, 0.0)
    robot.params.payload = dd.LumpedBody(9.0, 0.0)
    assert robot.params.payload.mass == 1.55
    np.testing.assert_array_equal(robot.motor_torque([0.1, 0.5], [1.0, 1.0], [5.0, 5.0]), before)
    heavier = dd.Robot(p)
    assert heavier.motor_torque([0.1, 0.5], [1.0, 1.0], [5.0, 5.0])[0] > before[0]
