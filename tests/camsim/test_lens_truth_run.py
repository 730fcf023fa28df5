"""A calibration run through a real lens (camera.lens): the truth's K and distortion are the fit to the lens's
real chief rays (recorded as a fit, with its residual), the rendered corners land on the truth's projection (as
close as on the calibration's own fit), and the calibration recovers every intrinsic within 4 of camsim's own
std. The kernel's rays against the ray map: tests/renderer/test_camera_real_lens.py."""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from camsim import assemble, config
from camsim.calibrate.camera_model import CameraModel
from conftest import write_config

RUN = {"name": "real_lens_ci", "seed": 7,
       "camera": {"resolution": [320, 240], "pixel_pitch_um": 15, "focal_length_mm": 8.0, "f_number": 4.0,
                  "focus_distance_m": 0.6, "lens": {"prescription": "wide_22mm"}},
       "sensor": {"exposure_time_s": 0.0025, "full_well_e": 10000},
       "illumination": {"illuminant": "D65", "illuminance_lux": 500},
       "targets": [{"type": "checkerboard", "inner_corners": [9, 6], "square_mm": 25, "margin_squares": 1}],
       "views": {"generate": {"count": 8, "distance_m": [0.35, 0.6], "max_tilt_deg": 40, "margin_px": 10}},
       "calibration": {"model": "k1k2p1p2k3"},
       "render": {"spp": 64}}


def test_real_lens_run_truth_is_the_fit_and_the_calibration_recovers_it(tmp_path):
    from camsim.cli import main

    path = write_config(tmp_path / "c.yaml", RUN)
    out = tmp_path / "run"
    assert main(["run", str(path), "--out", str(out), "--quiet", "--no-cache"]) == 0
    truth = CameraModel.read_json(out / "truth" / "camera.json")
    lens = assemble.lens_of(config.load(path))
    np.testing.assert_allclose(truth.K, lens.K, rtol=1e-12)
    doc = json.loads((out / "truth" / "camera.json").read_text())
    import jsonschema

    from camsim.calibrate.camera_model import json_schema

    jsonschema.validate(doc, json_schema())
    record = doc["lens"]["real_lens"]
    assert record["prescription"] == "wide_22mm" and "Nakamura" in record["source"]
    assert record["fit"]["model"].startswith("k1k2k3 fit to the real chief rays")
    assert record["fit"]["residual_max_px"] < 0.01
    k1, k2, k3 = lens.fit["coefficients"]
    np.testing.assert_allclose(truth.dist, [k1, k2, 0.0, 0.0, k3], rtol=1e-12)
    geo = json.loads((out / "calibration" / "geometric.json").read_text())
    # the rendered corners land on the truth's projection as closely as on the fit's own: the corner noise (a
    # truth turned, mirrored or scaled wrong would put them pixels away)
    assert geo["truth_reprojection_rms_px"] < 1.5 * geo["rms_px"], (geo["truth_reprojection_rms_px"], geo["rms_px"])
    est = CameraModel.read_json(out / "calibration" / "camera.json")
    names = ("fx", "fy", "cx", "cy")
    error = np.r_[np.diag(est.K)[:2] - np.diag(truth.K)[:2], est.K[:2, 2] - truth.K[:2, 2]]
    std = np.array([geo["std"][n] for n in names])
    assert np.all(np.abs(error) < 4 * std), dict(zip(names, error / std))
    # every model fitted to the lens's ray map, and the estimate scored against the map itself
    fits = json.loads((out / "truth" / "lens_models.json").read_text())
    assert [f["model"] for f in fits["fits"]] == ["k1k2", "fisheye", "k1k2p1p2k3", "rational", "thin_prism"]
    assert fits["needs"] in fits["fit_within"]
    assert (out / "truth" / "lens_models.png").stat().st_size > 10_000
    scored = json.loads((out / "calibration" / "ray_map_error.json").read_text())
    assert scored["model"] == "k1k2p1p2k3" and 0 < scored["rms_px"] <= scored["max_px"]
    assert "against the lens's ray map" in (out / "calibration" / "summary.txt").read_text()
    import OpenEXR

    with OpenEXR.File(str(out / "truth" / "ray_map.exr")) as f:
        x, y = (f.channels()[c].pixels for c in ("ray.X", "ray.Y"))
        # no dispersion: no channels; a real lens: its chief rays from infinity beside those at the focus distance
        assert sorted(f.channels()) == ["centroid.X", "centroid.Y", "infinity.ray.X", "infinity.ray.Y", "ray.X",
                                        "ray.Y"]
        assert "does not disperse" in f.header()["truthChannels"]
        xi = f.channels()["infinity.ray.X"].pixels
    from camsim import lens_truth

    u, v = np.array([0, 160, 319, 37]), np.array([0, 120, 239, 201])
    xe, ye = lens_truth.ray_map(lens, u, v)
    np.testing.assert_allclose(x[v, u], xe, rtol=1e-6, atol=1e-9)
    np.testing.assert_allclose(y[v, u], ye, rtol=1e-6, atol=1e-9)
    xi_e, _ = lens_truth.ray_map(lens, u, v, lens.radial_profile(at_infinity=True))
    np.testing.assert_allclose(xi[v, u], xi_e, rtol=1e-6, atol=1e-9)
    assert np.abs(xi[v, u] - x[v, u]).max() > 1e-6   # the wide angle's pupil moves: the two maps differ


def test_a_fisheye_lens_needs_a_fisheye_or_rational_model():
    """The Muller fisheye at 3 mm on a 4.8 x 3.6 mm sensor (90 deg diagonal): OpenCV's 5 coefficients leave pixels
    of error at the corners (a polynomial in tan(theta) cannot follow theta near 45 degrees), Kannala-Brandt and the
    rational model fit to a thousandth of a pixel; so the truth's camera.json is the Kannala-Brandt fit."""
    from camsim import lens_truth, lenses
    from camsim.optics.real_lens import RealLensCamera
    from camsim.optics.thin_lens import ThinLensCamera

    cam = RealLensCamera.for_camera(ThinLensCamera(0.003, 4.0, 0.4, (3.75e-6, 3.75e-6), (1280, 960)),
                                    lenses.read("fisheye_10mm"))
    fits = {f["model"]: f for f in lens_truth.fit_all(cam)["fits"]}
    assert fits["k1k2p1p2k3"]["residual_max_px"] > 1.0
    assert fits["fisheye"]["residual_max_px"] < 0.01 and fits["rational"]["residual_max_px"] < 0.01
    # where each fails: OpenCV's 5, fitted over the whole image, leaves 0.3-0.5 px everywhere and 3 px at the
    # corners (its worst ring the outermost), K-B nowhere
    brown = fits["k1k2p1p2k3"]
    assert fits["fisheye"]["fails_beyond_px"] is None and brown["fails_beyond_px"] < 100
    assert max(brown["ring_residual_max_px"]) == brown["residual_max_px"] == brown["ring_residual_max_px"][-1]
    assert min(brown["ring_residual_max_px"]) > lens_truth.NEEDS_PX
    assert lens_truth.fit_all(cam)["needs"] == "fisheye"
    assert cam.fit["model"].startswith("kannala_brandt") and cam.fit["residual_max_px"] < 0.01
    assert cam.fit["other"]["k1k2k3"] > 1.0 and cam.fisheye is not None and not any(cam.distortion)


def test_lensfun_lens_run_truth_is_the_fit_and_the_corners_land_on_it(tmp_path):
    """camera.lens.lensfun end to end (320x240, 8 views, 32 spp): camera.json records lensfun's calibration and the
    truth's fit to it (schema-valid), the truth's ray map is lensfun's distortion inverted (numpy, lensfun's own
    formula), the rendered corners land on the truth's projection as closely as on the calibration's fit, and the
    estimate is scored against the map."""
    import pytest

    pytest.importorskip("lensfunpy")
    import jsonschema

    from camsim import lens_truth
    from camsim.calibrate.camera_model import json_schema
    from camsim.cli import main

    model = "Canon PowerShot SX220 HS & compatibles, with CHDK's DNG"
    run = {**RUN, "name": "lensfun_ci", "camera": {**RUN["camera"], "lens": {"lensfun": model}},
           "render": {"spp": 32}}
    path = write_config(tmp_path / "c.yaml", run)
    out = tmp_path / "run"
    assert main(["run", str(path), "--out", str(out), "--quiet", "--no-cache"]) == 0
    doc = json.loads((out / "truth" / "camera.json").read_text())
    jsonschema.validate(doc, json_schema())
    record = doc["lens"]["lensfun"]
    assert record["model"] == model and record["distortion"]["model"] == "ptlens"
    assert record["vignetting"] is not None and record["tca"] is not None
    lens = assemble.lens_of(config.load(path))
    a, b, c = record["distortion"]["terms"]
    unit = record["unit_mm"] * 1e-3
    u, v = np.array([0.0, 160.0, 319.0, 37.0]), np.array([0.0, 120.0, 239.0, 201.0])
    x, y = lens_truth.ray_map(lens, u, v)
    # forward through lensfun's ptlens formula from the map's point: back on the pixel (x = r_u U / d1)
    r_u = np.hypot(x, y) * lens.image_distance_m / unit
    r_d = r_u * (a * r_u ** 3 + b * r_u ** 2 + c * r_u + 1 - a - b - c)
    film = np.hypot(u - 159.5, v - 119.5) * 15e-6
    np.testing.assert_allclose(r_d * unit, film, rtol=0, atol=1e-3 * 15e-6)   # 1e-3 px (the map's interpolation)
    geo = json.loads((out / "calibration" / "geometric.json").read_text())
    assert geo["truth_reprojection_rms_px"] < 1.5 * geo["rms_px"], (geo["truth_reprojection_rms_px"], geo["rms_px"])
    scored = json.loads((out / "calibration" / "ray_map_error.json").read_text())
    assert 0 < scored["rms_px"] <= scored["max_px"]
    assert "lensfun: Canon PowerShot SX220" in (out / "calibration" / "summary.txt").read_text()
    import OpenEXR

    with OpenEXR.File(str(out / "truth" / "ray_map.exr")) as f:   # the TCA: per-channel maps
        ch = f.channels()
        g, red = ch["ray.X"].pixels[0, 0], ch["R.ray.X"].pixels[0, 0]
        np.testing.assert_array_equal(ch["centroid.X"].pixels, ch["ray.X"].pixels)   # a thin lens: no coma
    vr = record["tca"]["terms"][0]
    assert 1 / vr - 1e-4 < red / g < 1.0, (red / g, 1 / vr)   # red imaged larger: its rays come from nearer the axis


def test_channel_maps_are_the_signal_weighted_means_of_the_wavelengths_maps():
    """lens_truth.channel_profiles on the dispersive double Gauss: a channel whose signal sits at one wavelength of
    the grid gets that wavelength's chief-ray and centroid profiles; one split evenly between two gets their mean;
    and the blue and red chief rays differ (lateral colour)."""
    from camsim import lens_truth, lenses
    from camsim.optics.real_lens import RealLensCamera
    from camsim.optics.thin_lens import ThinLensCamera

    cam = RealLensCamera.for_camera(ThinLensCamera(0.05, 2.8, 3.0, (120e-6, 120e-6), (240, 160)),
                                    lenses.read("dgauss_50mm"))
    wl = np.arange(400.0, 701.0, 5.0)
    spike = lambda *at: sum(np.where(np.isclose(wl, a), 1.0, 0.0) for a in at)  # noqa: E731
    # the grid runs from the lowest to the highest wavelength any channel sees, 25 nm apart: 450, 475, ... 650
    out = lens_truth.channel_profiles(cam, [("B", wl, spike(450.0)), ("R", wl, spike(650.0)),
                                            ("M", wl, spike(500.0, 550.0))])
    for name, at in (("B", 450.0), ("R", 650.0)):
        np.testing.assert_allclose(out[name][0][1], cam.radial_profile(wavelength_nm=at)[1], rtol=1e-12)
        np.testing.assert_allclose(out[name][1][1], cam.centroid_profile(wavelength_nm=at)[1], rtol=1e-12)
    mean = 0.5 * (cam.radial_profile(wavelength_nm=500.0)[1] + cam.radial_profile(wavelength_nm=550.0)[1])
    np.testing.assert_allclose(out["M"][0][1], mean, rtol=1e-12)
    assert abs(out["R"][0][1][-1] - out["B"][0][1][-1]) * cam.K[0, 0] > 0.01   # pixels of lateral colour


def test_the_fisheyes_moving_pupil_alone_puts_its_calibrated_focal_length_low():
    """scenes/calibration_real_lens.yaml's fisheye: its calibration put fx, fy 0.16-0.17 px (5-6 std) below the
    truth. Noise-free corners, each imaged by the real chief ray at its own distance (the views' boards at
    0.2-0.37 m), calibrated by camsim's solver (Kannala-Brandt) already come out 0.2 px low; imaged instead by the one
    map of the focus distance (a single-viewpoint camera, what the truth is fitted to) they give K back to 1e-3
    px. So the bias is the lens (its entrance pupil moves with field, so its ray map depends on distance), not the
    render or the solver."""
    import math

    from camsim.calibrate import pipeline
    from camsim.optics.real_lens import chief_ray_map
    from camsim.optics.targets import target_points_world
    from conftest import ROOT

    cfg = config.load(ROOT / "scenes" / "calibration_real_lens.yaml")
    cam = assemble.lens_of(cfg)
    views = assemble.views_of(cfg, cam)
    pts = target_points_world(cfg.targets[0].model_dump())
    (cx, cy), pitch = cam.principal_point_px, cam.pixel_pitch_m[0]
    radii = np.linspace(0.0, cam.film_radius_m() * 1.02, 1201)[1:]
    maps = {}

    def image(X, depth):
        key = round(depth, 4)   # 0.1 mm: the map moves 1e-3 px over it
        if key not in maps:
            maps[key] = chief_ray_map(cam.prescription, radii, key)[0]
        rho = math.hypot(X[0], X[1])
        s = np.interp(rho / X[2], maps[key], radii) / pitch / rho
        return cx + s * X[0], cy + s * X[1]

    def calibrated_K(single_depth):
        corners = [np.array([image(X, single_depth or X[2]) for X in pts @ v.R.T + v.t]) for v in views]
        return pipeline.calibrate_detections(corners, tuple(cam.resolution), (9, 6), 25.0, model="fisheye").result.K

    own = calibrated_K(None) - cam.K
    single = calibrated_K(cam.focus_distance_m - cam.film_distance_m) - cam.K
    assert np.abs(single).max() < 1e-3, single
    assert own[0, 0] < -0.1 and own[1, 1] < -0.1, own


def test_lens_models_are_the_same_bits_whatever_the_memory_layout():
    """truth/lens_models.json in processes whose memory differs (arrays of other sizes allocated first): the same
    bytes. The rational fit to a rotationally symmetric lens is degenerate (numerator and denominator trade), and
    with MINPACK's finite differences its coefficients moved 1e-5 relative with where the arrays happened to lie
    (0 and 1000 elements allocated first gave two outcomes); the models' analytic Jacobian makes it reproducible."""
    import subprocess
    import sys

    script = ("import hashlib, json, sys, numpy as np\n"
              "from camsim import config, assemble, lens_truth\n"
              "cam = assemble.lens_of(config.load(sys.argv[2]))\n"
              "junk = [np.empty(int(sys.argv[1]) + k) for k in range(50)]\n"
              "print(hashlib.sha256(json.dumps(lens_truth.fit_all(cam)).encode()).hexdigest())\n")
    scene = str(Path(__file__).resolve().parents[2] / "scenes" / "calibration_real_lens.yaml")
    digests = {subprocess.run([sys.executable, "-c", script, str(n), scene], capture_output=True, text=True,
                              check=True).stdout for n in (0, 1000, 100000)}   # 2 results before
    assert len(digests) == 1, digests
