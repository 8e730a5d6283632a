"""The report's HTML is self-contained, opens in headless Chromium without errors, and its
screenshot shows a rendered page with the figures (not a blank or broken page).

Skips (with the reason) only when no Chromium binary is installed; tools/check installs Debian's
`chromium`.
"""
from __future__ import annotations

import base64
import re
import shutil
import subprocess
from pathlib import Path

import pytest

import ddscara as dd
from ddscara import reproduce as rp

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser") or shutil.which("google-chrome")
FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
         "--disable-background-networking", "--disable-component-update", "--disable-sync", "--hide-scrollbars"]


@pytest.fixture(scope="module")
def report_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("report")
    sections = ["coupling", "table2_scurve"] + (["table2_dcm"] if hasattr(dd, "plan_ptp") else [])
    res = rp.run(dd.Robot.paper_ddscara(), out, rp.Settings.make(quick=True, sections=tuple(sections)), quiet=True)
    assert res.ok, res.errors
    return out


def test_html_is_self_contained(report_dir: Path) -> None:
    html = (report_dir / "report.html").read_text(encoding="utf-8")
    assert html.startswith("<!DOCTYPE html>")
    assert not re.search(r"""(src|href)=["']https?://""", html), "the report must not load anything remote"
    assert "<script" not in html
    imgs = re.findall(r'<img src="([^"]+)"', html)
    assert len(imgs) >= 1
    for src in imgs:
        assert src.startswith("data:image/png;base64,"), src[:60]
        png = base64.b64decode(src.split(",", 1)[1])
        assert png[:8] == b"\x89PNG\r\n\x1a\n"
    # Every figure of the Markdown report is embedded in the HTML.
    md = (report_dir / "report.md").read_text(encoding="utf-8")
    assert len(re.findall(r"!\[[^\]]*\]\(([^)]+\.png)\)", md)) == len(imgs)


def _chromium(args: list[str], tmp: Path) -> subprocess.CompletedProcess[str]:
    return subprocess.run([CHROMIUM, *FLAGS, f"--user-data-dir={tmp / 'profile'}", "--enable-logging=stderr",
                           "--v=0", *args], capture_output=True, text=True, timeout=120)


@pytest.mark.skipif(CHROMIUM is None, reason="no chromium binary on PATH (apt-get install -y chromium)")
def test_report_opens_in_headless_chromium(report_dir: Path, tmp_path: Path) -> None:
    url = (report_dir / "report.html").resolve().as_uri()
    # 1. The DOM after load: the page parsed, the figures are there, no console errors.
    r = _chromium(["--dump-dom", url], tmp_path)
    assert r.returncode == 0, r.stderr[-2000:]
    dom = r.stdout
    assert "reproduction of Liu et al." in dom
    n_fig = len(re.findall(r"!\[[^\]]*\]\(([^)]+\.png)\)", (report_dir / "report.md").read_text(encoding="utf-8")))
    assert n_fig >= 1 and dom.count("<img") == n_fig
    console_errors = [ln for ln in r.stderr.splitlines()
                      if ("CONSOLE" in ln and ("error" in ln.lower() or "uncaught" in ln.lower()))
                      or "Failed to load resource" in ln or "Not allowed to load" in ln]
    assert not console_errors, console_errors
    # 2. A screenshot: the right size, not blank, with coloured plot lines and a readable layout.
    shot = tmp_path / "shot.png"
    r = _chromium([f"--screenshot={shot}", "--window-size=1280,2000", url], tmp_path)
    assert r.returncode == 0, r.stderr[-2000:]
    assert shot.is_file() and shot.stat().st_size > 50_000
    import matplotlib.image as mpimg

    img = mpimg.imread(str(shot))[..., :3]
    assert img.shape[:2] == (2000, 1280)
    grey = img.mean(axis=2)
    assert grey.std() > 0.08, "screenshot is (nearly) uniform: the page did not render"
    dark = grey < 0.35
    assert 0.005 < dark.mean() < 0.5, "expected text on a light page"
    sat = img.max(axis=2) - img.min(axis=2)
    assert (sat > 0.35).mean() > 0.001, "no coloured plot lines visible"
    # The page content is centred in a white column (the main element), as the stylesheet says.
    col = img[:, 640, :].mean(axis=1)
    assert (col > 0.95).mean() > 0.3
    shutil.copy(shot, report_dir / "screenshot.png")  # kept with the report for a human look
