"""report.html of a run and of a study, opened in headless Chromium (Debian's ``chromium``, which .ci/run
installs): every image loads, the tables are there, and the screenshot shows a page, not a blank."""
from __future__ import annotations

import json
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
    """The tags of a page: images (src), tables (their header cells; ``rows``: their body cells, by table and
    row), links (href), section headings (h2)."""

    def __init__(self):
        super().__init__()
        self.images, self.links, self.tables, self.rows, self.headings = [], [], [], [], []
        self._in = None

    def handle_starttag(self, tag, attrs):
        attrs = dict(attrs)
        if tag == "img":
            self.images.append(attrs.get("src", ""))
        elif tag == "a":
            self.links.append(attrs.get("href", ""))
        elif tag == "table":
            self.tables.append([])
            self.rows.append([])
        elif tag == "tr" and self.rows:
            self.rows[-1].append([])
        elif tag in ("th", "td", "h2"):
            self._in = tag
            if tag == "h2":
                self.headings.append("")

    def handle_endtag(self, tag):
        if tag == self._in:
            self._in = None

    def handle_data(self, data):
        if self._in == "th" and self.tables:
            self.tables[-1].append(data)
        elif self._in == "td" and self.rows:
            self.rows[-1][-1].append(data)
        elif self._in == "h2":
            self.headings[-1] += data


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


# spp: auto's files (camsim.adaptive, camsim.runner), written here with known arrays: no render.
SPP_HEADER = ["view", "mean spp", "max spp", "pilot spp per pixel", "% pixels meeting the budget",
              "pixels at max spp, unmet"]
TIERS = [16, 25, 36, 72, 128]
ALPHA2 = 0.1


def _adaptive_run(out: Path, views: dict[str, tuple[int, int]], missing: str | None = None) -> dict:
    """A run folder holding render/<view>_samples.exr (random tiers and log-normal ratios about alpha^2, so some
    pixels miss the budget, some at the top tier) and a noise_budget.json for ``views`` {name: (H, W)}, plus a
    record for ``missing`` without its file; {view: (spp, ratio, pilot_samples)}."""
    from camsim.sensor import io as sensor_io

    rng = np.random.default_rng(26)
    (out / "render").mkdir(parents=True)
    arrays, records = {}, {}
    for view, (h, w) in list(views.items()) + ([(missing, (8, 8))] if missing else []):
        spp = rng.choice(np.array(TIERS, np.float32), size=(h, w), p=[0.6, 0.15, 0.1, 0.1, 0.05])
        ratio = (ALPHA2 * rng.lognormal(-1.0, 1.5, size=(h, w))).astype(np.float32)
        pilot = 2 * TIERS[0] * (-(-h // 3)) * (-(-w // 3))  # two passes of n_0 on every third pixel
        records[view] = {"alpha2": ALPHA2, "base_pass_spp": TIERS[0], "pixels": h * w, "tiers_spp": TIERS,
                         "spp_mean": float(spp.mean()), "spp_max": int(spp.max()), "samples": int(spp.sum()),
                         "pilot_samples": pilot, "fraction_met": float(np.mean(ratio <= ALPHA2)),
                         "worst_ratio": float(ratio.max()), "hit_max_unmet": 0, "unmet_ratio_median": 0.0,
                         "ratio_median": float(np.median(ratio))}
        if view != missing:
            sensor_io.write_exr(out / "render" / f"{view}_samples.exr", np.stack([spp, ratio], axis=-1),
                                ("spp", "budget_ratio"))
            arrays[view] = (spp.astype(np.float64), ratio.astype(np.float64), pilot)
    noise = {"spp": "auto", "sampler": "multijitter", "alpha2": ALPHA2, "adaptive_per_view": records,
             "ratio_per_view": {v: r["ratio_median"] for v, r in records.items()}}
    noise["max_ratio"] = max(noise["ratio_per_view"].values())
    (out / "render" / "noise_budget.json").write_text(json.dumps(noise))
    return arrays


def _spp_rows(page: _Page) -> list[list[str]]:
    (index,) = [i for i, header in enumerate(page.tables) if header == SPP_HEADER]
    return [r for r in page.rows[index] if r]


def test_adaptive_run_report_shows_samples_per_pixel(tmp_path):
    from camsim import html_report

    out = tmp_path / "run"
    # the second view is wider than the page's map (html_report.MAX_MAP_PX): shown as block means
    arrays = _adaptive_run(out, {"view_000": (30, 40), "view_001": (60, 2 * html_report.MAX_MAP_PX + 7)})
    page = _parse(html_report.write(out, "adaptive"))
    assert "Samples per pixel" in page.headings and "Exposure and render noise" in page.headings
    # the fraction-met plot, the spp maps, the histogram
    assert len([s for s in page.images if s.startswith("data:image/png;base64,")]) == 3
    rows = _spp_rows(page)
    assert [r[0] for r in rows] == list(arrays)
    for row, (view, (spp, ratio, pilot)) in zip(rows, arrays.items()):
        met = ratio <= ALPHA2
        mean, top, pilot_pp, met_pct = (float(v) for v in row[1:5])
        # printed with 1, 2 and 2 decimals: within half a unit of the last digit of the values from the arrays
        assert abs(mean - spp.mean()) <= 0.05 + 1e-9, view
        assert abs(pilot_pp - pilot / spp.size) <= 0.005 + 1e-9, view
        assert abs(met_pct - 100 * met.mean()) <= 0.005 + 1e-9, view
        assert int(top) == TIERS[-1] and int(row[5]) == np.count_nonzero((spp == TIERS[-1]) & ~met) > 0, view
    text = (out / "report.html").read_text(encoding="utf-8")
    medians = [float(np.median(r)) for _, r, _ in arrays.values()]  # ratio_per_view: each view's median
    assert (f"at each pixel's own signal, median over the pixels of a view: {100 * min(medians):.2f}-"
            f"{100 * max(medians):.2f} %") in text
    assert "Missing" not in text and str(tmp_path) not in text


def test_adaptive_report_names_a_missing_samples_file(tmp_path):
    from camsim import html_report

    out = tmp_path / "run"
    arrays = _adaptive_run(out, {"view_000": (12, 16)}, missing="view_001")
    page = _parse(html_report.write(out, "adaptive"))
    assert [r[0] for r in _spp_rows(page)] == list(arrays) == ["view_000"]
    assert "Missing: render/view_001_samples.exr" in (out / "report.html").read_text(encoding="utf-8")


def test_fixed_spp_report_has_no_samples_section(tmp_path):
    from camsim import html_report

    out = tmp_path / "run"
    (out / "render").mkdir(parents=True)
    noise = {"spp": 32, "pilot": {"spp": 8, "ratio": 0.2}, "ratio_per_view": {"view_000": 0.05, "view_001": 0.07},
             "ratio_incl_edges_per_view": {"view_000": 0.06, "view_001": 0.08}, "max_ratio": 0.07}
    (out / "render" / "noise_budget.json").write_text(json.dumps(noise))
    page = _parse(html_report.write(out, "fixed"))
    assert "Exposure and render noise" in page.headings and "Samples per pixel" not in page.headings
    assert SPP_HEADER not in page.tables
    assert len([s for s in page.images if s.startswith("data:image/png;base64,")]) == 1  # the mid-grey bars
    assert "own signal" not in (out / "report.html").read_text(encoding="utf-8")


@needs_browser
def test_adaptive_report_opens_in_the_browser(tmp_path):
    from camsim import html_report

    out = tmp_path / "run"
    _adaptive_run(out, {"view_000": (30, 40), "view_001": (24, 32)})
    report = html_report.write(out, "adaptive")
    _check_in_browser(report, tmp_path, expected_images=len(_parse(report).images))
