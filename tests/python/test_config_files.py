"""Servo and plant files through the C++ reader/writer (``ServoConfig.load/from_toml/to_toml``, the same
for ``PlantConfig``) against the Python loader they replace: the output recorded from the old
``ddscara.config`` (tests/python/config_py_reference/) and, for random partial files, the old code
itself run as an oracle. Also: pickling and the files share one field list.
"""
from __future__ import annotations

import json
import re
import pickle
import sys
import tomllib
from pathlib import Path
from typing import Any

import pytest

import ddscara as dd
from ddscara import config
from ddscara.cli import main

sys.path.insert(0, str(Path(__file__).resolve().parent))
from config_py_reference import legacy_config  # noqa: E402

REPO = Path(__file__).resolve().parents[2]
REFERENCE = REPO / "tests" / "python" / "config_py_reference"
HAVE_SIM = hasattr(dd, "PlantConfig")
pytestmark = pytest.mark.skipif(not HAVE_SIM, reason="extension built without the simulator (ddscara.PlantConfig)")


def kinds() -> list[tuple[str, Any, Any]]:
    return [("servo", dd.ServoConfig, config.load_servo), ("plant", dd.PlantConfig, config.load_plant)]


#: Fields added after the recording (issue 13's elastic feedforward): not in the reference files; the data
#: files must hold the preset's values of them.
LATER_FIELDS = {"servo": ("dff_model", "dff_elastic", "state_feedback_enabled", "payload_estimation",
                          "payload_estimation_prior_weight", "payload_estimation_memory",
                          "payload_estimation_max_mass", "payload_estimation_filter_cutoff"), "plant": ()}


def _paper_default(kind: str, robot: "dd.Robot") -> Any:
    return (dd.ServoConfig if kind == "servo" else dd.PlantConfig).paper_default(robot)


@pytest.mark.parametrize("kind,cls,load", kinds())
def test_data_files_load_as_the_old_loader_loaded_them(kind: str, cls: Any, load: Any, robot: "dd.Robot") -> None:
    """Every field of data/<kind>_paper.toml as loaded now equals what the old config.py loaded; the fields
    added since (LATER_FIELDS) equal the preset's."""
    old = json.loads((REFERENCE / "loaded_data_files.json").read_text())[kind]
    later = LATER_FIELDS[kind]
    preset = config.to_dict(_paper_default(kind, robot))
    for new in (config.to_dict(load(robot, REPO / "data" / f"{kind}_paper.toml")),
                # not only through to_dict: the C++ loader straight onto a default-constructed base, too
                config.to_dict(cls.load(str(REPO / "data" / f"{kind}_paper.toml")))):
        assert {k: v for k, v in new.items() if k not in later} == old
        assert all(k not in old for k in later)
        assert {k: new[k] for k in later} == {k: preset[k] for k in later}


@pytest.mark.parametrize("kind", ["servo", "plant"])
def test_defaults_command_writes_the_old_bytes(kind: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / f"{kind}.toml"
    assert main(["defaults", kind, "--out", str(out)]) == 0
    capsys.readouterr()
    text = out.read_text(encoding="utf-8")
    if kind == "servo":  # the LATER_FIELDS: one key line and the trailing [dff_elastic] tables
        line = re.search(r"^dff_model = .*\n", text, flags=re.M)
        assert line is not None and "[dff_elastic]" in text
        text = text[:line.start()] + text[line.end():]
        for key in ("state_feedback_enabled",  # issue 13, item 4
                    "payload_estimation", "payload_estimation_filter_cutoff", "payload_estimation_max_mass",
                    "payload_estimation_memory", "payload_estimation_prior_weight"):  # issue 13, item 1
            line = re.search(rf"^{key} = .*\n", text, flags=re.M)
            assert line is not None, key
            text = text[:line.start()] + text[line.end():]
        text = text[:text.index("\n[dff_elastic]")]
    assert text.encode("utf-8") == (REFERENCE / f"defaults_{kind}.toml").read_bytes()


def _old_load(old: Any, kind: str, robot: "dd.Robot", text: str, tmp_path: Path) -> Any:
    f = tmp_path / "old.toml"
    f.write_text(text)
    return old.load_servo(robot, f) if kind == "servo" else old.load_plant(robot, f)


PARTIAL_FILES = {
    "servo": [
        "",
        "dff_enabled = false\ncurrent_input = \"PhaseCurrents\"\nouter_loop_divider = 2\n",
        "filter_update = \"EveryTick\"\nfilter_update_threshold = 0\nvelocity_gain_reference_theta2 = -1\n",
        "[[axes]]\n[[axes]]\nposition_gain = 12.5\nencoder_count_modulus = 4294967296\nvelocity_limit = 19\n",
        "[[axes]]\n[axes.filters]\n[[axes.filters.slots]]\n[[axes.filters.slots]]\nenabled = false\n"
        "[[axes.filters.slots]]\nenabled = true\ntype = \"Notch\"\n[axes.filters.slots.schedule]\n"
        "knots = [[-1.0, 900.0, 0.02, 900.0, 0.5], [1.0, 950.0, 0.03, 950.0, 0.5]]\n",
        "[[axes]]\n[[axes.filters.slots]]\n[axes.filters.slots.schedule]\nmode = \"Constant\"\n"
        "knots = [[0.5, 12000.0, 0.0, 12000.0, 0.6], [0.7, 1.0, 1.0, 1.0, 1.0]]\n",
    ],
    "plant": [
        "",
        "integrator = \"FixedRk4\"\nfixed_substeps = 4\nnoise_seed = 7\ncurrent_offset = [0.1, -0.2]\n",
        "encoder_counts_per_rev = [4096, 65536]\n[base]\nenabled = false\n",
        "[[joints]]\ncompliant = false\n[[joints]]\nstiffness = 5000\ntransferred_inertia = 0.002\n",
    ],
}


@pytest.mark.parametrize("kind,cls,load", kinds())
def test_partial_files_load_as_the_old_loader_loaded_them(kind: str, cls: Any, load: Any, robot: "dd.Robot",
                                                          tmp_path: Path) -> None:
    old = legacy_config()
    for text in PARTIAL_FILES[kind]:
        f = tmp_path / "new.toml"
        f.write_text(text)
        new = load(robot, f)
        assert config.to_dict(new) == old.to_dict(_old_load(old, kind, robot, text, tmp_path)), text


BAD_FILES = {
    "servo": ["dff_enabeld = false\n", "dff_enabled = 1\n", "[[axes]]\nposition_gain = \"60 1/s\"\n",
              "[[axes]]\n[[axes]]\n[[axes]]\n", "current_loop_rate = \n", "current_input = \"DAxis\"\n",
              "outer_loop_divider = 2.0\n", "[[axes]]\nfilters = 3\n",
              "[[axes]]\n[[axes.filters.slots]]\n[axes.filters.slots.schedule]\nmode = \"Spline\"\n",
              "[[axes]]\n[[axes.filters.slots]]\n[axes.filters.slots.schedule]\nknots = [[0.0, 1.0]]\n"],
    "plant": ["stifness = 1.0\n", "[[joints]]\n[[joints]]\n[[joints]]\n", "current_offset = [0.0]\n",
              "integrator = \"Euler\"\n", "rtol = \"1e-7\"\n", "[base]\nmass = 1.0\n", "analytic_jacobian = 0\n"],
}


@pytest.mark.parametrize("kind,cls,load", kinds())
def test_files_the_old_loader_refused_are_refused(kind: str, cls: Any, load: Any, robot: "dd.Robot",
                                                  tmp_path: Path) -> None:
    old = legacy_config()
    for text in BAD_FILES[kind]:
        with pytest.raises(ValueError):
            _old_load(old, kind, robot, text, tmp_path)
        f = tmp_path / f"{kind}.toml"
        f.write_text(text)
        with pytest.raises(config.ConfigFileError) as e:
            load(robot, f)
        assert str(e.value).startswith(f"{f}: "), str(e.value)


def test_out_of_range_servo_values_are_refused_at_load(robot: "dd.Robot", tmp_path: Path) -> None:
    """New: the servo file reader runs ServoConfig.validate (the old loader left it to Servo())."""
    f = tmp_path / "servo.toml"
    f.write_text("[[axes]]\n[[axes]]\nvelocity_gain = -2.0\n")
    old_cfg = _old_load(legacy_config(), "servo", robot, f.read_text(), tmp_path)
    with pytest.raises(dd.ConfigError, match=r"axes\[1\]\.velocity_gain = -2 is invalid: must be >= 0"):
        old_cfg.validate()
    with pytest.raises(config.ConfigFileError, match=r"servo\.toml: axes\[1\]\.velocity_gain = -2 is invalid: must be >= 0"):
        config.load_servo(robot, f)


def test_to_toml_from_toml_and_pickle_carry_every_field(robot: "dd.Robot") -> None:
    """A configuration with many fields changed survives to_toml/from_toml and pickling alike."""
    s = dd.ServoConfig.paper_default(robot)
    s.outer_loop_divider = 2
    s.current_input = dd.CurrentInput.PhaseCurrents
    s.filter_update = dd.FilterUpdate.EveryTick
    s.axes[1].pole_pairs = 5
    s.axes[0].filters.slots[3].enabled = True
    s.axes[0].filters.slots[3].type = dd.FilterType.Notch
    s.axes[0].filters.slots[3].schedule = dd.PostureSchedule.pchip([[-1.0, 900.0, 0.02, 900.0, 0.5],
                                                                    [1.0, 950.0, 0.03, 950.0, 0.5]])
    text = s.to_toml()
    assert dd.ServoConfig.from_toml(text).to_toml() == text
    assert pickle.loads(pickle.dumps(s)).to_toml() == text
    p = dd.PlantConfig.paper_default(robot)
    p.integrator = dd.Integrator.CvodeBdf
    p.encoder_counts_per_rev = [4096, 8192]
    p.joints[1].compliant = False
    text = p.to_toml()
    assert dd.PlantConfig.from_toml(text).to_toml() == text
    assert pickle.loads(pickle.dumps(p)).to_toml() == text


def test_enum_spellings_are_the_python_names() -> None:
    """The C++ name tables (servo_fields.hpp, plant_fields.hpp) spell every enum value as Python does."""
    for field, enum in [("current_input", dd.CurrentInput), ("filter_update", dd.FilterUpdate)]:
        for name, value in enum.__members__.items():
            s = dd.ServoConfig()
            setattr(s, field, value)
            assert tomllib.loads(s.to_toml())[field] == name
            assert getattr(dd.ServoConfig.from_toml(f'{field} = "{name}"\n'), field) == value
    for name, value in dd.FilterType.__members__.items():
        s = dd.ServoConfig()
        s.axes[0].filters.slots[0].type = value
        assert tomllib.loads(s.to_toml())["axes"][0]["filters"]["slots"][0]["type"] == name
    for name, value in dd.Integrator.__members__.items():
        p = dd.PlantConfig()
        p.integrator = value
        assert tomllib.loads(p.to_toml())["integrator"] == name
        assert dd.PlantConfig.from_toml(f'integrator = "{name}"\n').integrator == value


def test_polynomial_schedules_round_trip_now() -> None:
    """The old writer wrote a polynomial schedule as mode = "Polynomial", knots = [] and could not read it back."""
    s = dd.ServoConfig()
    coeffs = [[600.0, 20.0, -5.0], [0.05, 0.0, 0.0], [610.0, 10.0, 0.0], [0.6, 0.01, 0.0]]
    s.axes[1].filters.slots[2].enabled = True
    s.axes[1].filters.slots[2].schedule = dd.PostureSchedule.polynomial(coeffs, -2.0, 2.5)
    back = dd.ServoConfig.from_toml(s.to_toml())
    sch = back.axes[1].filters.slots[2].schedule
    assert sch.mode == dd.ScheduleMode.Polynomial and (sch.theta_min, sch.theta_max) == (-2.0, 2.5)
    assert sch.evaluate(1.0).wz == s.axes[1].filters.slots[2].schedule.evaluate(1.0).wz == 600.0 + 20.0 - 5.0


def test_save_writes_atomically(robot: "dd.Robot", tmp_path: Path) -> None:
    s = dd.ServoConfig.paper_default(robot)
    target = tmp_path / "s.toml"
    s.save(str(target), "a header")
    assert target.read_text().startswith("# a header\n")
    assert [p.name for p in tmp_path.iterdir()] == ["s.toml"]
    assert config.to_dict(dd.ServoConfig.load(str(target))) == config.to_dict(s)


# ----------------------------------------------------------------------------- random files, old vs new
hypothesis = pytest.importorskip("hypothesis")
from hypothesis import HealthCheck, event, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

ENUM_NAMES = ["QAxis", "PhaseCurrents", "Incremental", "EveryTick", "LowPass", "Notch", "Biquad", "Constant", "Pchip",
              "Auto", "FixedRk4", "CvodeBdf", "Spline", ""]


def _leaves(d: Any, prefix: tuple = ()) -> list[tuple]:
    out: list[tuple] = []
    items = d.items() if isinstance(d, dict) else enumerate(d) if isinstance(d, list) else []
    for k, v in items:
        out.append(prefix + (k,))
        if isinstance(v, (dict, list)) and not (isinstance(v, list) and v and not isinstance(v[0], (dict, list))):
            out += _leaves(v, prefix + (k,))
    return out


@st.composite
def changed_files(draw: st.DrawFn, kind: str) -> str:
    """The data file of `kind` with a few values replaced by others of the same or another type,
    keys removed, or array-of-table entries dropped, written back as TOML."""
    doc = tomllib.loads((REPO / "data" / f"{kind}_paper.toml").read_text())
    paths = _leaves(doc)
    for _ in range(draw(st.integers(1, 4))):
        path = draw(st.sampled_from(paths))
        parent: Any = doc
        try:
            for p in path[:-1]:
                parent = parent[p]
            cur = parent[path[-1]]
        except (KeyError, IndexError, TypeError):
            continue
        what = draw(st.integers(0, 5))
        if what == 0 and isinstance(parent, dict):
            del parent[path[-1]]
        elif what == 1 and isinstance(parent, list) and len(parent) > 1:
            del parent[-1]
        elif isinstance(cur, bool):
            parent[path[-1]] = draw(st.sampled_from([not cur, 1, "true"]))
        elif isinstance(cur, int):
            parent[path[-1]] = draw(st.one_of(st.integers(-3, 2**20), st.sampled_from([2**40, -(2**40), 1.5])))
        elif isinstance(cur, float):
            parent[path[-1]] = draw(st.one_of(st.floats(-10.0, 1e5), st.sampled_from([0, 3, math_inf, "1.0"])))
        elif isinstance(cur, str):
            parent[path[-1]] = draw(st.sampled_from(ENUM_NAMES))
        elif isinstance(cur, list) and cur and isinstance(cur[0], list):  # knots
            rows = [list(r) for r in cur]
            k = draw(st.integers(0, len(rows) - 1))
            rows[k][draw(st.integers(0, 4))] = draw(st.floats(-4.0, 3e4))
            parent[path[-1]] = rows[: draw(st.integers(1, len(rows)))]
        elif isinstance(cur, list):
            parent[path[-1]] = draw(st.sampled_from([cur[:1], cur + cur[:1], [draw(st.floats(-1.0, 1.0)), 0.0]]))
    return legacy_config().dumps_toml(doc)


math_inf = float("inf")


@settings(deadline=None, max_examples=150, derandomize=True, database=None,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])
@given(data=st.data())
@pytest.mark.parametrize("kind", ["servo", "plant"])
def test_random_files_load_as_the_old_loader_loaded_them(kind: str, data: st.DataObject, tmp_path: Path) -> None:
    """Where the old loader accepted a file, the new one gives the same configuration (every field);
    where it refused, the new one refuses; the new servo reader refuses more only when the old
    result fails ServoConfig.validate (the range check it now runs at load)."""
    robot = dd.Robot.paper_ddscara()
    text = data.draw(changed_files(kind))
    old_mod = legacy_config()
    try:
        old = _old_load(old_mod, kind, robot, text, tmp_path)
    except ValueError:
        old = None
    f = tmp_path / "new.toml"
    f.write_text(text)
    load = config.load_servo if kind == "servo" else config.load_plant
    try:
        new = load(robot, f)
    except config.ConfigFileError as e:
        assert str(e).startswith(f"{f}: ")
        if old is not None:
            assert kind == "servo", (text, str(e))
            with pytest.raises(dd.ConfigError):
                old.validate()
        event(f"{kind}: refused" + (" (range, now at load)" if old is not None else " by both"))
        return
    assert old is not None, text
    assert config.to_dict(new) == old_mod.to_dict(old), text
    event(f"{kind}: loaded by both")
