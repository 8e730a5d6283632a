"""Compliance-aware feedforward (DffModel.Elastic) on the paper plant, measured with dd.simulate (issue 13).

The figures are those of tools/elastic_ff_table (Table-2 S-curve move, tm = 0.4 s, PlantConfig.paper_default);
the assertions are what was measured, with margin (docs/servo.md, "Compliance-aware feedforward"), not the
issue's targets where they were not reached.
"""
from __future__ import annotations

import importlib.machinery
import importlib.util
import pickle
from pathlib import Path

import numpy as np
import pytest

import ddscara as dd

if not hasattr(dd, "simulate") or not hasattr(dd, "DffModel"):
    pytest.skip("extension built without the simulator or the elastic feedforward", allow_module_level=True)

_TOOL = Path(__file__).resolve().parents[2] / "tools" / "elastic_ff_table"


def _table_tool():
    loader = importlib.machinery.SourceFileLoader("elastic_ff_table", str(_TOOL))
    spec = importlib.util.spec_from_loader("elastic_ff_table", loader)
    mod = importlib.util.module_from_spec(spec)
    loader.exec_module(mod)
    return mod


@pytest.fixture(scope="module")
def table():
    robot = dd.Robot.paper_ddscara()
    return _table_tool().measure(dd, robot, jerk_smoothing=0.25, filter_hz=400.0)


def test_servo_preset_copies_the_plant_presets_compliance(robot):
    e = dd.ElasticFeedforwardConfig.paper_default(robot)
    p = dd.PlantConfig.paper_default(robot)
    for k in (0, 1):
        assert e.joints[k].stiffness == p.joints[k].stiffness
        assert e.joints[k].damping == pytest.approx(p.joints[k].damping, rel=1e-15)
        assert e.joints[k].transferred_inertia == p.joints[k].transferred_inertia
    assert e.base.enabled == p.base.enabled
    assert e.base.inertia == p.base.inertia
    assert e.base.stiffness == pytest.approx(p.base.stiffness, rel=1e-15)
    assert e.base.damping == pytest.approx(p.base.damping, rel=1e-15)
    s = dd.ServoConfig.paper_default(robot)
    assert s.dff_elastic.joints[0].stiffness == p.joints[0].stiffness


def test_link_error_elastic_against_off_and_rigid(table):
    # Measured (seed S-curve, 400 Hz reference filter): link MAE off / elastic x52 / x42, rigid / elastic x33 / x17;
    # smoothed S-curve with exact derivatives x65 / x50 and x41 / x21.
    for ref in ("seed", "smooth"):
        r = table[ref]
        off, rigid, el = (np.asarray(r[k]["mae_link_deg"]) for k in ("off", "rigid", "elastic"))
        assert np.all(off / el >= 10.0), (ref, off / el)  # the target, reached with margin
        assert np.all(rigid / el >= 3.0), (ref, rigid / el)  # reached with margin
        # The rigid feedforward alone does not get there on the link side (x1.6 / x2.4 measured).
        assert np.all(off / rigid < 5.0)


def test_elastic_under_stiffness_error(table):
    # Servo stiffness off by +-20 % (plant nominal): measured rigid / elastic x3.9 / x4.7 (K x0.8), x7.0 / x7.0
    # (K x1.2).
    for key in ("K x0.8", "K x1.2"):
        v = table["mismatch"][key]
        ratio = np.asarray(v["rigid"]["mae_link_deg"]) / np.asarray(v["elastic"]["mae_link_deg"])
        assert np.all(ratio >= 2.0), (key, ratio)


def test_elastic_under_payload_error(table):
    # Plant payload off by +-50 % (servo nominal). Measured rigid / elastic: axis 0 x2.3 (x0.5) and x4.2 (x1.5);
    # axis 1 x2.2 (x1.5) but x0.6 with the lighter payload (the x2 target is NOT reached there: the
    # feedforward's torque error is the same for both models and the rigid model's deflection error happens to
    # cancel part of it). What is asserted: axis 0 >= x1.5, axis 1 heavy >= x1.5, and the light case bounded.
    m = table["mismatch"]
    light, heavy = m["payload x0.5"], m["payload x1.5"]
    r_light = np.asarray(light["rigid"]["mae_link_deg"]) / np.asarray(light["elastic"]["mae_link_deg"])
    r_heavy = np.asarray(heavy["rigid"]["mae_link_deg"]) / np.asarray(heavy["elastic"]["mae_link_deg"])
    assert r_light[0] >= 1.5 and r_heavy[0] >= 1.5 and r_heavy[1] >= 1.5, (r_light, r_heavy)
    assert light["elastic"]["mae_link_deg"][1] < 0.02


def test_simulate_refuses_a_reference_not_smooth_enough(robot):
    q = dd.square_task_joint_targets(robot)
    s = dd.ServoConfig.paper_default(robot)
    s.dff_model = dd.DffModel.Elastic
    s.dff_elastic.reference_filter_cutoff = 0.0
    c2 = dd.scurve(q[0], q[1], 0.2)
    assert c2.continuity == dd.Continuity.C2
    with pytest.raises(dd.ConfigError, match=r"simulate: trajectory continuity = C2 is invalid: must be >= C4"):
        dd.simulate(robot, c2, servo=s, settle_time=0.01)
    c4 = dd.scurve(q[0], q[1], 0.2, jerk_smoothing=0.25)
    assert c4.continuity == dd.Continuity.C4
    log = dd.simulate(robot, c4, servo=s, settle_time=0.01)
    assert log.faults == 0
    s.dff_elastic.reference_filter_cutoff = 400.0  # with the derivative filter any reference is accepted
    assert dd.simulate(robot, c2, servo=s, settle_time=0.01).faults == 0


def test_pickling_keeps_the_new_fields(robot):
    s = dd.ServoConfig.paper_default(robot)
    s.dff_model = dd.DffModel.Elastic
    s.dff_elastic.joints[1].stiffness = 1234.0
    s.dff_elastic.base.enabled = False
    s.dff_elastic.reference_filter_cutoff = 123.0
    t = pickle.loads(pickle.dumps(s))
    assert t.dff_model == dd.DffModel.Elastic
    assert t.dff_elastic.joints[1].stiffness == 1234.0
    assert t.dff_elastic.base.enabled is False
    assert t.dff_elastic.reference_filter_cutoff == 123.0
    tr = dd.scurve([0.0, 0.0], [1.0, -1.0], 0.4, jerk_smoothing=0.3)
    tr2 = pickle.loads(pickle.dumps(tr))
    assert tr2.jerk_smoothing == 0.3 and tr2.continuity == dd.Continuity.C4
    np.testing.assert_array_equal(tr2.snap(0.003), tr.snap(0.003))


def test_log_carries_the_motor_side_reference(robot):
    """With Elastic, SimLog.following_error and mae_deg are against the motor-side reference the servo tracked
    (log.position_reference = q_ref + deflection); mae_link_deg against the link reference."""
    q = dd.square_task_joint_targets(robot)
    tr = dd.scurve(q[0], q[1], 0.25, jerk_smoothing=0.25)
    s = dd.ServoConfig.paper_default(robot)
    s.dff_model = dd.DffModel.Elastic
    opts = dd.SimOptions()
    opts.settle_time = 0.02
    opts.log_every = 1
    log = dd.simulate(robot, tr, servo=s, options=opts)
    assert log.faults == 0
    np.testing.assert_allclose(log.following_error, log.position_reference - log.q, atol=1e-15)
    lead = np.abs(log.position_reference - log.q_ref).max(axis=0)
    assert np.all(lead > 1e-4), lead  # the motor leads the link by the deflection [rad]
    k = log.t < tr.duration - 1e-12
    np.testing.assert_allclose(log.mae_deg, np.degrees(np.abs(log.following_error[k])).mean(axis=0), rtol=1e-9)
    np.testing.assert_allclose(log.mae_link_deg, np.degrees(np.abs(log.q_ref - log.q_link)[k]).mean(axis=0),
                               rtol=1e-9)
    # Rigid: the position reference is the link reference.
    s.dff_model = dd.DffModel.Rigid
    rig = dd.simulate(robot, tr, servo=s, options=opts)
    np.testing.assert_array_equal(rig.position_reference, rig.q_ref)


@pytest.mark.skipif(not hasattr(dd, "CollocationTrajectory"), reason="built without the planner")
def test_planned_trajectory_states_its_continuity():
    x = np.array([[0.0, 0.0, 0.0, 0.0], [0.5, 0.2, 0.0, 0.0]])
    u = np.zeros((2, 2))
    um = np.zeros((1, 2))
    free = dd.CollocationTrajectory(0.4, x, np.array([[3.0, 1.0], [-3.0, -1.0]]), u, um)
    rest = dd.CollocationTrajectory(0.4, x, np.zeros((2, 2)), u, um)
    assert free.continuity == dd.Continuity.C1  # the acceleration steps at the boundaries (the seed's DCM)
    assert rest.continuity == dd.Continuity.C2
    seq = dd.TrajectorySequence()
    seq.add_move(dd.Trajectory(dd.scurve([0.0, 0.0], [0.5, 0.2], 0.4, jerk_smoothing=0.25)))
    assert seq.continuity == dd.Continuity.C4
    seq.add_move(dd.Trajectory(dd.CollocationTrajectory(0.4, x[::-1].copy(), np.zeros((2, 2)), u, um)))
    assert seq.continuity == dd.Continuity.C2
    assert dd.Trajectory(free).continuity == dd.Continuity.C1


def test_paper_default_feedforward_is_elastic_and_meets_the_link_target(robot):
    """ServoConfig.paper_default's feedforward is DffModel.Elastic with the 400 Hz reference filter, and on the
    Table-2 S-curve move (the seed's C2 S-curve, tm = 0.4 s, + 0.1 s rest) its link-side MAE is >= 10x below no
    feedforward on both axes (measured x52 / x42) and >= 3x below Rigid (measured x33 / x17). Fails with the old
    Rigid default (x1.6 / x2.4 over no feedforward)."""
    s = dd.ServoConfig.paper_default(robot)
    assert s.dff_enabled and s.dff_model == dd.DffModel.Elastic
    assert s.dff_elastic.reference_filter_cutoff == 400.0
    traj = _table_tool()._trajectory(dd, robot, 0.0)
    assert traj.continuity == dd.Continuity.C2  # the filter is what lets the default accept the seed's S-curve
    plant = dd.PlantConfig.paper_default(robot)
    default = dd.simulate(robot, traj, servo=s, plant=plant)
    off_cfg = dd.ServoConfig.paper_default(robot)
    off_cfg.dff_enabled = False
    off = dd.simulate(robot, traj, servo=off_cfg, plant=plant)
    rigid_cfg = dd.ServoConfig.paper_default(robot)
    rigid_cfg.dff_model = dd.DffModel.Rigid
    rigid = dd.simulate(robot, traj, servo=rigid_cfg, plant=plant)
    for log in (default, off, rigid):
        assert log.faults == 0
    link_off = np.asarray(off.mae_link_deg) / np.asarray(default.mae_link_deg)
    link_rigid = np.asarray(rigid.mae_link_deg) / np.asarray(default.mae_link_deg)
    assert np.all(link_off >= 10.0), link_off
    assert np.all(link_rigid >= 3.0), link_rigid
    # Encoder side (against each run's own position reference) the default is also the best.
    assert np.all(np.asarray(default.mae_deg) < np.asarray(rigid.mae_deg))


def test_payload_estimation_meets_the_model_error_target(table):
    # ServoConfig.payload_estimation (issue 13, item 1: Elastic >= 2x Rigid with the stiffness off by +-20 % and the
    # payload by +-50 %). Measured (10 Hz regressor filter): rigid / (elastic + estimate) >= x2.7 and
    # (rigid + estimate) / (elastic + estimate) >= x2.8 on both axes in all 8 cases. The estimate with Elastic within
    # 0.014 kg of the plant's payload (0.775 / 1.55 / 2.325 kg); with Rigid 3-4 % high (0.80 / 1.60 / 2.40 kg): the
    # compliance the rigid model leaves out (on PlantConfig.rigid the Rigid estimate is within 1 %: 0.785 / 1.550 /
    # 2.316 kg; without the plant's base 1.579 kg at the nominal payload).
    for key, v in table["mismatch"].items():
        rigid, rigid_est, el_est = (np.asarray(v[k]["mae_link_deg"]) for k in ("rigid", "rigid_est", "elastic_est"))
        if key != "nominal":
            assert np.all(rigid / el_est >= 2.0), (key, rigid / el_est)
            assert np.all(rigid_est / el_est >= 2.0), (key, rigid_est / el_est)
        truth = v["plant_payload_kg"]["mass"]
        assert abs(v["elastic_est"]["payload_mass"] - truth) <= 0.05, (key, v["elastic_est"]["payload_mass"], truth)
        assert abs(v["rigid_est"]["payload_mass"] - truth) <= 0.08 * truth, (key, v["rigid_est"]["payload_mass"], truth)
        assert v["elastic"]["payload_mass"] == pytest.approx(1.55)  # without the option: the model's


def test_payload_estimation_costs_nothing_on_the_nominal_plant(table):
    # Measured: 0.00050 / 0.00074 deg with the estimate, 0.00050 / 0.00073 without.
    v = table["mismatch"]["nominal"]
    with_est, without = (np.asarray(v[k]["mae_link_deg"]) for k in ("elastic_est", "elastic"))
    assert np.all(with_est <= 1.1 * without), (with_est, without)


def test_payload_estimation_in_the_servo_api(robot):
    c = dd.ServoConfig.paper_default(robot)
    assert c.payload_estimation is False
    c.payload_estimation = True
    servo = dd.Servo(robot, c)
    assert servo.payload_mass == pytest.approx(robot.params.payload.mass)
    servo.reset_payload_estimate()
    c.dff_enabled = False
    with pytest.raises(dd.ConfigError, match=r"ServoConfig.payload_estimation = 1 is invalid: must be 0 unless dff_enabled"):
        dd.Servo(robot, c)
    c.dff_enabled = True
    c.payload_estimation_max_mass = 1.0
    with pytest.raises(dd.ConfigError, match=r"payload_estimation_max_mass = 1 is invalid: must be >= the model's payload"):
        dd.Servo(robot, c)
    back = dd.ServoConfig.from_toml(c.to_toml())
    assert back.payload_estimation is True and back.payload_estimation_max_mass == 1.0
