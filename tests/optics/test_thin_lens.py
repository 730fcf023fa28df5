"""Thin-lens formulas against hand-computed values (DESIGN.md conventions)."""
import math

import numpy as np
import pytest

from camsim.optics.thin_lens import ThinLensCamera

LENS = ThinLensCamera(focal_length_m=0.008, f_number=4.0, focus_distance_m=0.6, pixel_pitch_m=(3.75e-6, 3.75e-6),
                      resolution=(1280, 960))


def test_image_distance_and_focal_length_in_pixels():
    d1 = 0.008 * 0.6 / (0.6 - 0.008)  # 1/f = 1/s + 1/d1
    assert LENS.image_distance_m == pytest.approx(d1, rel=1e-15)
    assert 1 / LENS.image_distance_m + 1 / 0.6 == pytest.approx(1 / 0.008, rel=1e-12)
    K = LENS.K
    assert K[0, 0] == pytest.approx(d1 / 3.75e-6) and K[1, 1] == pytest.approx(d1 / 3.75e-6)
    assert (K[0, 2], K[1, 2]) == (639.5, 479.5)  # OpenCV: (0, 0) is the centre of the first pixel


def test_principal_point_offset_and_non_square_pixels():
    lens = ThinLensCamera(0.008, 4.0, 0.6, (3.75e-6, 4.5e-6), (1280, 960), principal_point_offset_px=(12.0, -7.5))
    K = lens.K
    assert K[0, 2] == 651.5 and K[1, 2] == 472.0
    assert K[0, 0] / K[1, 1] == pytest.approx(4.5 / 3.75)


def test_field_of_view_breathes_with_focus():
    fov = LENS.fov_deg()
    d1 = LENS.image_distance_m
    assert fov["horizontal"] == pytest.approx(math.degrees(2 * math.atan(1280 * 3.75e-6 / (2 * d1))))
    assert fov["vertical"] == pytest.approx(math.degrees(2 * math.atan(960 * 3.75e-6 / (2 * d1))))
    far = ThinLensCamera(0.008, 4.0, 1e6, (3.75e-6, 3.75e-6), (1280, 960))
    assert far.fov_deg()["horizontal"] > fov["horizontal"]  # focusing closer narrows the view


def test_blur_circle_and_depth_of_field():
    a = 0.008 / 4.0
    d1 = LENS.image_distance_m
    assert LENS.blur_diameter_m(1.2) == pytest.approx(a * d1 * abs(1 / 1.2 - 1 / 0.6))
    assert LENS.blur_diameter_m(0.6) == 0.0
    c = 7.5e-6
    dof = LENS.depth_of_field(c)
    H = 0.008 ** 2 / (4.0 * c) + 0.008
    assert dof["hyperfocal_m"] == pytest.approx(H)
    # At the DoF limits the blur circle equals c (exact for these thin-lens formulas).
    assert LENS.blur_diameter_m(dof["near_m"]) == pytest.approx(c, rel=1e-9)
    assert LENS.blur_diameter_m(dof["far_m"]) == pytest.approx(c, rel=1e-9)
    beyond = ThinLensCamera(0.008, 4.0, 2 * H, (3.75e-6, 3.75e-6), (1280, 960)).depth_of_field(c)
    assert math.isinf(beyond["far_m"])


def test_pinhole_has_no_blur():
    pin = ThinLensCamera(0.008, 4.0, 0.6, (3.75e-6, 3.75e-6), (1280, 960), pinhole=True)
    assert pin.aperture_radius_m == 0.0 and np.all(pin.blur_diameter_m([0.3, 3.0]) == 0)
    assert np.allclose(pin.K, LENS.K)
