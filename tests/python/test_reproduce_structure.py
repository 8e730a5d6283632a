"""The shape of the report code (issue 9, item 4): the seed's figures live only in the SEED table,
the Python layer uses the extension's names without guessing, no module is over ~600 lines, and a
section's variants are entries of a list (a variant added there shows up in the files without
touching the section's code, and leaves the other runs' figures as they were)."""
from __future__ import annotations

import ast
import csv
import json
import re
from pathlib import Path

import numpy as np
import pytest

import ddscara as dd
from ddscara import reproduce as rp
from ddscara.reproduce import dff, square

PKG = Path(__file__).resolve().parents[2] / "python" / "ddscara"
HAVE_SIM = hasattr(dd, "simulate") and hasattr(dd, "ServoConfig")
HAVE_PLANNER = hasattr(dd, "plan_sequence")


def _seed_figures() -> set[float]:
    """Every number of the SEED table (nested tuples and dicts, keys included)."""
    out: set[float] = set()

    def walk(v: object) -> None:
        if isinstance(v, dict):
            for k, x in v.items():
                walk(k)
                walk(x)
        elif isinstance(v, (tuple, list)):
            for x in v:
                walk(x)
        elif isinstance(v, (int, float)) and not isinstance(v, bool):
            out.add(float(v))

    walk(rp.SEED)
    return out


#: Seed figures that are also ordinary numbers of the code (grid ends, tolerances, the quick
#: setting's motion times 0.3 and 0.4 s, unit factors): not checked.
GENERIC = {0.0, 0.1, 0.2, 0.3, 0.4, 1.0, 10.0, 20.0, 100.0}


def test_seed_figures_only_in_the_seed_table() -> None:
    """No module of ddscara.reproduce but seed.py writes one of the seed's figures as a literal,
    neither as a number nor inside a string (e.g. "7.4 J", "about 35°"). Docstrings (not output)
    and plot sizes (``width=``, ``height_per_row=`` [inch]) are not figures."""
    figures = _seed_figures() - GENERIC
    assert len(figures) > 20, "the scan must see the seed's table"
    words = {f"{x:g}" for x in figures}
    found = []
    for path in sorted((PKG / "reproduce").glob("*.py")):
        if path.name == "seed.py":
            continue
        tree = ast.parse(path.read_text(encoding="utf-8"))
        skip = {id(n.value) for n in ast.walk(tree) if isinstance(n, ast.Expr) and isinstance(n.value, ast.Constant)}
        skip |= {id(k.value) for n in ast.walk(tree) if isinstance(n, ast.Call) for k in n.keywords
                 if k.arg in ("width", "height_per_row")}
        for node in ast.walk(tree):
            if id(node) in skip:
                continue
            if isinstance(node, ast.Constant) and isinstance(node.value, (int, float)) \
                    and not isinstance(node.value, bool) and float(node.value) in figures:
                found.append(f"{path.name}:{node.lineno}: {node.value!r}")
            elif isinstance(node, ast.Constant) and isinstance(node.value, str):
                for w in words:
                    if re.search(rf"(?<![\d.]){re.escape(w)}(?![\d])", node.value):
                        found.append(f"{path.name}:{node.lineno}: {w!r} in {node.value[:60]!r}")
    assert not found, "seed figures outside SEED:\n" + "\n".join(found)


def test_seed_figures_scan_sees_a_literal(tmp_path: Path) -> None:
    """The scan above can fail: the figure it looks for is found in a string and as a number."""
    code = 'x = "the seed gives 10.9 J"\ny = 73.7\n'
    tree = ast.parse(code)
    figures = _seed_figures() - GENERIC
    nums = [n.value for n in ast.walk(tree) if isinstance(n, ast.Constant) and isinstance(n.value, float)]
    strs = [n.value for n in ast.walk(tree) if isinstance(n, ast.Constant) and isinstance(n.value, str)]
    assert 73.7 in figures and nums == [73.7]
    assert any(re.search(r"(?<![\d.])10\.9(?![\d])", s) for s in strs) and 10.9 in figures


def test_no_attribute_guessing_in_the_adapters() -> None:
    """simtools, cli and reproduce use the stub's names: no helper that tries several spellings
    (the former _arr / attr / field), no hasattr / getattr-with-default probe of a bound object.
    Allowed: simtools.missing (the one probe of the optional components), argparse's namespace,
    the sweep file's [planner] keys checked against PlanOptions (user input)."""
    allowed_funcs = {"missing"}
    allowed_objects = {"args", "self.options"}
    paths = [PKG / "simtools.py", *sorted((PKG / "cli").glob("*.py")), *sorted((PKG / "reproduce").glob("*.py"))]
    found = []
    for path in paths:
        tree = ast.parse(path.read_text(encoding="utf-8"))
        assert not any(isinstance(n, ast.FunctionDef) and n.name in ("_arr", "attr", "field") for n in ast.walk(tree)), path
        skip: set[int] = set()
        for fn in ast.walk(tree):
            if isinstance(fn, ast.FunctionDef) and fn.name in allowed_funcs and path.name == "simtools.py":
                skip |= {id(n) for n in ast.walk(fn)}
        for n in ast.walk(tree):
            if id(n) in skip or not isinstance(n, ast.Call):
                continue
            if isinstance(n.func, ast.Attribute):  # simtools.field(obj, "a", "b") from outside
                if n.func.attr == "field" and ast.unparse(n.func.value) in ("st", "simtools"):
                    found.append(f"{path.name}:{n.lineno}: {ast.unparse(n)}")
                continue
            if not isinstance(n.func, ast.Name):
                continue
            probe = n.func.id == "hasattr" or (n.func.id == "getattr" and len(n.args) == 3)
            if probe and not (n.args and ast.unparse(n.args[0]) in allowed_objects):
                found.append(f"{path.name}:{n.lineno}: {ast.unparse(n)}")
    assert not found, "attribute probes:\n" + "\n".join(found)


def test_the_probe_check_can_fail() -> None:
    """The AST check above flags the old spelling guess."""
    tree = ast.parse('v = getattr(log, "velocity", None)\nif hasattr(dd, "SimOptions"): pass\n')
    calls = [n for n in ast.walk(tree) if isinstance(n, ast.Call) and isinstance(n.func, ast.Name)]
    assert [c.func.id for c in calls] == ["getattr", "hasattr"] and len(calls[0].args) == 3


def test_python_modules_at_most_600_lines() -> None:
    sizes = {str(p.relative_to(PKG)): len(p.read_text(encoding="utf-8").splitlines()) for p in PKG.rglob("*.py")}
    assert len(sizes) > 20
    big = {k: n for k, n in sizes.items() if n > 600}
    assert not big, big


def test_cli_and_commands_import_no_cycle() -> None:
    """The command modules import ddscara.cli.common, never the package, each other or the former
    ddscara.commands."""
    for path in sorted((PKG / "cli").glob("*.py")):
        if path.name in ("__init__.py", "__main__.py", "parser.py"):
            continue
        tree = ast.parse(path.read_text(encoding="utf-8"))
        for node in ast.walk(tree):
            if isinstance(node, ast.ImportFrom) and node.level == 1:
                assert node.module == "common", f"{path.name} imports .{node.module}"
            if isinstance(node, ast.ImportFrom) and node.level == 2:
                assert node.module not in ("cli", "commands", "sweep_cmd"), f"{path.name} imports ..{node.module}"


def _rows(path: Path) -> list[dict[str, str]]:
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


@pytest.mark.skipif(not HAVE_SIM, reason="extension built without the servo/simulator")
def test_a_dff_variant_appended_to_the_list_is_run_and_reported(tmp_path: Path,
                                                                monkeypatch: pytest.MonkeyPatch) -> None:
    """A third run ("nofilt": DFF on, filters off) appended to dff.VARIANTS gets its JSON entry,
    its MAE ratio, its CSV columns and its table row; the off/on figures stay those of a run
    without it."""
    robot = dd.Robot.paper_ddscara()
    settings = rp.Settings.make(quick=True, sections=("dff",))
    base = rp.run(robot, tmp_path / "base", settings, quiet=True)
    assert base.ok, base.errors

    def nofilt(ctx: rp.Context) -> tuple[dd.ServoConfig, dd.PlantConfig]:
        servo = dd.ServoConfig.paper_default(ctx.robot)
        servo.filters_enabled = False
        return servo, dd.PlantConfig.paper_default(ctx.robot)

    monkeypatch.setattr(dff, "VARIANTS", [*dff.VARIANTS, dff.DffVariant("nofilt", "DFF on, no filters", "#777777",
                                                                         nofilt)])
    res = rp.run(robot, tmp_path / "more", settings, quiet=True)
    assert res.ok, res.errors
    js = json.loads((tmp_path / "more" / "fig14_dff.json").read_text())
    js0 = json.loads((tmp_path / "base" / "fig14_dff.json").read_text())
    assert set(js) == set(js0) | {"nofilt", "mae_ratio_off_over_nofilt", "mae_link_ratio_off_over_nofilt"}
    for k in js0:
        assert js[k] == js0[k], k
    ratio = np.asarray(js["off"]["mae_deg"]) / np.asarray(js["nofilt"]["mae_deg"])
    np.testing.assert_allclose(js["mae_ratio_off_over_nofilt"], ratio, rtol=1e-9)
    link = np.asarray(js["off"]["mae_link_deg"]) / np.asarray(js["nofilt"]["mae_link_deg"])
    np.testing.assert_allclose(js["mae_link_ratio_off_over_nofilt"], link, rtol=1e-9)
    head = next(csv.reader(open(tmp_path / "more" / "fig14_dff.csv")))
    assert {"err0_nofilt_rad", "err1_nofilt_rad", "link_err0_nofilt_rad", "link_err1_nofilt_rad", "i0_nofilt_A",
            "i1_nofilt_A"} <= set(head)
    md = (tmp_path / "more" / "report.md").read_text(encoding="utf-8")
    assert re.search(r"^\| nofilt \|", md, re.M), "the variant's table row"


@pytest.mark.skipif(not (HAVE_SIM and HAVE_PLANNER), reason="extension built without the simulator/planner")
def test_a_square_method_appended_to_the_list_is_run_and_reported(tmp_path: Path,
                                                                  monkeypatch: pytest.MonkeyPatch) -> None:
    """A third method (the DCM moves again, under another name) appended to square.METHODS gets
    its log file, its Table 6 rows and JSON entries equal to the DCM's; the DCM and S-curve
    figures stay those of a run without it."""
    robot = dd.Robot.paper_ddscara()
    settings = rp.Settings.make(quick=True, sections=("square",), tm_list=(0.4,))
    base = rp.run(robot, tmp_path / "base", settings, quiet=True)
    assert base.ok, base.errors
    dcm = square.METHODS[1]
    monkeypatch.setattr(square, "METHODS", [*square.METHODS,
                                            square.SquareMethod("DCM again", "dcm2", "#777777", dcm.trajectory,
                                                                dcm.planned_loss)])
    res = rp.run(robot, tmp_path / "more", settings, quiet=True)
    assert res.ok, res.errors
    assert (tmp_path / "more" / "square_log_dcm2_tm400.csv").read_bytes() == \
        (tmp_path / "more" / "square_log_dcm_tm400.csv").read_bytes()
    by = json.loads((tmp_path / "more" / "square_summary.json").read_text())["by_tm"]["0.4"]
    by0 = json.loads((tmp_path / "base" / "square_summary.json").read_text())["by_tm"]["0.4"]
    for k in by0:
        assert by[k] == by0[k], k
    assert by["mae_dcm2_deg"] == by["mae_dcm_deg"] and by["loss_reduction_dcm2_pct"] == by["loss_reduction_pct"]
    rows = [r for r in _rows(tmp_path / "more" / "table6.csv") if r["method"] == "DCM again"]
    assert [r["mae_deg"] for r in rows] == [r["mae_deg"] for r in _rows(tmp_path / "more" / "table6.csv")
                                            if r["method"] == "DCM"]
