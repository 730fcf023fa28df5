"""report.html of a run and of a study, opened in headless Chromium (Debian's ``chromium``, which .ci/run
installs): every image loads, the tables are there, and the screenshot shows a page, not a blank."""
from __future__ import annotations

import re
import shutil
import subprocess
from html.parser import HTMLParser
from pathlib import Path

import numpy as np
import pytest

BROWSER = next((shutil.which(b) for b in ("chromium", "chromium-browser", "google-chrome") if shutil.which(b)),
               None)
needs_browser = pytest.mark.skipif(BROWSER is None, reason="no Chromium: apt-get install chromium (.ci/run does)")


class _Page(HTMLParser):
    """The tags of a page: images (src), tables (their header cells), links (href)."""

    def __init__(self):
        super().__init__()
        self.images, self.links, self.tables, self._in_th = [], [], [], False

    def handle_starttag(self, tag, attrs):
        attrs = dict(attrs)
        if tag == "img":
            self.images.append(attrs.get("src", ""))
        elif tag == "a":
            self.links.append(attrs.get("href", ""))
        elif tag == "table":
            self.tables.append([])
        elif tag == "th":
            self._in_th = True

    def handle_endtag(self, tag):
        if tag == "th":
            self._in_th = False

    def handle_data(self, data):
        if self._in_th and self.tables:
            self.tables[-1].append(data)


def _parse(path: Path) -> _Page:
    page = _Page()
    page.feed(path.read_text(encoding="utf-8"))
    return page


def _browser(args: list[str], tmp_path: Path) -> str:
    """Run headless Chromium (its own profile folder, no sandbox: CI runs as root); its stdout."""
    cmd = [BROWSER, "--headless", "--no-sandbox", "--disable-gpu", "--hide-scrollbars", "--mute-audio",
           f"--user-data-dir={tmp_path / 'chromium-profile'}", "--virtual-time-budget=10000", *args]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=120, check=True).stdout


def _check_in_browser(report: Path, tmp_path: Path, expected_images: int) -> None:
    dom = _browser(["--dump-dom", report.as_uri()], tmp_path)
    body = re.search(r"<body([^>]*)>", dom)
    assert body, dom[:500]
    loaded = re.search(r'data-images-loaded="(\d+)"', body.group(1))
    failed = re.search(r'data-images-failed="(\d+)"', body.group(1))
    assert loaded and failed, body.group(0)  # the page's load handler ran: every image settled
    assert (int(loaded.group(1)), int(failed.group(1))) == (expected_images, 0)
    shot = tmp_path / "shot.png"
    _browser([f"--screenshot={shot}", "--window-size=1280,1600", report.as_uri()], tmp_path)
    from PIL import Image

    pixels = np.asarray(Image.open(shot).convert("L"), dtype=np.float64)
    assert pixels.shape == (1600, 1280)
    # A rendered page: mostly white background, with text, plots and images (dark pixels) in it.
    assert 0.01 < np.mean(pixels < 128) < 0.6 and np.mean(pixels > 240) > 0.3


def test_run_report_lists_views_tables_and_files(small_run):
    out = small_run / "out"
    page = _parse(out / "report.html")
    views = sorted(p.relative_to(out).as_posix() for p in (out / "images").glob("*.png"))
    assert len(views) == 20 and set(views) <= set(page.images)  # the contact sheet links every developed view
    plots = [s for s in page.images if s.startswith("data:image/png;base64,")]
    assert len(plots) == 2  # residuals/uncertainty, exposure/render noise
    assert ["parameter", "unit", "truth", "estimate", "error", "std", "error / std"] in page.tables
    assert ["file", "kind", "bytes"] in page.tables
    for rel in ("raw/view_000.dng", "render/view_000.exr", "calibration/camera.json", "truth/camera.json"):
        assert rel in page.links, rel
    text = (out / "report.html").read_text(encoding="utf-8")
    assert "fx" in text and "Config" in text and str(small_run) not in text  # no folder names: reruns match


@needs_browser
def test_run_report_opens_in_the_browser(small_run, tmp_path):
    report = small_run / "out" / "report.html"
    _check_in_browser(report, tmp_path, expected_images=len(_parse(report).images))


@needs_browser
def test_study_report_opens_in_the_browser(tmp_path):
    from camsim.cli import main

    from conftest import ROOT, write_config
    import yaml

    cfg = yaml.safe_load((ROOT / "scenes" / "dolly_zoom.yaml").read_text())
    cfg["camera"]["resolution"] = [96, 72]
    cfg["camera"]["pixel_pitch_um"] = 50.0
    cfg["render"]["spp"] = 4
    cfg["study"]["frames"] = 3
    assert main(["study", "dolly", str(write_config(tmp_path / "d.yaml", cfg)), "--serial", "--out",
                 str(tmp_path / "o"), "--quiet"]) == 0
    report = tmp_path / "o" / "report.html"
    page = _parse(report)
    assert {"dolly.png", "dolly.gif"} <= set(page.images)
    assert any(t[:1] == ["frame"] for t in page.tables)  # dolly.csv as a table
    _check_in_browser(report, tmp_path, expected_images=len(page.images))
