"""pyproject.toml tells the truth: its version floors cover what the package's code uses, and
tools/setup installs the lists pyproject declares (tools/demo the runtime ones only)."""
from __future__ import annotations

import os
import re
import tomllib
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
PKG = ROOT / "python" / "ddscara"

#: numpy functions and the release that introduced them (numpy release notes).
NUMPY_SINCE: dict[str, tuple[int, int]] = {
    "trapezoid": (2, 0), "cumulative_sum": (2, 0), "cumulative_prod": (2, 0), "concat": (2, 0),
    "permute_dims": (2, 0), "isdtype": (2, 0), "vecdot": (2, 0), "bitwise_count": (2, 0), "unstack": (2, 1),
    "matvec": (2, 2), "vecmat": (2, 2),
}
#: standard-library modules and the Python that introduced them.
STDLIB_SINCE: dict[str, tuple[int, int]] = {"tomllib": (3, 11), "zoneinfo": (3, 9), "graphlib": (3, 9)}


def _pyproject() -> dict:
    return tomllib.loads((ROOT / "pyproject.toml").read_text())


def _floor(spec: str) -> tuple[str, tuple[int, ...]]:
    """'numpy>=2.0' -> ('numpy', (2, 0)); a requirement without '>=' has floor ()."""
    m = re.match(r"\s*([A-Za-z0-9_.\-]+)(\[[^\]]*\])?\s*(?:>=\s*([0-9.]+))?", spec)
    assert m, spec
    return m.group(1).lower(), tuple(int(x) for x in m.group(3).split(".")) if m.group(3) else ()


def _sources() -> str:
    return "\n".join(p.read_text() for p in sorted(PKG.rglob("*.py")))


def test_numpy_floor_covers_the_numpy_functions_used() -> None:
    floors = dict(_floor(s) for s in _pyproject()["project"]["dependencies"])
    used = {name for name in NUMPY_SINCE if re.search(rf"\bnp\.{name}\(", _sources())}
    assert used, "the scan found none of the listed functions: is the package's source where expected?"
    need = max(NUMPY_SINCE[n] for n in used)
    assert floors["numpy"] >= need, f"the code calls np.{sorted(used)} (numpy >= {need}) but pyproject allows numpy {floors['numpy']}"


def test_python_floor_covers_the_stdlib_modules_imported() -> None:
    m = re.match(r">=\s*([0-9.]+)", _pyproject()["project"]["requires-python"])
    assert m
    floor = tuple(int(x) for x in m.group(1).split("."))
    src = _sources()
    for mod, since in STDLIB_SINCE.items():
        # An import guarded by a version check would be fine; this package imports them plainly.
        if re.search(rf"^\s*import {mod}\b|^\s*from {mod} import", src, re.M) and "sys.version_info" not in src:
            assert floor >= since, f"the code imports {mod} (Python >= {since}) but requires-python is {floor}"


def test_matplotlib_floor_supports_the_numpy_floor() -> None:
    floors = dict(_floor(s) for s in _pyproject()["project"]["dependencies"])
    if floors["numpy"] >= (2, 0):  # matplotlib < 3.8.4 wheels are built against numpy 1.x and fail under 2
        assert floors["matplotlib"] >= (3, 8, 4)


def _setup_list(var: str) -> set[str]:
    m = re.search(rf'^{var}="([^"]*)"', (ROOT / "tools" / "setup").read_text(), re.M)
    assert m, f"tools/setup has no {var}= list"
    return {_floor(x)[0] for x in m.group(1).split()}


def test_tools_setup_installs_what_pyproject_declares() -> None:
    pp = _pyproject()
    runtime = {_floor(s)[0] for s in pp["project"]["dependencies"] + pp["build-system"]["requires"]}
    assert runtime <= _setup_list("RUNTIME_DEPS")
    test = {_floor(s)[0] for s in pp["project"]["optional-dependencies"]["test"]}
    assert test <= _setup_list("TEST_DEPS")
    assert not (_setup_list("TEST_DEPS") & runtime), "a test-only list entry is a runtime dependency"
    demo = (ROOT / "tools" / "demo").read_text()
    assert "DDSCARA_SETUP_TESTS=0" in demo, "tools/demo must not install the test packages"


@pytest.mark.parametrize("spec,expected", [("numpy>=2.0", ("numpy", (2, 0))), ("dask[distributed]>=2024.1", ("dask", (2024, 1))),
                                           ("pin", ("pin", ()))])
def test_floor_parser(spec: str, expected: tuple) -> None:
    assert _floor(spec) == expected


def test_tracked_symlinks_stay_inside_the_checkout() -> None:
    """A committed symlink to a local folder (a `.venv` pointing into a worktree) works on the machine
    that made it and breaks a fresh clone: every tracked symlink must resolve inside the repository."""
    import shutil
    import subprocess

    if shutil.which("git") is None or not (ROOT / ".git").exists():
        pytest.skip("not a git checkout")
    listing = subprocess.run(["git", "-C", str(ROOT), "ls-files", "-s"], check=True,
                             capture_output=True, text=True).stdout
    outside = []
    links = []
    for line in listing.splitlines():
        if not line.startswith("120000 "):
            continue
        meta, path = line.split("\t", 1)
        links.append(path)
        # The link's target as committed (not as this machine happens to resolve it).
        target = subprocess.run(["git", "-C", str(ROOT), "cat-file", "blob", meta.split()[1]], check=True,
                                capture_output=True, text=True).stdout
        resolved = Path(os.path.normpath(ROOT / Path(path).parent / target))
        if Path(target).is_absolute() or ROOT not in resolved.parents:
            outside.append(f"{path} -> {target}")
    assert outside == [], f"tracked symlinks leaving the checkout: {outside}"
    assert ".venv" not in links and "build" not in links


def test_tools_check_configures_the_test_tree_as_the_wheel_build_does() -> None:
    """tools/check builds the wheel in its test tree (stage 3 in stage 1's build/check): every cmake define of
    pyproject.toml but the test switches must be set the same way in stage 1, or the two configurations would
    flip the tree back and forth and stages 1-2 would test an extension unlike the wheel."""
    defines = _pyproject()["tool"]["scikit-build"]["cmake"]["define"]
    check = (ROOT / "tools" / "check").read_text()
    stage1 = check[check.index("configure_check() {"):check.index("\n}", check.index("configure_check() {"))]
    # Stage 3's configure-only check of pyproject's own setup (the lines up to its dry run).
    start = check.index("-B build/wheel-config")
    wheel_config = check[start:check.index("ninja -C build/wheel-config", start)]
    for key, value in defines.items():
        if key in ("DDSCARA_BUILD_TESTS", "DDSCARA_BUILD_BENCHMARKS"):
            assert f"-C cmake.define.{key}=ON" in check, key  # stage 3 turns them on for the shared tree
            assert f"-D{key}=ON" in stage1, key
        else:
            assert f"-D{key}={value}" in stage1, f"tools/check stage 1 lacks -D{key}={value} (pyproject.toml)"
        assert f"-D{key}={value}" in wheel_config, f"tools/check's wheel-config lacks -D{key}={value} (pyproject.toml)"
