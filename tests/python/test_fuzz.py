"""Randomized tests (hypothesis) of the TOML readers (robot, servo, plant files) and of the command
line's argument handling: whatever the input, a result or a one-line error (ValueError from the
readers; exit status 0-3 and no traceback from the CLI), never another exception, a crash or a hang.

Budget: about 30-60 s in all (``max_examples`` below); the compute-heavy calls the CLI would make
after its checks (planner, simulator, frequency response, the report) are replaced by a stub, so the
fuzzing exercises parsing and validation, not the solvers.
"""
from __future__ import annotations

import io
import os
import signal
import subprocess
import sys
import tomllib
from contextlib import contextmanager, redirect_stderr, redirect_stdout
from pathlib import Path
from typing import Any, Iterator

import pytest

hypothesis = pytest.importorskip("hypothesis")
from hypothesis import HealthCheck, event, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

import ddscara as dd  # noqa: E402
from ddscara import cli  # noqa: E402
from ddscara import config as cfgmod  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent))
from config_py_reference import legacy_config  # noqa: E402

#: A TOML writer for arbitrary documents (the files' own writer is C++ and writes configurations only).
dumps_toml = legacy_config().dumps_toml

REPO = Path(__file__).resolve().parents[2]
DATA = REPO / "data"
FILES = {"robot": DATA / "paper_ddscara.toml", "servo": DATA / "servo_paper.toml", "plant": DATA / "plant_paper.toml"}
HAVE_SIM = all(hasattr(dd, n) for n in ("ServoConfig", "PlantConfig"))
FUZZ = settings(deadline=None, max_examples=int(os.environ.get("DDSCARA_FUZZ_EXAMPLES", "300")),
                derandomize=os.environ.get("DDSCARA_FUZZ_RANDOM", "") == "", database=None,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])

# ----------------------------------------------------------------------------- TOML documents
scalars = st.one_of(
    st.integers(min_value=-(2**63), max_value=2**63 - 1),
    st.floats(allow_nan=True, allow_infinity=True),
    st.sampled_from([0.0, -0.0, 1e-300, 1e300, -1.0, 0.5, 1e6, 5e-324]),
    st.booleans(),
    st.text(max_size=12),
)
values = st.recursive(scalars, lambda inner: st.one_of(st.lists(inner, max_size=5),
                                                       st.dictionaries(st.text(max_size=8), inner, max_size=3)),
                      max_leaves=8)


def _paths(d: Any, prefix: tuple = ()) -> list[tuple]:
    """Every key path of a parsed TOML document (list indices included)."""
    out = []
    if isinstance(d, dict):
        for k, v in d.items():
            out.append(prefix + (k,))
            out += _paths(v, prefix + (k,))
    elif isinstance(d, list):
        for i, v in enumerate(d):
            out.append(prefix + (i,))
            out += _paths(v, prefix + (i,))
    return out


@st.composite
def mutated_documents(draw: st.DrawFn, kind: str) -> str:
    """The example file of ``kind`` with a few keys changed, removed or added, written back as TOML;
    or its text with characters changed (syntax errors, odd bytes)."""
    text = FILES[kind].read_text(encoding="utf-8")
    if draw(st.integers(0, 4)) == 0:
        chars = list(text)
        for _ in range(draw(st.integers(1, 5))):
            i = draw(st.integers(0, len(chars) - 1))
            chars[i:i + draw(st.integers(0, 3))] = draw(st.text(max_size=3))
        return "".join(chars)
    doc = tomllib.loads(text)
    paths = _paths(doc)
    for _ in range(draw(st.integers(1, 4))):
        path = draw(st.sampled_from(paths))
        parent: Any = doc
        try:
            for p in path[:-1]:
                parent = parent[p]
            what = draw(st.integers(0, 3))
            if what == 0 and isinstance(parent, dict):
                parent.pop(path[-1], None)
            elif what == 1 and isinstance(parent, dict):
                parent[draw(st.text(min_size=1, max_size=8))] = draw(values)
            else:
                parent[path[-1]] = draw(values)
        except (KeyError, IndexError, TypeError):
            continue
    try:
        return dumps_toml(doc)
    except (TypeError, ValueError):
        return text


class _Hang(Exception):
    """An example ran longer than its time limit."""


@contextmanager
def time_limit(seconds: float = 20.0) -> Iterator[None]:
    """Turns a hang into a failure (SIGALRM; Python code and calls that poll for signals)."""
    def on_alarm(signum: int, frame: object) -> None:
        raise _Hang(f"no result within {seconds} s")

    old = signal.signal(signal.SIGALRM, on_alarm)
    signal.setitimer(signal.ITIMER_REAL, seconds)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, old)


def _write(tmp: Path, name: str, text: str) -> Path:
    p = tmp / name
    p.write_bytes(text.encode("utf-8", "surrogatepass"))
    return p


@pytest.fixture(scope="module")
def fuzz_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return tmp_path_factory.mktemp("fuzz")


@FUZZ
@given(doc=mutated_documents("robot"))
def test_robot_file_reader_never_crashes(doc: str, fuzz_dir: Path) -> None:
    path = _write(fuzz_dir, "robot.toml", doc)
    try:
        with time_limit():
            robot = dd.Robot.load(str(path))
    except ValueError as e:
        assert str(e).strip(), "an error says what is wrong"
        event("refused")
        return
    event("loaded")
    robot.to_toml()
    robot.feedforward_current([0.1, 0.2], [0.0, 0.0], [1.0, 1.0])


@pytest.mark.skipif(not HAVE_SIM, reason="extension built without the servo/simulator")
@FUZZ
@given(kind=st.sampled_from(["servo", "plant"]), data=st.data())
def test_servo_and_plant_file_readers_never_crash(kind: str, data: st.DataObject, fuzz_dir: Path) -> None:
    doc = data.draw(mutated_documents(kind))
    path = _write(fuzz_dir, f"{kind}.toml", doc)
    robot = dd.Robot.paper_ddscara()
    load = cfgmod.load_servo if kind == "servo" else cfgmod.load_plant
    try:
        with time_limit():
            cfg = load(robot, path)
            cfg.validate()  # the C++ range checks (ConfigError, a ValueError)
    except ValueError as e:
        assert str(e).strip()
        event(f"{kind}: refused")
        return
    event(f"{kind}: loaded")
    cfgmod.config_toml(cfg)


# ----------------------------------------------------------------------------- command line
class _Reached(Exception):
    """Raised by the stubs: the command passed its checks and would start the heavy work."""


_HEAVY = ("plan_ptp", "plan_sequence", "simulate", "frequency_response", "tune_filters_detailed",
          "closed_loop_stability")

NUMBERS = ["0.4", "0.3", "0.02", "1", "0", "-1", "-0.4", "1e6", "1e9", "1e-9", "1e-300", "1e400", "nan", "inf",
           "-inf", "a", "", " ", "0x10", "1_000", "3", "2", "47", "-150", "600", "1.5e1", "१", "0.4s"]
POINTS = ["0.18,0.10", "0.275,0.27", "180mm,100mm", "-30,118", "29,31", "0.18", "1,1", "0.3,-0.3", "30deg,100",
          "a,b", "0.1m,20", ",", "1e400,0", "nan,0", "0,0", "0.2rad,0.1rad", "18cm,10cm", "0.18;0.10", "0.18 0.10",
          "-0.1,-0.1"]
GRIDS = ["0:150:11", "-150:150:13", "a:b:3", "0:1:1", "1:0:3", "0:100:100000000", "0:150", "nan:1:3", "0:150:x"]


@pytest.fixture(scope="module")
def cli_files(tmp_path_factory: pytest.TempPathFactory) -> list[str]:
    d = tmp_path_factory.mktemp("fuzzfiles")
    (d / "bad.toml").write_text("[joint0\nratio = 1\n")
    (d / "ratio.toml").write_text("[joint0]\nratio = 0.5\n")
    (d / "traj.csv").write_text("t_s,q0_rad,q1_rad,v0_rad_s,v1_rad_s,a0_rad_s2,a1_rad_s2\n0,0,1,0,0,0,0\n"
                                "0.1,0.01,1,0,0,0,0\n0.2,0.02,1,0,0,0,0\n")
    (d / "junk.csv").write_text("x\n\x01\n")
    (d / "sub").mkdir()
    return [str(FILES["robot"]), str(FILES["servo"]), str(FILES["plant"]), str(d / "bad.toml"), str(d / "ratio.toml"),
            str(d / "traj.csv"), str(d / "junk.csv"), str(d / "sub"), str(d / "missing.toml"), "/dev/null",
            "/proc/x", str(d / "out" / "o.csv")]


def _options() -> dict[str, list[str]]:
    """Every command and its option strings, from the parser itself."""
    parser = cli.build_parser()
    sub = next(a for a in parser._actions if a.__class__.__name__ == "_SubParsersAction")
    out = {}
    for name, sp in sub.choices.items():
        out[name] = [s for a in sp._actions for s in a.option_strings if s not in ("-h", "--help")]
    return out


OPTIONS = _options()


@st.composite
def argvs(draw: st.DrawFn, files: list[str]) -> list[str]:
    cmd = draw(st.sampled_from(sorted(OPTIONS) * 4 + ["nonsense", "--version", "-h"]))
    argv = [cmd]
    if cmd == "defaults":
        argv.append(draw(st.sampled_from(["robot", "servo", "plant", "x"])))
    opts = OPTIONS.get(cmd, ["--x"])
    if draw(st.booleans()):  # mostly well-formed: the required options with plausible values first
        pts = st.sampled_from(POINTS[:3] if draw(st.booleans()) else POINTS)
        argv += {"plan": ["--from", draw(pts), "--to", draw(pts),
                          "--tm", draw(st.sampled_from(NUMBERS[:6])), "--method", draw(st.sampled_from(["scurve", "dcm"]))],
                 "simulate": [draw(st.sampled_from(["--task", "--trajectory"])),
                              draw(st.sampled_from(["square"] + files))],
                 "tune-filters": ["--servo", draw(st.sampled_from(files))]}.get(cmd, [])
    value = st.one_of(st.sampled_from(NUMBERS), st.sampled_from(POINTS), st.sampled_from(GRIDS),
                      st.sampled_from(files), st.sampled_from(["dcm", "scurve", "square", "1", "-1", "coupling",
                                                               "table2_dcm", "notch", "x"]),
                      st.text(max_size=6).filter(lambda s: "\x00" not in s))
    for _ in range(draw(st.sampled_from([0, 0, 1, 1, 2, 3, 6]))):
        argv.append(draw(st.sampled_from(opts + ["--nope"])))
        for _ in range(draw(st.sampled_from([1, 1, 1, 0, 2]))):
            argv.append(draw(value))
    return argv


@FUZZ
@given(data=st.data())
def test_cli_never_raises_or_prints_a_traceback(data: st.DataObject, cli_files: list[str], fuzz_dir: Path,
                                                monkeypatch: pytest.MonkeyPatch) -> None:
    argv = data.draw(argvs(cli_files))

    def stub(*a: Any, **k: Any) -> Any:
        raise _Reached

    from ddscara import reproduce as rp

    with monkeypatch.context() as m:
        for n in _HEAVY:
            if hasattr(dd, n):
                m.setattr(dd, n, stub)
        m.setattr(rp, "run", stub)
        m.chdir(fuzz_dir)
        m.setenv("DDSCARA_NO_PROGRESS", "1")
        out, err = io.StringIO(), io.StringIO()
        try:
            with redirect_stdout(out), redirect_stderr(err), time_limit():
                code = cli.main(argv)
        except _Reached:
            event(f"{argv[0]}: passed the checks")
            return
    e = err.getvalue()
    event(f"{argv[0]}: exit {code}")
    assert "Traceback" not in e, (argv, e)
    assert code in (0, 1, 2, 3), (argv, code, e)
    if code != 0:
        lines = [ln for ln in e.splitlines() if ln.strip()]
        assert lines and all(ln.startswith(("ddscara", "usage:")) for ln in lines), (argv, e)


@pytest.mark.parametrize("argv", [
    ["plan", "--from", "1e400,0", "--to", "0.275,0.27", "--tm", "0.4", "--method", "scurve"],
    ["plan", "--from", "0.18,0.10", "--to", "0.275,0.27", "--tm", "1e-300", "--method", "scurve"],
    ["bode", "--theta2", "1e400"],
    ["defaults", "plant", "--robot", "/dev/null"],
    ["plan", "--joint", "--from", "-30,118", "--to", "29,31", "--tm", "nan"],
    ["reproduce", "--only"],
    ["simulate", "--task", "square", "--tm", "1e6"],
])
def test_cli_in_a_subprocess_ends_with_a_status(argv: list[str], tmp_path: Path) -> None:
    """A few cases as a real process: an exit status 0-3 (not a signal) within the budget, no traceback."""
    env = os.environ.copy()
    env["DDSCARA_NO_PROGRESS"] = "1"
    r = subprocess.run([sys.executable, "-m", "ddscara", *argv], cwd=tmp_path, capture_output=True, text=True,
                       env=env, timeout=60)
    assert r.returncode in (0, 1, 2, 3), (r.returncode, r.stderr)
    assert "Traceback" not in r.stderr
