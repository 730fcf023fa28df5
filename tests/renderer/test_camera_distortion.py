"""A rendered grid of straight light strips, seen through a distorting lens (the camera plugin inverts
Brown-Conrady per ray), is bent in the image and straight again after undistortion with the true model."""
from __future__ import annotations

import numpy as np

from camsim.calibrate import lines, mapping
from camsim.calibrate.camera_model import CameraModel
from camsim.optics import lens as lm
from camsim.optics import poses as pose, spectra
from camsim.optics.thin_lens import ThinLensCamera
from camsim.renderer import render, scene

DISTANCE_M = 0.28  # grid plane = focus plane


def _strip_grid_scene(mi):
    """Five vertical and four horizontal 1.5 mm wide emitter strips on the plane z = 0 (horizontal ones 1 mm in
    front, so the crossings do not overlap in depth)."""
    strip = {"type": "emitter", "illuminant": "D65", "luminance_cd_m2": 100.0, "rotation_deg": (0.0, 0.0, 0.0)}
    targets = [{**strip, "size_m": (0.0015, 0.26), "position_m": (x, 0.0, 0.0)}
               for x in np.linspace(-0.12, 0.12, 5)]
    targets += [{**strip, "size_m": (0.34, 0.0015), "position_m": (0.0, y, -0.001)}
                for y in np.linspace(-0.09, 0.09, 4)]
    return scene.build(mi, {"illumination": {"illuminant": "D65", "illuminance_lux": 0.0, "direction": (0, 0, 1)},
                            "targets": targets}, spectra.wavelength_grid())


def test_rendered_distorted_grid_is_straight_after_undistortion(mi):
    dist = lm.preset_distortion("opencv_sample")
    lens = ThinLensCamera(0.004, 8.0, DISTANCE_M, (7.5e-6, 7.5e-6), (640, 480), distortion=dist)
    R, t = pose.look_at((0.0, 0.0, -DISTANCE_M), (0.0, 0.0, 0.0))
    wl = spectra.wavelength_grid()
    img = render.render(mi, _strip_grid_scene(mi), render.make_sensor(mi, lens, R, t, [(wl, np.ones_like(wl))],
                                                                        spp=64), seed=3)[..., 0]
    img16 = np.clip(img / np.percentile(img, 99.9) * 60000, 0, 65535).astype(np.uint16)

    model = CameraModel(image_size=(640, 480), K=lens.K, dist=np.array(dist))
    lut = mapping.undistort_map(model)
    inner = lut.valid & (np.abs(np.mgrid[0:480, 0:640][0] - 239.5) < 200)  # 20 px clear of the rim
    before = lines.straightness(img16, sigma_px=1.5, polarity="bright")
    after = lines.straightness(lut.apply(img16, "bicubic"), sigma_px=1.5, polarity="bright", mask=inner)

    assert len(after.lines) == 9, [len(line.points) for line in after.lines]
    assert before.max_deviation_px > 3.0  # the lens bends the strips by pixels ...
    assert after.max_deviation_px < 0.1, after.max_deviation_px  # ... the true model straightens them
