"""ddscara.batch (plan_many, simulate_many, sweep; serial and on a Dask LocalCluster of worker
processes), `ddscara sweep`, and pickling of what crosses processes (issue 10 item, issue 15)."""
from __future__ import annotations

import copy
import math
import pickle
import subprocess
import sys
import textwrap
from pathlib import Path
from typing import Any

import numpy as np
import pytest

import ddscara as dd
from ddscara import batch

sys.path.insert(0, str(Path(__file__).resolve().parent))
from config_py_reference import legacy_config  # noqa: E402

#: Python-visible data attributes of a bound struct, found by reflection (the former config.py's),
#: independent of the C++ field lists that pickling uses, so a field pickling forgets shows up.
public_fields = legacy_config().public_fields

DEG = math.pi / 180.0
OPTS_SEGMENTS = 20


# ----------------------------------------------------------------------------- comparison helpers
def _is_bound(v: Any) -> bool:
    return type(v).__module__.startswith("ddscara") and not hasattr(type(v), "__members__")


def assert_same(a: Any, b: Any, path: str = "") -> None:
    """Exact equality of two values, recursing into bound structs (every public field), sequences,
    dicts and arrays; NaN equals NaN; bound objects are also compared by their pickled state."""
    if _is_bound(a):
        assert type(a) is type(b), path
        fields = public_fields(a)
        for f in fields:
            va, vb = getattr(a, f), getattr(b, f)
            if callable(va) and not _is_bound(va):
                continue
            assert_same(va, vb, f"{path}.{f}")
        if hasattr(a, "__getstate__"):
            assert_same(a.__getstate__(), b.__getstate__(), f"{path}.__getstate__()")
        return
    if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        a_, b_ = np.asarray(a), np.asarray(b)
        assert a_.shape == b_.shape and a_.dtype == b_.dtype, path
        assert np.array_equal(a_, b_, equal_nan=a_.dtype.kind in "fc"), path
        return
    if isinstance(a, (list, tuple)):
        assert isinstance(b, (list, tuple)) and len(a) == len(b), path
        for k, (x, y) in enumerate(zip(a, b)):
            assert_same(x, y, f"{path}[{k}]")
        return
    if isinstance(a, dict):
        assert isinstance(b, dict) and a.keys() == b.keys(), path
        for k in a:
            assert_same(a[k], b[k], f"{path}[{k!r}]")
        return
    if isinstance(a, float) and isinstance(b, float) and math.isnan(a):
        assert math.isnan(b), path
        return
    assert type(a) is type(b) and a == b, f"{path}: {a!r} != {b!r}"


def roundtrip(x: Any) -> Any:
    return pickle.loads(pickle.dumps(x, protocol=pickle.HIGHEST_PROTOCOL))


def perturb(obj: Any, k: list[int]) -> None:
    """Changes every public scalar field of a bound struct (recursively) to a value different from
    the current one, so a field the pickle forgets shows up in the round trip."""
    for f in public_fields(obj):
        v = getattr(obj, f)
        k[0] += 1
        if isinstance(v, bool):
            setattr(obj, f, not v)
        elif hasattr(type(v), "__members__"):
            members = list(type(v).__members__.values())
            setattr(obj, f, members[(members.index(v) + 1) % len(members)])
        elif isinstance(v, int):
            setattr(obj, f, v + 3 + k[0])
        elif isinstance(v, float):
            setattr(obj, f, (v * 1.37 + 0.0113 * k[0]) if math.isfinite(v) else 0.25 * k[0])
        elif isinstance(v, np.ndarray):
            setattr(obj, f, v * 1.37 + 0.0113 * k[0])
        elif isinstance(v, list) and v and all(isinstance(x, int) and not isinstance(x, bool) for x in v):
            setattr(obj, f, [x + 5 + i for i, x in enumerate(v)])
        elif isinstance(v, str):
            pass  # no free-text fields in these structs
        elif type(v).__name__ == "PostureSchedule":
            knots = np.array([[-1.0, 600.0 + k[0], 0.05, 650.0, 0.5], [0.3, 700.0, 0.06, 720.0, 0.45],
                              [1.2, 800.0, 0.04, 850.0, 0.55]])
            setattr(obj, f, dd.PostureSchedule.pchip(knots))
        elif isinstance(v, (tuple, list)) and v and _is_bound(v[0]):
            for item in v:  # live references (ServoConfig.axes, FilterBankConfig.slots, PlantConfig.joints)
                perturb(item, k)
        elif _is_bound(v):
            perturb(v, k)
            try:
                setattr(obj, f, v)
            except AttributeError:
                pass


def assert_differs_everywhere(a: Any, b: Any, path: str = "") -> None:
    """Every scalar leaf of a differs from b's (checks that perturb() reached every field)."""
    if _is_bound(a) and type(a).__name__ != "PostureSchedule":
        for f in public_fields(a):
            va, vb = getattr(a, f), getattr(b, f)
            if isinstance(va, str) or (callable(va) and not _is_bound(va)):
                continue
            assert_differs_everywhere(va, vb, f"{path}.{f}")
    elif isinstance(a, (tuple, list)) and a and _is_bound(a[0]):
        for k, (x, y) in enumerate(zip(a, b)):
            assert_differs_everywhere(x, y, f"{path}[{k}]")
    elif type(a).__name__ == "PostureSchedule":
        assert not np.array_equal(a.knots, b.knots), path
    else:
        assert not np.array_equal(np.asarray(a), np.asarray(b)), f"{path} was not perturbed"


# ----------------------------------------------------------------------------- pickling (issue 10)
def test_robot_pickle_round_trip_every_field_and_plans_to_the_bit(robot: "dd.Robot") -> None:
    p = robot.params
    j = p.joints
    # Values with full 53-bit mantissas (not short decimals) so the TOML text must carry 17 digits.
    j[0].rotor_inertia = 0.004 * (1 + 1 / 3)
    j[1].torque_constant = 0.7 * math.pi / 3
    j[0].resistance = 0.69 * (1 + 2 ** -50)
    p.joints = j
    pl = p.payload
    pl.mass = 1.55 / 3
    p.payload = pl
    r = dd.Robot(p)
    r2 = roundtrip(r)
    assert_same(r.params, r2.params)
    assert r2.to_toml() == r.to_toml()
    assert_same(roundtrip(r.params), r.params)
    q0, q1 = np.array([-30.0, 118.0]) * DEG, np.array([29.0, 31.0]) * DEG
    a = dd.plan_ptp(r, q0, q1, 0.4, segments=OPTS_SEGMENTS)
    b = dd.plan_ptp(r2, q0, q1, 0.4, segments=OPTS_SEGMENTS)
    assert a.ok and b.ok
    assert a.loss == b.loss  # to the last bit
    assert np.array_equal(a.z, b.z)


def test_robot_unpickle_refuses_a_foreign_state() -> None:
    r = dd.Robot.paper_ddscara()
    for state in ((99, r.to_toml()), (1,), ()):
        with pytest.raises(ValueError, match="cannot unpickle Robot"):
            dd.Robot.__new__(dd.Robot).__setstate__(state)
    with pytest.raises(ValueError, match="cannot unpickle PlanOptions"):
        dd.PlanOptions.__new__(dd.PlanOptions).__setstate__((1, 50))


def test_plan_and_options_pickle_round_trip(robot: "dd.Robot") -> None:
    o = dd.PlanOptions()
    perturb(o, [0])
    o.ipopt_string_options = {"mu_strategy": "adaptive"}
    o.ipopt_int_options = {"max_soc": 3}
    o.ipopt_num_options = {"bound_push": 1e-3 / 3}
    assert_differs_everywhere(o, dd.PlanOptions())
    assert_same(roundtrip(o), o)

    q0, q1 = np.array([-30.0, 118.0]) * DEG, np.array([29.0, 31.0]) * DEG
    plan = dd.plan_ptp(robot, q0, q1, 0.4, segments=OPTS_SEGMENTS)
    assert plan.ok
    p2 = roundtrip(plan)
    assert_same(p2, plan)  # every property and the full state (multipliers, end points, ...)
    t = np.linspace(0.0, 0.4, 57)
    for x, y in zip(plan.trajectory.sample(0.123), p2.trajectory.sample(0.123)):
        assert np.array_equal(x, y)
    assert np.array_equal(plan.trajectory.torque(0.3), p2.trajectory.torque(0.3))
    assert_same(dd.Trajectory(p2.trajectory).sample(t), dd.Trajectory(plan.trajectory).sample(t))
    # The hidden warm-start data (multipliers) survived: a warm re-solve is the same to the bit.
    w1 = dd.plan_ptp(robot, q0 + 0.01, q1, 0.4, segments=OPTS_SEGMENTS, warm_start=plan)
    w2 = dd.plan_ptp(robot, q0 + 0.01, q1, 0.4, segments=OPTS_SEGMENTS, warm_start=p2)
    assert w1.loss == w2.loss and w1.iterations == w2.iterations
    # A failed plan (no Ipopt run: infeasible pre-check) also round-trips.
    bad = dd.plan_ptp(robot, q0, q1, 0.01, segments=OPTS_SEGMENTS)
    assert not bad.ok
    assert_same(roundtrip(bad), bad)


def test_scurve_and_collocation_trajectory_pickle() -> None:
    s = dd.scurve([0.1, -0.2], [0.9, 0.4], 0.37, alpha=0.15, beta=0.3)
    s2 = roundtrip(s)
    t = np.linspace(0, 0.37, 41)
    assert_same(s2.sample(t), s.sample(t))
    assert (s2.alpha, s2.beta, s2.duration) == (s.alpha, s.beta, s.duration)
    ct = dd.plan_ptp(dd.Robot.paper_ddscara(), [0.0, 1.0], [0.3, 0.8], 0.2, segments=OPTS_SEGMENTS).trajectory
    ct2 = roundtrip(ct)
    assert ct2.duration == ct.duration and ct2.breakpoints() == ct.breakpoints()
    for x in np.linspace(0, 0.2, 23):
        assert_same(ct2.sample(x), ct.sample(x))
        assert np.array_equal(ct2.torque(x), ct.torque(x))


def test_servo_config_pickle_every_field(robot: "dd.Robot") -> None:
    base = dd.ServoConfig.paper_default(robot)
    s = base.copy()
    perturb(s, [0])
    assert_differs_everywhere(s, base)
    s2 = roundtrip(s)
    assert_same(s2, s)
    # Polynomial schedules keep their coefficients and range.
    coeffs = np.zeros((4, 7))
    coeffs[:, 0] = [700.0, 0.05, 720.0, 0.5]
    coeffs[0, 1] = 13.0 / 3
    s.axes[1].filters.slots[2].schedule = dd.PostureSchedule.polynomial(coeffs, -1.5, 2.0)
    s3 = roundtrip(s)
    assert_same(s3, s)
    assert s3.axes[1].filters.slots[2].schedule.mode == dd.ScheduleMode.Polynomial
    assert np.array_equal(s3.axes[1].filters.slots[2].schedule.coefficients,
                          s.axes[1].filters.slots[2].schedule.coefficients)


def test_plant_config_and_sim_options_pickle_every_field(robot: "dd.Robot") -> None:
    base = dd.PlantConfig.paper_default(robot)
    p = copy.copy(base) if hasattr(base, "__copy__") else roundtrip(base)
    perturb(p, [0])
    assert_differs_everywhere(p, base)
    assert_same(roundtrip(p), p)
    o = dd.SimOptions()
    perturb(o, [0])
    assert_differs_everywhere(o, dd.SimOptions())
    assert_same(roundtrip(o), o)


def test_simlog_pickle_every_field(robot: "dd.Robot") -> None:
    traj = dd.scurve([0.0, 1.0], [0.3, 0.8], 0.05)
    log = dd.simulate(robot, traj, settle_time=0.01)
    assert log.ticks > 100
    log2 = roundtrip(log)
    assert_same(log2, log)
    assert np.array_equal(log2.current, log.current) and log2.current.shape == (len(log.t), 2)


# ----------------------------------------------------------------------------- serial paths
@pytest.fixture(scope="module")
def moves() -> list[tuple[np.ndarray, np.ndarray, float]]:
    r = dd.Robot.paper_ddscara()
    sq = batch.square_moves(r)
    return [(a, b, tm) for tm in (0.35, 0.5) for a, b in sq]


@pytest.fixture(scope="module")
def options() -> "dd.PlanOptions":
    o = dd.PlanOptions()
    o.segments = OPTS_SEGMENTS
    return o


def test_square_moves_are_the_square_task(robot: "dd.Robot") -> None:
    sq = batch.square_moves(robot)
    corners = dd.square_task_corners()
    assert len(sq) == 4
    for k, (a, b) in enumerate(sq):
        assert np.allclose(robot.forward_kinematics(a), corners[k], atol=1e-12)
        assert np.allclose(robot.forward_kinematics(b), corners[(k + 1) % 4], atol=1e-12)


def test_plan_many_serial_matches_plan_ptp_in_order(robot: "dd.Robot", moves: list, options: Any) -> None:
    plans = batch.plan_many(robot, moves, options=options, chunk_size=3)
    assert len(plans) == len(moves)
    for (a, b, tm), p in zip(moves, plans):
        ref = dd.plan_ptp(robot, a, b, tm, options=options)
        assert p.ok and p.tm == tm
        assert p.loss == ref.loss
        assert np.array_equal(p.q[0], a) and np.array_equal(p.q[-1], b)


def test_plan_many_failures_are_entries_not_exceptions(robot: "dd.Robot", options: Any) -> None:
    good = (np.array([-30.0, 118.0]) * DEG, np.array([29.0, 31.0]) * DEG, 0.4)
    cases = [good,
             (np.array([0.0, 3.0]), np.array([0.1, 0.2]), 0.4),  # θ2 = 172° beyond the ±150° limit
             (np.array([0.0, 1.0, 2.0]), np.array([0.1, 0.2]), 0.4),  # three angles
             (good[0], good[1]),  # no tm
             (good[0], good[1], 0.01)]  # infeasible: a Plan with its status, not an error
    out = batch.plan_many(robot, cases, options=options, chunk_size=2)
    assert out[0].ok
    for k in (1, 2, 3):
        assert isinstance(out[k], batch.CaseError) and out[k].index == k and not out[k].ok
    assert "3 entries" in out[2].message
    assert isinstance(out[4], dd.Plan) and out[4].status == dd.PlanStatus.Infeasible


def test_run_turns_a_lost_chunk_into_error_entries() -> None:
    def boom(shared: Any, chunk: list) -> list:
        raise RuntimeError("worker died")

    res = batch._run(boom, None, [[(0, None), (1, None)]], batch._lost, client=None, progress=False, label="x")
    assert [e.index for e in res[0]] == [0, 1] and "worker died" in res[0][0].message


def test_chunk_size_for() -> None:
    assert batch.chunk_size_for(60, 2) == 8
    assert batch.chunk_size_for(1, 100) == 1
    assert batch.chunk_size_for(10 ** 6, 2) == batch.MAX_AUTO_CHUNK


def test_apply_variant_and_its_errors(robot: "dd.Robot") -> None:
    r = batch.apply_variant(robot, {"torque_constant": [1.5, 0.9], "resistance": 0.5, "payload_mass": 2.0})
    assert np.array_equal(r.torque_constant, [1.5, 0.9]) and np.array_equal(r.resistance, [0.5, 0.5])
    assert r.params.payload.mass == 2.0
    assert r.params.joints[0].link_length == robot.params.joints[0].link_length
    with pytest.raises(ValueError, match="torque_constnt: unknown parameter"):
        batch.apply_variant(robot, {"torque_constnt": 1.0})
    with pytest.raises(ValueError, match="resistance"):
        batch.apply_variant(robot, {"resistance": -1.0})


def test_sweep_serial_rows_and_failure_rows(robot: "dd.Robot", options: Any, tmp_path: Path) -> None:
    pd = pytest.importorskip("pandas")
    variants = [{"name": "paper"}, {"name": "strong", "torque_constant": [2.4, 0.84]},
                {"name": "broken", "resistance": -0.5}]
    mv = batch.square_moves(robot)[:2]
    df = batch.sweep(robot, variants, mv, [0.4, 0.01], options=options)
    assert isinstance(df, pd.DataFrame) and len(df) == 3 * 2 * 2
    assert list(df["variant"].unique()) == ["paper", "strong", "broken"]
    broken = df[df["variant"] == "broken"]
    assert (~broken["ok"]).all() and broken["message"].str.contains("resistance").all()
    assert (broken["status"] == "Error").all()
    infeasible = df[(df["variant"] != "broken") & (df["tm_s"] == 0.01)]
    assert (infeasible["status"] == "Infeasible").all() and (~infeasible["ok"]).all()
    good = df[(df["variant"] == "paper") & (df["tm_s"] == 0.4)]
    for _, row in good.iterrows():
        ref = dd.plan_ptp(robot, mv[row["move"]][0], mv[row["move"]][1], 0.4, options=options)
        assert row["loss_J"] == ref.loss and row["ok"]
        assert row["peak_current0_A"] == pytest.approx(np.max(np.abs(ref.tau[:, 0])) / 2.0, rel=1e-15)
    strong = df[(df["variant"] == "strong") & (df["tm_s"] == 0.4)]
    assert (strong["torque_constant0"] == 2.4).all()
    # Kt x 1.2 on both axes scales every torque weight R/Kt² by 1/1.44: same optimum, loss / 1.44 (eq. 29).
    assert np.allclose(strong["loss_J"].to_numpy() * 1.44, good["loss_J"].to_numpy(), rtol=1e-6)
    out = batch.write_table(df, tmp_path / "s.csv")
    back = pd.read_csv(out)
    assert np.array_equal(back["loss_J"].to_numpy(), df["loss_J"].to_numpy(), equal_nan=True)
    pytest.importorskip("pyarrow")
    back = pd.read_parquet(batch.write_table(df, tmp_path / "s.parquet"))
    assert back.equals(df)


def test_simulate_many_serial(robot: "dd.Robot", options: Any) -> None:
    plan = dd.plan_ptp(robot, np.array([0.0, 1.0]), np.array([0.2, 0.9]), 0.1, options=options)
    trajs = [dd.scurve([0.0, 1.0], [0.2, 0.9], 0.1), plan, "not a trajectory"]
    so = dd.SimOptions()
    so.settle_time = 0.01
    out = batch.simulate_many(robot, trajs, options=so, full_log=True)
    assert [s.index for s in out] == [0, 1, 2]
    ref = dd.simulate(robot, trajs[0], options=so)
    assert out[0].ok and np.array_equal(out[0].copper_loss, ref.copper_loss)
    assert np.array_equal(out[0].peak_current, ref.peak_current) and out[0].log is not None
    assert out[1].ok and out[1].status == "Ok"
    assert out[2].status == "Error" and not out[2].ok


# ----------------------------------------------------------------------------- missing dask / pandas
def test_missing_dask_and_pandas_are_named(monkeypatch: pytest.MonkeyPatch, robot: "dd.Robot") -> None:
    monkeypatch.setitem(sys.modules, "dask.distributed", None)  # import fails as if not installed
    monkeypatch.setitem(sys.modules, "pandas", None)
    with pytest.raises(batch.MissingDependencyError, match=r"dask.*pip install 'ddscara\[dask\]'"):
        batch.plan_many(robot, [(np.zeros(2), np.array([0.1, 0.1]), 0.3)], client=object(), chunk_size=1)
    with pytest.raises(batch.MissingDependencyError, match=r"pandas.*pip install 'ddscara\[dask\]'"):
        batch.sweep(robot, [{}], [(np.zeros(2), np.array([0.1, 0.1]))], [0.3])
    with pytest.raises(batch.MissingDependencyError, match="local_client"):
        batch.local_client(1)


def test_import_and_serial_run_without_dask_or_pandas() -> None:
    code = textwrap.dedent("""
        import sys
        for m in ("dask", "distributed", "pandas"):
            sys.modules[m] = None
        import numpy as np, ddscara as dd
        from ddscara import batch
        out = batch.plan_many(dd.Robot.paper_ddscara(), [(np.zeros(2), np.array([0.2, 0.1]), 0.3)])
        assert out[0].ok, out
        print("ok")
    """)
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0 and r.stdout.strip() == "ok", r.stderr


# ----------------------------------------------------------------------------- on a LocalCluster
@pytest.fixture(scope="module")
def client() -> Any:
    pytest.importorskip("dask.distributed")
    c = batch.local_client(2)
    yield c
    cluster = c.cluster
    c.close()
    cluster.close()


def test_cluster_workers_are_processes_with_one_thread(client: Any) -> None:
    info = client.scheduler_info()["workers"]
    assert len(info) == 2 and all(w["nthreads"] == 1 for w in info.values())
    pids = client.run(lambda: __import__("os").getpid())
    assert len(set(pids.values())) == 2 and __import__("os").getpid() not in pids.values()


def test_plan_many_on_cluster_equals_serial(client: Any, robot: "dd.Robot", moves: list, options: Any) -> None:
    cases = list(moves) + [(np.array([0.0, 3.0]), np.array([0.1, 0.2]), 0.4)]
    serial = batch.plan_many(robot, cases, options=options)
    dist = batch.plan_many(robot, cases, options=options, client=client, chunk_size=3)
    assert len(dist) == len(serial)
    for a, b in zip(serial[:-1], dist[:-1]):
        assert isinstance(b, dd.Plan) and b.ok
        assert abs(a.loss - b.loss) <= 1e-9 * a.loss
        assert np.array_equal(a.z, b.z)  # in fact identical: the same deterministic solve
    assert isinstance(dist[-1], batch.CaseError) and dist[-1].index == len(cases) - 1
    assert dist[-1].message == serial[-1].message


def test_sweep_on_cluster_equals_serial(client: Any, robot: "dd.Robot", options: Any) -> None:
    pytest.importorskip("pandas")
    variants = [{"name": "paper"}, {"name": "light", "payload_mass": 0.5, "rotor_inertia": [0.003, 0.0006]},
                {"name": "broken", "torque_limit": [-1.0, 1.0]}]
    mv = batch.square_moves(robot)
    serial = batch.sweep(robot, variants, mv, [0.4], options=options)
    dist = batch.sweep(robot, variants, mv, [0.4], options=options, client=client)
    cols = [c for c in serial.columns if c != "solve_time_s"]
    assert serial[cols].equals(dist[cols])
    assert (~dist[dist["variant"] == "broken"]["ok"]).all()
    assert dist[dist["variant"] != "broken"]["ok"].all()


def test_simulate_many_on_cluster(client: Any, robot: "dd.Robot", options: Any) -> None:
    plan = dd.plan_ptp(robot, np.array([0.0, 1.0]), np.array([0.2, 0.9]), 0.1, options=options)
    s = dd.scurve([0.0, 1.0], [0.2, 0.9], 0.1)
    trajs = [s, plan, [s, 0.01], dd.Trajectory(s)]
    so = dd.SimOptions()
    so.settle_time = 0.01
    serial = batch.simulate_many(robot, trajs[:3], options=so)
    dist = batch.simulate_many(robot, trajs, options=so, client=client, full_log=True)
    for a, b in zip(serial, dist):
        assert b.ok and np.array_equal(a.copper_loss, b.copper_loss) and np.array_equal(a.mae_deg, b.mae_deg)
        assert b.log is not None and b.log.ticks > 0
    assert dist[3].status == "Error" and "cannot be sent to a worker" in dist[3].message


# ----------------------------------------------------------------------------- CLI
SWEEP_FILE = """
tm = [0.4, 0.5]
task = "square"
[planner]
segments = 20
[[variants]]
name = "paper"
[[variants]]
name = "big elbow"
torque_constant = [2.0, 1.0]
resistance = [0.69, 0.6]
elbow_body_mass = 3.0
"""


def test_cli_sweep_serial_writes_table_and_plots(tmp_path: Path) -> None:
    pytest.importorskip("pandas")
    from ddscara import cli

    cfg = tmp_path / "s.toml"
    cfg.write_text(SWEEP_FILE)
    code = cli.main(["sweep", str(cfg), "--out", str(tmp_path / "o"), "--quiet"])
    assert code == 0
    import pandas as pd

    df = pd.read_csv(tmp_path / "o" / "sweep.csv")
    assert len(df) == 2 * 4 * 2 and df["ok"].all()
    assert list(df["move_name"].unique()) == ["A->B", "B->C", "C->D", "D->A"]
    tl = pd.read_csv(tmp_path / "o" / "task_loss.csv")
    assert len(tl) == 4
    sums = df.groupby(["variant", "tm_s"])["loss_J"].sum()
    for _, r in tl.iterrows():
        assert r["task_loss_J"] == pytest.approx(sums[(r["variant"], r["tm_s"])], rel=1e-12)
    for f in ("loss_vs_tm.png", "best_variant.png"):
        assert (tmp_path / "o" / f).read_bytes()[:4] == b"\x89PNG"


@pytest.mark.parametrize("text, message", [
    ("tm = [0.4]\ntask = \"square\"\nfoo = 1\n", "foo: unknown key"),
    ("task = \"square\"\n", "tm: missing"),
    ("tm = [0.4, -1]\ntask = \"square\"\n", "tm[1] = -1 is invalid: must be > 0"),
    ("tm = [0.4]\ntask = \"circle\"\n", "task = 'circle' is invalid"),
    ("tm = [0.4]\ntask = \"square\"\n[[variants]]\nresistence = 1.0\n", "variants[0].resistence: unknown parameter"),
    ("tm = [0.4]\ntask = \"square\"\n[planner]\nsegmnts = 3\n", "planner.segmnts: unknown PlanOptions field"),
    ("tm = [0.4]\n[[moves]]\nfrom = [0, 1.5]\n", "moves[0].to: missing"),
    ("tm = [0.4]\n[[moves]]\nfrom = [0, 1.5]\nto = [1]\n", "moves[0].to has 1 values: expected 2 joint angles [rad]"),
])
def test_cli_sweep_bad_files_are_one_line_errors(tmp_path: Path, capsys: pytest.CaptureFixture[str], text: str,
                                                 message: str) -> None:
    from ddscara import cli

    cfg = tmp_path / "bad.toml"
    cfg.write_text(text)
    assert cli.main(["sweep", str(cfg), "--out", str(tmp_path / "o"), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1 and "Traceback" not in err


def test_cli_sweep_missing_pandas_is_exit_3(tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                           capsys: pytest.CaptureFixture[str]) -> None:
    from ddscara import cli

    cfg = tmp_path / "s.toml"
    cfg.write_text(SWEEP_FILE)
    monkeypatch.setitem(sys.modules, "pandas", None)
    assert cli.main(["sweep", str(cfg), "--quiet"]) == 3
    assert "pip install 'ddscara[dask]'" in capsys.readouterr().err


def test_progress_bar_counts_cases(monkeypatch: pytest.MonkeyPatch, robot: "dd.Robot", options: Any) -> None:
    import io

    class Tty(io.StringIO):
        def isatty(self) -> bool:
            return True

    err = Tty()
    monkeypatch.setattr(sys, "stderr", err)
    monkeypatch.delenv("DDSCARA_NO_PROGRESS", raising=False)
    mv = [(a, b, 0.4) for a, b in batch.square_moves(robot)]
    batch.plan_many(robot, mv, options=options, chunk_size=3)
    text = err.getvalue()
    assert "3/4" in text and "4/4" in text and "plans" in text
    err.truncate(0)
    batch.plan_many(robot, mv, options=options, progress=False)
    assert err.getvalue().strip("\x00") == ""


def test_cli_sweep_explicit_moves_and_a_failing_case_exit_1(tmp_path: Path,
                                                            capsys: pytest.CaptureFixture[str]) -> None:
    pytest.importorskip("pandas")
    from ddscara import cli

    cfg = tmp_path / "m.toml"
    cfg.write_text(textwrap.dedent("""
        tm = 0.4
        [planner]
        segments = 20
        [[moves]]
        name = "ok move"
        from = [-0.5, 2.0]
        to = [0.5, 0.5]
        [[moves]]
        name = "beyond the elbow limit"
        from = [0.0, 2.9]
        to = [0.5, 0.5]
    """))
    assert cli.main(["sweep", str(cfg), "--out", str(tmp_path / "o"), "--quiet"]) == 1
    err = capsys.readouterr().err
    assert "beyond the elbow limit" in err and "Error" in err
    import pandas as pd

    df = pd.read_csv(tmp_path / "o" / "sweep.csv")
    assert list(df["ok"]) == [True, False]
    assert (df.loc[0, "q0_start_rad"], df.loc[0, "q1_start_rad"]) == (-0.5, 2.0)
    ref = dd.plan_ptp(dd.Robot.paper_ddscara(), [-0.5, 2.0], [0.5, 0.5], 0.4, segments=20)
    assert df.loc[0, "loss_J"] == ref.loss  # the CSV carries 17 significant digits


def test_cli_sweep_help(capsys: pytest.CaptureFixture[str]) -> None:
    from ddscara import cli

    assert cli.main(["sweep", "--help"]) == 0
    out = capsys.readouterr().out
    assert "examples:" in out and "ddscara sweep" in out and "--scheduler" in out and "--workers" in out
    assert cli.main(["sweep", "x.toml", "--workers", "2", "--scheduler", "tcp://h:1"]) == 2  # exclusive


def test_cli_sweep_on_a_scheduler_and_on_workers_equals_serial(client: Any, tmp_path: Path) -> None:
    pd = pytest.importorskip("pandas")
    from ddscara import cli

    cfg = tmp_path / "s.toml"
    cfg.write_text(SWEEP_FILE.replace("tm = [0.4, 0.5]", "tm = [0.4]"))
    assert cli.main(["sweep", str(cfg), "--out", str(tmp_path / "serial"), "--quiet"]) == 0
    addr = client.scheduler.address
    assert cli.main(["sweep", str(cfg), "--scheduler", addr, "--out", str(tmp_path / "sched"), "--quiet"]) == 0
    assert cli.main(["sweep", str(cfg), "--workers", "1", "--out", str(tmp_path / "work"), "--quiet"]) == 0
    ref = pd.read_csv(tmp_path / "serial" / "sweep.csv")
    for d in ("sched", "work"):
        df = pd.read_csv(tmp_path / d / "sweep.csv")
        assert np.array_equal(df["loss_J"].to_numpy(), ref["loss_J"].to_numpy()) and df["ok"].all()
    assert len(client.scheduler_info()["workers"]) == 2  # --scheduler left the cluster running


def test_sweep_with_simulation_columns(robot: "dd.Robot", options: Any) -> None:
    pytest.importorskip("pandas")
    mv = [(np.array([0.0, 1.0]), np.array([0.2, 0.9]))]
    df = batch.sweep(robot, [{"name": "paper"}, {"name": "bad", "inductance": -1.0}], mv, [0.15], options=options,
                     simulate=True)
    row = df.iloc[0]
    plan = dd.plan_ptp(robot, mv[0][0], mv[0][1], 0.15, options=options)
    log = dd.simulate(robot, plan.trajectory)
    assert row["sim_status"] == "Ok" and row["sim_ok"]
    assert row["sim_copper_loss_J"] == float(np.sum(log.copper_loss))
    assert row["sim_mae1_deg"] == log.mae_deg[1] and row["sim_peak_current0_A"] == log.peak_current[0]
    assert df.iloc[1]["sim_status"] == "NotRun" and not df.iloc[1]["ok"]
