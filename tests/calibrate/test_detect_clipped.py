"""Corners against the truth on a distorted camera whose whites clip (issue 24, part 4).

A CI-size form of the case that regressed: the shipped distorted-lens scene (opencv_sample, 9 % barrel at the
corners) at 320x240 with 15 um pixels (the same field of view), the board's whites at 180 % of the full well.
The board has 4x3 inner corners and is seen at 0.10-0.15 m, so its squares are 44-67 px wide, as on the
800x600 camera (25 mm squares at 0.18-0.32 m with 6 um pixels, 52-93 px). The shipped 9x6 board at 320x240 has
21-37 px squares, where clipped whites put alternate corners of strongly tilted views up to 1 px off with either
code, which hides the regression (0.15-0.45 px RMS over seeds either way).

Two checks, each against the truth's projection of the corners (calibration/corners.json):

1. Paired, with the tolerance from the test's own views: corners from the run's gray image are compared with
   corners found by the same detector on a reference development written here from the DNG alone (what a raw
   developer reads: (DN - BlackLevel) / (WhiteLevel - BlackLevel), gains 1 / AsShotNeutral, colour-demosaicing's
   bilinear demosaic, the mean of R, G, B, the 16-bit range), that is, on what the sensor recorded. Per view v,
   D_v = (mean squared distance from the truth, run) - (the same, reference); the run may not be worse:
   mean(D) <= 3 standard errors of mean(D) (sd(D) / sqrt(n) over the n = 8 views; one-sided, about 1 % false
   alarms for Student's t with 7 degrees of freedom). Measured over seeds 1-12 when this test was written: the
   fixed code gives mean(D) / SE from -1.85 to +2.16 (the two developments agree to 1e-4 px RMS); the code of
   87b43ea..4f4d3d9, which demosaiced the mosaic clipped at the highlights step's level for geometry, +1.8 to
   +7.3 (above 3 in 9 of 12 seeds; +3.9 at the config's seed, 7).
2. The RMS distance over all corners below BOUND_PX, the mean + 4 standard deviations of the same figure over
   seeds 1-12 (0.0807 +- 0.0033 px, range 0.0753-0.0877); the code of 87b43ea..4f4d3d9 gave 0.1077 +- 0.0102
   px, none under 0.0953 (0.1035 px at seed 7). This bound also sees what the paired check cannot: a render or
   sensor change that moves the corners in both developments.
"""
from __future__ import annotations

import json
from fractions import Fraction

import numpy as np
import pytest
import tifffile
from colour_demosaicing import demosaicing_CFA_Bayer_bilinear, masks_CFA_Bayer

from camsim.calibrate.detect import detect_checkerboard
from conftest import ci_sized_config, write_config

SHIPPED_PITCH_UM, PITCH_UM = 3.75, 15.0
# the shipped scene's whites are at ~70 % of the full well at 0.04 s with 3.75 um pixels (its comment); the
# electrons scale with the pixel area
EXPOSURE_S = 0.04 * (SHIPPED_PITCH_UM / PITCH_UM) ** 2 * 180 / 70
INNER_CORNERS = (4, 3)
BOUND_PX = 0.0807 + 4 * 0.0033  # mean + 4 sd over seeds 1-12 (module docstring)
K_SIGMA = 3.0


def _config():
    board = {"type": "checkerboard", "inner_corners": list(INNER_CORNERS), "square_mm": 25, "margin_squares": 1}
    return ci_sized_config("calibration_distorted.yaml", **{
        "name": "clipped_corners", "camera.resolution": [320, 240], "camera.pixel_pitch_um": PITCH_UM,
        "sensor.exposure_time_s": EXPOSURE_S, "targets": [board],
        "views.generate": {"count": 8, "distance_m": [0.10, 0.15], "max_tilt_deg": 45, "look_at_jitter_m": 0.02,
                           "margin_px": 10},
        "render.spp": 32})


def _rational(values):
    return np.array([float(Fraction(int(n), int(d))) for n, d in zip(values[::2], values[1::2])])


def _reference_gray16(dng_path):
    """The recorded values as a 16-bit linear gray image, from the DNG's own tags (independent of camsim's
    pipeline): normalised, white-balanced by 1 / AsShotNeutral, bilinear demosaic, mean of R, G, B."""
    with tifffile.TiffFile(dng_path) as tif:
        page = tif.pages[0]
        tags = {t.name: t.value for t in page.tags.values()}
        dn = page.asarray().astype(np.float64)
    pattern = "".join("RGB"[c] for c in tags["CFAPattern"])  # CFAPlaneColor 0, 1, 2 = R, G, B
    black, white = float(tags["BlackLevel"]), float(tags["WhiteLevel"])
    gains = 1.0 / _rational(tags["AsShotNeutral"])
    gain_map = sum(g * m for g, m in zip(gains / gains[1], masks_CFA_Bayer(dn.shape, pattern)))
    x = (dn - black) / (white - black) * gain_map
    gray = demosaicing_CFA_Bayer_bilinear(x, pattern).mean(axis=2)
    return np.clip(gray * 65535.0 + 0.5, 0, 65535).astype(np.uint16)


def _squared_distances(uv, truth_by_id, ids):
    true = np.array([truth_by_id[i] for i in ids])
    return np.sum((np.asarray(uv) - true) ** 2, axis=1)


@pytest.mark.heavy
def test_clipped_whites_keep_the_corners_on_the_truth(tmp_path):
    from camsim.cli import main

    config = write_config(tmp_path / "scene.yaml", _config())
    out = tmp_path / "out"
    assert main(["run", str(config), "--out", str(out), "--quiet"]) == 0
    exposure = json.loads((out / "exposure.json").read_text())
    assert min(v["clipped_fraction"] for v in exposure.values()) > 0.2  # the whites clip in every view
    corners = json.loads((out / "calibration" / "corners.json").read_text())
    views = corners["views"]
    assert len(views) == 8 and all(v["detected"] for v in views)

    run_ms, ref_ms, every = [], [], []
    for view in views:
        truth_by_id = dict(zip(view["true"]["ids"], view["true"]["uv"]))
        d_run = _squared_distances(view["detected"]["uv"], truth_by_id, view["detected"]["ids"])
        found = detect_checkerboard(_reference_gray16(out / "raw" / f"{view['name']}.dng"), INNER_CORNERS,
                                     "sb")  # the config's detector (calibration.detector's default)
        assert found is not None
        d_ref = _squared_distances(found, truth_by_id, range(len(found)))
        run_ms.append(d_run.mean())
        ref_ms.append(d_ref.mean())
        every.append(d_run)
    D = np.array(run_ms) - np.array(ref_ms)
    se = D.std(ddof=1) / np.sqrt(len(D))
    rms = float(np.sqrt(np.concatenate(every).mean()))
    print(f"truth RMS: run {rms:.4f} px, reference {np.sqrt(np.mean(ref_ms)):.4f} px; paired mean squared "
          f"difference {D.mean():.2e} px^2 (standard error {se:.1e}); bound {BOUND_PX:.4f} px")
    assert D.mean() <= K_SIGMA * se
    geometric = json.loads((out / "calibration" / "geometric.json").read_text())
    # The same corners against the truth projected another way (camera.json's OpenCV model here, the lens for
    # corners.json): the two float64 projections agree to well below 1e-5 px (4e-7 px measured).
    assert geometric["truth_reprojection_rms_px"] == pytest.approx(rms, abs=1e-5)
    assert rms < BOUND_PX
