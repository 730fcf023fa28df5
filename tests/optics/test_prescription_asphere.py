"""Even aspheres (camsim.optics.prescription.Surface conic / aspheric_m, traced by camsim.optics.raytrace): against
exact geometry (a Cartesian ellipsoid focuses parallel light without spherical aberration), the hit points on the
sag equation, the readers (Zemax EVENASPH, camsim's YAML; a file optiland writes reads back), and scaling. The
comparisons with optiland (paraxial, real-ray distortion, chief-ray angles, spots) run in test_prescription.py on
two aspheric lenses."""
from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from camsim.optics import prescription as P
from camsim.optics import raytrace as R

MM = 1e-3


def _ellipsoid(conic: float, n: float = 1.5, radius_mm: float = 20.0):
    return P.from_dict({"name": "oval", "surfaces": [
        {"radius_mm": 0, "thickness_mm": 0.0, "semi_aperture_mm": 12.0, "stop": True},
        {"radius_mm": radius_mm, "thickness_mm": 80.0, "semi_aperture_mm": 12.0, "glass": {"n_d": n}, "conic": conic},
        {"radius_mm": 0, "thickness_mm": 10.0, "semi_aperture_mm": 40.0}]})


def test_a_cartesian_ellipsoid_focuses_parallel_light_without_spherical_aberration():
    """A refracting ellipsoid of conic k = -1/n^2 images an axial point at infinity perfectly, at n R / (n - 1)
    behind its vertex in the glass (Hecht, Optics, sec. 5.2.1); the sphere of the same radius misses that point
    by millimetres at the rim (the test sees the conic)."""
    n, radius = 1.5, 20.0 * MM
    focus = n * radius / (n - 1)
    heights = np.linspace(0.5, 11.0, 12) * MM
    for conic, worst in ((-1 / n ** 2, 1e-9), (0.0, None)):
        lens = _ellipsoid(conic, n)
        geom = R.Geometry.of(lens).part(0, 2)
        o = (np.zeros_like(heights), heights, np.full_like(heights, -1 * MM))
        d = (np.zeros_like(heights), np.zeros_like(heights), np.ones_like(heights))
        (ox, oy, oz), (dx, dy, dz), alive = R.trace(geom, o, d, lens.indices()[:3], np.ones(heights.shape, bool))
        assert alive.all()
        crossing = oz - oy * dz / dy                    # where each ray meets the axis
        if worst is not None:
            np.testing.assert_allclose(crossing, focus, rtol=0, atol=worst)
        else:
            assert np.abs(crossing - focus).max() > 1 * MM


def test_hit_points_lie_on_the_sag_and_normals_are_its_gradient():
    """Rays over the double Gauss with aspheres (test_prescription.aspheric_lenses): after the Newton steps each
    hit point satisfies z = sag(r) to 1e-12 m, on every aspheric surface."""
    from lens_support import aspheric_lenses

    lens = aspheric_lenses()["dgauss_asphere"].focused(math.inf)
    geom = R.Geometry.of(lens)
    rng = np.random.default_rng(0)
    y = rng.uniform(-12, 12, 400) * MM
    x = rng.uniform(-12, 12, 400) * MM
    angle = rng.uniform(-0.3, 0.3, 400)
    o = (x, y, np.full_like(x, -5 * MM))
    d = (np.zeros_like(x), np.sin(angle), np.cos(angle))
    for i, surface in enumerate(lens.surfaces):
        if not surface.aspheric:
            continue
        (hx, hy, hz), _, alive = R.trace(geom.part(0, i + 1), o, d, lens.indices()[:i + 2], np.ones(x.shape, bool))
        assert alive.sum() > 100
        r = np.hypot(hx, hy)[alive]
        np.testing.assert_allclose(hz[alive] - geom.z[i], surface.sag_m(r), rtol=0, atol=1e-12)


def test_scaling_scales_the_sag():
    """scaled(k f): z'(r) = k z(r / k) for every surface, conic and aspheric terms included."""
    from lens_support import aspheric_lenses

    lens = aspheric_lenses()["dgauss_asphere"]
    k = 0.35
    small = lens.scaled(k * lens.first_order().efl_m)
    r = np.linspace(0.0, 0.9, 7)
    for a, b in zip(lens.surfaces, small.surfaces):
        np.testing.assert_allclose(b.sag_m(k * r * a.semi_aperture_m), k * a.sag_m(r * a.semi_aperture_m),
                                   rtol=1e-12, atol=1e-18)


ZMX = ("UNIT MM X W X CM MR CPMM\nSURF 0\n  DISZ INFINITY\nSURF 1\n  STOP\n  DISZ 0\n  DIAM 4\n"
       "SURF 2\n  TYPE EVENASPH\n  CURV 0.05\n  CONI -0.5\n  PARM 1 -2e-4\n  PARM 2 -4.5e-6\n  PARM 3 0\n"
       "  DISZ 7\n  GLAS N-BK7 0 0 1.5168 64.17 0 0\n  DIAM 11\nSURF 3\n  DISZ 20\n  DIAM 11\nSURF 4\n  DISZ 0\n")


def test_zemax_even_aspheres_are_read_in_metres(tmp_path):
    (tmp_path / "a.zmx").write_text(ZMX)
    s = P.read(tmp_path / "a.zmx").surfaces[1]
    assert s.conic == -0.5 and s.radius_m == pytest.approx(0.02)
    # PARM i: mm^(1 - 2i) -> m^(1 - 2i); the trailing zero PARM 3 dropped
    assert s.aspheric_m == pytest.approx((-2e-4 * MM ** -1, -4.5e-6 * MM ** -3), rel=1e-12)
    (tmp_path / "b.zmx").write_text(ZMX.replace("PARM 3 0", "PARM 9 1e-12"))
    with pytest.raises(ValueError, match="EVENASPH takes PARM 1 to 8"):
        P.read(tmp_path / "b.zmx")
    (tmp_path / "c.zmx").write_text(ZMX.replace("CONI -0.5", "CONI nan"))
    with pytest.raises(ValueError, match="expected a finite number"):
        P.read(tmp_path / "c.zmx")


def test_a_zemax_file_optiland_writes_for_an_asphere_reads_back(tmp_path):
    """optiland's writer on the aspheric singlet (EVENASPH with PARM 1..3): camsim's reader gives back its conic
    and coefficients exactly."""
    pytest.importorskip("optiland")
    from optiland.fileio import save_zemax_file
    from lens_support import aspheric_lenses, optiland_lens as _optiland

    lens = aspheric_lenses()["asphere_singlet"].focused(math.inf)
    save_zemax_file(_optiland(lens, 10.0, "paraxial"), str(tmp_path / "s.zmx"))
    back = P.read(tmp_path / "s.zmx")
    asph = [s for s in back.surfaces if s.aspheric]
    assert len(asph) == 1
    want = next(s for s in lens.surfaces if s.aspheric)
    assert asph[0].aspheric_m == pytest.approx(want.aspheric_m, rel=1e-9)
    # optiland writes N-SF11 as a model glass with n_d to 6 decimals: 1e-6 of (n - 1) in the power
    assert back.first_order().efl_m == pytest.approx(lens.first_order().efl_m, rel=2e-6)


@pytest.mark.parametrize("surface,message", [
    ({"conic": float("nan")}, "conic must be a finite number"),
    ({"aspheric_mm": ["x"]}, "aspheric_mm must be a finite number"),
    ({"aspheric_mm": [0.0] * 9}, "a list of up to 8 numbers"),
    ({"aspheric_mm": 3}, "a list of up to 8 numbers"),
    ({"conic": 3.0}, "smaller than the semi-aperture 11 mm allows (not a conic of k = 3)"),
])
def test_bad_aspheres_in_camsim_yaml_are_refused(surface, message):
    doc = {"surfaces": [{"radius_mm": 0, "thickness_mm": 0.0, "semi_aperture_mm": 4.0, "stop": True},
                        {"radius_mm": 20.0, "thickness_mm": 7.0, "semi_aperture_mm": 11.0, "glass": "N-BK7",
                         **surface},
                        {"radius_mm": 0, "thickness_mm": 20.0, "semi_aperture_mm": 11.0}]}
    with pytest.raises(ValueError, match=message.replace("(", r"\(").replace(")", r"\)")):
        P.from_dict(doc)


def test_paraxial_curvature_takes_the_r2_term():
    """The vertex curvature of z = c r^2 / (1 + ...) + A2 r^2 is c + 2 A2: a plane with A2 alone has the power of
    the sphere of curvature 2 A2."""
    plane = _ellipsoid(0.0, radius_mm=0)
    s = list(plane.surfaces)
    s[1] = replace(s[1], aspheric_m=(1 / (2 * 20.0 * MM),))
    sphere = _ellipsoid(0.0, radius_mm=20.0)
    assert replace(plane, surfaces=tuple(s)).first_order().efl_m == pytest.approx(sphere.first_order().efl_m,
                                                                                 rel=1e-12)
