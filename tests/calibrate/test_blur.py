"""Blur circle measured on renders against the thin lens c = A d_1 |1/z - 1/s|, the estimators against their
analytic answers, and the depth-of-field limits (near, far, hyperfocal) verified on renders."""
from __future__ import annotations

import numpy as np
import pytest

from camsim.calibrate import blur
from camsim.optics import poses as pose, spectra
from camsim.optics.thin_lens import ThinLensCamera
from camsim.renderer import render, scene

PITCH_M = 3.75e-6
FOCUS_M = 0.6
SLANT_DEG = 5.0


def _supersampled(shape, value_of_offsets, ss=16):
    """Pixel-integrated image: the mean of ``value_of_offsets(x, y)`` over an ss x ss grid in each pixel."""
    y, x = np.mgrid[0:shape[0], 0:shape[1]].astype(float)
    offsets = (np.arange(ss) + 0.5) / ss - 0.5
    return np.mean([value_of_offsets(x + du, y + dv) for du in offsets for dv in offsets], axis=0)


@pytest.mark.parametrize("diameter_px", [0.5, 2.0, 3.0, 8.0, 20.0])
def test_edge_disc_fit_recovers_the_disc_diameter_on_a_synthetic_edge(diameter_px):
    t = np.tan(np.radians(SLANT_DEG))
    img = _supersampled((60, 80), lambda x, y: blur.disc_esf((x - 40.3 - t * y) * np.cos(np.arctan(t)),
                                                             0.5 * diameter_px))
    measured = blur.blur_diameter(0.05 + 0.8 * img).diameter_px
    assert measured == pytest.approx(diameter_px, rel=1e-2)


@pytest.mark.parametrize("diameter_px", [3.0, 10.0])
def test_second_moment_of_a_pixelated_disc_gives_its_diameter(diameter_px):
    img = _supersampled((64, 64), lambda x, y: ((x - 31.7) ** 2 + (y - 32.2) ** 2 <= (0.5 * diameter_px) ** 2)
                        .astype(float))
    assert blur.blur_diameter(img, "second_moment").diameter_px == pytest.approx(diameter_px, rel=1e-2)


def test_disc_esf_integral_is_the_antiderivative():
    x = np.linspace(-3, 3, 6001)
    g = blur.disc_esf_integral(x, 1.3)
    numeric = np.concatenate([[0.0], np.cumsum(0.5 * (blur.disc_esf(x[1:], 1.3) + blur.disc_esf(x[:-1], 1.3))
                                               * np.diff(x))])
    assert np.max(np.abs(g - numeric)) < 1e-6
    assert g[-1] == pytest.approx(3.0)


def test_unknown_blur_method_names_the_allowed_ones():
    with pytest.raises(ValueError, match="edge_disc, second_moment"):
        blur.blur_diameter(np.zeros((16, 16)), "fwhm")


@pytest.fixture(scope="module")
def edge_scene(mi):
    """A large slanted edge through the world origin, lit from the camera side; the camera moves instead of the
    target, so one compiled kernel serves every distance."""
    wl = spectra.wavelength_grid()
    target = {"type": "edge", "size_m": (2.0, 2.0), "dark_reflectance": 0.05, "bright_reflectance": 0.8,
              "edge_angle_deg": SLANT_DEG, "position_m": (0.0, 0.0, 0.0), "rotation_deg": (0.0, 0.0, 0.0)}
    return scene.build(mi, {"illumination": {"illuminant": "D65", "illuminance_lux": 500.0,
                                             "direction": (0.0, 0.0, 1.0)}, "targets": [target]}, wl)


def render_edge(mi, edge_scene, lens, distance_m, spp=256, seed=1):
    """Render the edge at ``distance_m`` from the lens; returns the radiance image [H, W] (one flat band)."""
    wl = spectra.wavelength_grid()
    R, t = pose.look_at((0.0, 0.0, -distance_m), (0.0, 0.0, 0.0))
    cam = render.make_sensor(mi, lens, R, t, [(wl, np.ones_like(wl))], spp=spp)
    return render.render(mi, edge_scene, cam, seed=seed)[..., 0]


F_NUMBERS = (1.4, 2.0, 2.8, 4.0, 5.6, 8.0, 11.0, 16.0)
DISTANCE_RATIOS = (0.5, 0.7, 1.5, 2.0, 4.0)


def test_measured_blur_matches_thin_lens_over_f_numbers_and_distances(mi, edge_scene):
    rows = []
    for n in F_NUMBERS:
        lens = ThinLensCamera(0.008, n, FOCUS_M, (PITCH_M, PITCH_M), (96, 64))
        for ratio in DISTANCE_RATIOS:
            z = ratio * FOCUS_M
            predicted = float(lens.blur_diameter_m(z)) / PITCH_M
            if predicted <= 2.0:
                continue
            measured = blur.blur_diameter(render_edge(mi, edge_scene, lens, z)).diameter_px
            rows.append((n, ratio, predicted, measured, measured / predicted - 1))
    print("\n  N    z/s  predicted_px  measured_px  error")
    for n, ratio, p, m, e in rows:
        print(f"{n:5.1f} {ratio:5.2f} {p:12.3f} {m:12.3f} {100 * e:+6.2f}%")
    errors = np.array([r[-1] for r in rows])
    assert len(rows) >= 25
    assert np.max(np.abs(errors)) < 0.03


@pytest.mark.parametrize("n", [2.8, 5.6])
def test_edges_at_the_depth_of_field_limits_show_the_circle_of_confusion(mi, edge_scene, n):
    coc_m = 4 * PITCH_M
    lens = ThinLensCamera(0.008, n, FOCUS_M, (PITCH_M, PITCH_M), (96, 64))
    dof = lens.depth_of_field(coc_m)
    assert np.isfinite(dof["far_m"])
    for z in (dof["near_m"], dof["far_m"]):
        measured = blur.blur_diameter(render_edge(mi, edge_scene, lens, z)).diameter_px
        assert measured == pytest.approx(4.0, rel=0.03)
    # Focused at the hyperfocal distance, everything from H/2 to infinity is acceptably sharp.
    hyper = ThinLensCamera(0.008, n, dof["hyperfocal_m"], (PITCH_M, PITCH_M), (96, 64))
    assert hyper.depth_of_field(coc_m)["far_m"] == np.inf
    measured = blur.blur_diameter(render_edge(mi, edge_scene, hyper, 0.5 * dof["hyperfocal_m"])).diameter_px
    assert measured == pytest.approx(4.0, rel=0.03)
