"""The camera and the rendered ground view shared by the inverse-projection tests (tests/calibrate/test_projection.py)
and the ``camsim measure`` tests (tests/camsim/commands/test_measure.py)."""
from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from camsim.calibrate import projection
from camsim.calibrate.camera_model import CameraModel, View

K = np.array([[600.0, 0.0, 322.5], [0.0, 600.0, 237.5], [0.0, 0.0, 1.0]])
DIST = np.array([-0.25, 0.08, 0.0008, -0.0005, -0.01])
GROUND = projection.Plane((0.0, 0.0, 0.0), (0.0, 0.0, 1.0))
BOARD = {"type": "checkerboard", "inner_corners": (7, 4), "square_mm": 200.0, "margin_squares": 1,
         "white_reflectance": 0.85, "black_reflectance": 0.04, "position_m": (0.0, 0.0, 0.0),
         "rotation_deg": (0.0, 0.0, 0.0)}
CAMERA_POSITION_M, LOOK_AT_M = (0.6, -2.8, -1.3), (0.6, 0.35, 0.0)   # 1.3 m above the ground (up is -z)


def look_at(position, target):
    """R, t of a camera at ``position`` looking at ``target`` with the world's -z up in the image."""
    z = np.subtract(target, position) / np.linalg.norm(np.subtract(target, position))
    x = np.cross((0.0, 0.0, 1.0), z)
    x /= np.linalg.norm(x)
    R = np.stack([x, np.cross(z, x), z])
    return R, -R @ np.asarray(position)


def distorted_model():
    R, t = look_at(CAMERA_POSITION_M, LOOK_AT_M)
    return CameraModel((640, 480), K, DIST, [View("ground", R, t)])


@pytest.fixture(scope="session")
def ground_view(mi, small_run):
    """The CI calibration run's camera (same K), stopped down to f/8, 1.3 m above a 7x4 checkerboard of 20 cm
    squares lying on the ground 3.1-3.7 m away; rendered, exposed and developed like a run's views, corners
    detected in the linear gray image."""
    from camsim.calibrate.detect import detect_checkerboard
    from camsim import config
    from camsim.assemble import lens_of, sensor_of
    from camsim.optics import spectra
    from camsim.optics.targets import target_points_world
    from camsim.renderer import render, scene
    from camsim.sensor import isp

    cfg = config.load(small_run / "scene.yaml")
    base_lens = lens_of(cfg)
    lens = dataclasses.replace(base_lens, f_number=8.0)
    assert np.array_equal(lens.K, base_lens.K)
    sensor = sensor_of(cfg)
    wavelengths = spectra.wavelength_grid(cfg.render.wavelength_step_nm)
    weights, band_scale = sensor.bands(wavelengths)
    sc = scene.build(mi, {"illumination": cfg.illumination.model_dump(), "targets": [BOARD]}, wavelengths)
    R, t = look_at(CAMERA_POSITION_M, LOOK_AT_M)
    cam = render.make_sensor(mi, lens, R, t, [(wavelengths, weights[:, c]) for c in range(weights.shape[1])], 16)
    integrals = render.render(mi, sc, cam, seed=11)
    frame = sensor.expose(integrals, band_scale, lens.irradiance_factor,
                          4 * cfg.sensor.exposure_time_s, np.random.default_rng(5), keep_electrons_mean=False)
    illum = spectra.illuminant_spd(cfg.illumination.illuminant, wavelengths, 1.0)
    wb = isp.illuminant_white_balance_gains(wavelengths, sensor.quantum_efficiency(wavelengths)[0], illum,
                                            sensor.channel_names)
    rgb = isp.develop(frame.dn, frame.cfa_pattern, frame.black_level_dn, frame.white_level_dn, wb_gains=wb,
                      channel_names=frame.channel_names)
    gray = np.clip(rgb.mean(axis=2) * 65535.0 + 0.5, 0, 65535).astype(np.uint16)
    corners = detect_checkerboard(gray, BOARD["inner_corners"])
    assert corners is not None, "the ground board was not detected"
    truth = CameraModel.read_json(small_run / "out" / "truth" / "camera.json")
    estimate = CameraModel.read_json(small_run / "out" / "calibration" / "camera.json")
    return {"corners": corners, "world": target_points_world(BOARD), "R": R, "t": t,
            "truth": CameraModel(truth.image_size, truth.K, truth.dist, [View("ground", R, t)]),
            "estimate": CameraModel(estimate.image_size, estimate.K, estimate.dist, [View("ground", R, t)])}
