"""The report's HTML page in a real browser: headless Chromium loads it with every figure
decoded, and its screenshot is not blank. Skips where no Chromium is installed (.ci/run
installs Debian's)."""

from __future__ import annotations

import re
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

from cosim.report import markdown_to_html, miss_explanations
from cosim.results import Result

CHROMIUM = next((p for p in (shutil.which("chromium"), shutil.which("chromium-browser"),
                             shutil.which("google-chrome")) if p), None)
needs_chromium = pytest.mark.skipif(CHROMIUM is None, reason="no Chromium on this machine "
                                    "(apt-get install chromium)")
FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
         "--disable-background-networking", "--disable-component-update", "--disable-sync"]


def _chromium(tmp_path: Path, *args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([CHROMIUM, *FLAGS, f"--user-data-dir={tmp_path / 'profile'}",
                           *args], capture_output=True, text=True, timeout=120)


@pytest.fixture
def page(tmp_path: Path) -> Path:
    t = np.linspace(0.0, 2.0, 2001)
    result = Result(time=t, values={"vehicle.depth": 5.0 * (1.0 - np.exp(-t)),
                                    "depth.depth_ref": 5.0 + 0.0 * t,
                                    "vehicle.planing.force.y":
                                        np.where(np.arange(t.size) % 50 < 10, 150.0, 0.0)},
                    units={}, name="demo")
    pngs = result.plot(tmp_path / "figures")
    assert len(pngs) == 2
    text = "\n".join([
        "# Report", "", "| quantity | ours | verdict |", "|---|---|---|",
        "| depth overshoot | 0 m | pass |", "| depth settling | n/a | **miss** |", "",
        *[f"![{p.stem}](figures/{p.name})" for p in pngs], ""])
    path = tmp_path / "index.html"
    path.write_text(markdown_to_html(text, "demo", base=tmp_path), encoding="utf-8")
    return path


def test_page_is_self_contained_with_coloured_verdicts(page: Path) -> None:
    html = page.read_text()
    assert html.count('src="data:image/png;base64,') == 2
    assert "figures/" not in re.sub(r"alt=\"[^\"]*\"", "", html)
    assert '<td class="pass">pass</td>' in html
    assert '<td class="miss"><strong>miss</strong></td>' in html


@needs_chromium
def test_every_figure_decodes_in_headless_chromium(page: Path, tmp_path: Path) -> None:
    dom = _chromium(tmp_path, "--virtual-time-budget=5000", "--dump-dom", page.as_uri())
    assert 'data-figures="2/2"' in dom.stdout, dom.stderr[-2000:]


@needs_chromium
def test_screenshot_is_not_blank(page: Path, tmp_path: Path) -> None:
    shot = tmp_path / "page.png"
    run = _chromium(tmp_path, "--window-size=1200,1600", f"--screenshot={shot}",
                    page.as_uri())
    assert shot.is_file(), run.stderr[-2000:]
    from matplotlib.image import imread

    pixels = imread(str(shot))[..., :3]
    assert pixels.std() > 0.05            # not one flat colour
    # the figures' own lines are on screen: matplotlib's first colour (31, 119, 180)
    blue = np.all(np.abs(pixels - np.array([31, 119, 180]) / 255.0) < 0.08, axis=2)
    assert blue.sum() > 500, blue.sum()


def test_misses_are_explained_from_the_results_page() -> None:
    sections = miss_explanations()
    assert sections, "docs/results.md has no '### ... (Fig. N)' sections"
    assert any("Fig. 17" in figures for figures, _ in sections)
