"""Real-lens prescriptions: the file formats, first-order optics against the thick-lens formulas, the exact tracer
against Snell's law, focusing, stopping down, and every shipped prescription against optiland (an independent
optical design program): paraxial data, real-ray distortion, chief-ray angles and spot sizes."""
from __future__ import annotations

import json
import math
from dataclasses import replace

import numpy as np
import pytest

from camsim import lens_report, lenses
from camsim.optics import prescription as P
from camsim.optics import raytrace as R
from lens_support import WL_UM, aspheric_lenses, optiland_lens as _optiland

MM = 1e-3


def _singlet(n=1.5168, r1=50.0, r2=-80.0, t=6.0, semi=8.0):
    """A biconvex singlet with the stop at its front vertex (mm)."""
    glass, semi = P.Glass("test", n), semi * MM
    return P.Prescription((P.Surface(math.inf, 0.0, semi, stop=True),
                           P.Surface(r1 * MM, t * MM, semi, glass),
                           P.Surface(r2 * MM, 0.0, semi)), name="singlet")


def test_thick_lens_first_order_against_the_lensmaker_formula():
    n, r1, r2, t = 1.5168, 50.0, -80.0, 6.0
    fo = _singlet(n, r1, r2, t).first_order()
    # Hecht, Optics, eq. 6.2-6.3: 1/f = (n - 1) [1/R1 - 1/R2 + (n - 1) t / (n R1 R2)]; h2 = -f (n - 1) t / (n R1)
    f = 1.0 / ((n - 1) * (1 / r1 - 1 / r2 + (n - 1) * t / (n * r1 * r2)))
    h1, h2 = -f * (n - 1) * t / (n * r2), -f * (n - 1) * t / (n * r1)
    assert fo.efl_m / MM == pytest.approx(f, rel=1e-12)
    assert fo.bfl_m / MM == pytest.approx(f + h2, rel=1e-12)
    assert fo.ffl_m / MM == pytest.approx(-(f - h1), rel=1e-12)
    # the stop at the first vertex is its own entrance pupil
    assert fo.entrance_pupil_m == pytest.approx(0.0, abs=1e-15)
    assert fo.entrance_pupil_diameter_m == pytest.approx(16 * MM, rel=1e-12)
    assert fo.f_number == pytest.approx(f / 16.0, rel=1e-12)


def test_focusing_puts_the_object_in_paraxial_focus_and_the_film_distance_follows_newton():
    lens = _singlet()
    fo = lens.first_order()
    for s in (0.5, 1.0, 3.0):
        t_b = lens.focused(s).back_distance_m
        s_o = s - lens.length_m - t_b
        # Newton's equation: x x' = -f^2 with x, x' from the focal points (both measured along the light)
        x = -(s_o + fo.ffl_m)   # front focal point to object, negative in front
        x_img = t_b - fo.bfl_m
        assert x * x_img == pytest.approx(-fo.efl_m ** 2, rel=1e-10)
    assert lens.focused(math.inf).back_distance_m == pytest.approx(fo.bfl_m, rel=1e-14)
    with pytest.raises(ValueError, match="camera.focus_distance_m: .* cannot focus at 0.1 m"):
        lens.focused(0.1)


def test_stopping_down_sets_the_f_number_and_refuses_a_faster_one():
    lens = lenses.read("dgauss_50mm")
    assert lens.stopped_to(5.6).first_order().f_number == pytest.approx(5.6, rel=1e-12)
    with pytest.raises(ValueError, match="camera.f_number: 1.4 is faster than the lens 'dgauss_50mm' wide open"):
        lens.stopped_to(1.4)


def test_working_f_number_against_the_magnification():
    # a thin-ish lens with the stop at its principal plane region: N_w = N (1 + |m|) for pupil magnification 1
    lens = _singlet(t=0.01, r1=100, r2=-100)
    for s in (0.6, 1.5):
        focused = lens.focused(s)
        t_b = focused.back_distance_m
        s_o = s - focused.length_m - t_b
        m = t_b / s_o
        fo = focused.first_order()
        assert focused.working_f_number(s) == pytest.approx(fo.f_number * (1 + m), rel=2e-3)


def test_a_plate_shifts_a_ray_as_snell_says():
    n, t = 1.7, 10 * MM
    plate = P.Prescription((P.Surface(math.inf, t, 5.0, P.Glass("g", n)), P.Surface(math.inf, 1.0, 5.0),
                            P.Surface(math.inf, 0.0, 5.0, stop=True)), name="plate")
    theta = np.radians([5.0, 20.0, 40.0])
    o = (np.zeros(3), np.zeros(3), np.full(3, -1e-3))
    d = (np.zeros(3), np.sin(theta), np.cos(theta))
    (_, y, z), (_, dy, dz), alive = R.trace(R.Geometry.of(plate), o, d, plate.indices(), np.ones(3, bool))
    theta_t = np.arcsin(np.sin(theta) / n)
    # after the plate the ray is parallel to the incident one and displaced by t sin(i - r) / cos r
    assert np.all(alive)
    assert np.allclose(dy, np.sin(theta), atol=1e-15)
    y_straight = (z + 1e-3) * np.tan(theta)
    shift = (y_straight - y) * np.cos(theta)
    assert np.allclose(shift, t * np.sin(theta - theta_t) / np.cos(theta_t), rtol=1e-12)


def test_total_internal_reflection_and_apertures_lose_rays():
    n = 1.5
    prism = P.Prescription((P.Surface(math.inf, 0.0, 1.0, stop=True), P.Surface(math.inf, 5 * MM, 1.0, P.Glass("g", n)),
                            P.Surface(math.inf, 0.0, 1.0)), name="block")
    # inside the glass, beyond the critical angle asin(1/n) = 41.8 deg: no ray leaves the rear face
    inside = np.radians([40.0, 43.0])
    o = (np.zeros(2), np.zeros(2), np.full(2, 1 * MM))
    d = (np.zeros(2), np.sin(inside), np.cos(inside))
    geom = R.Geometry.of(prism)
    rear = geom.part(2)
    _, _, alive = R.trace(rear, o, d, prism.indices()[2:], np.ones(2, bool))
    assert alive.tolist() == [True, False]
    lens = _singlet(semi=8.0)
    o = (np.zeros(2), np.array([7.9, 8.1]) * MM, np.full(2, -1 * MM))
    d = (np.zeros(2), np.zeros(2), np.ones(2))
    _, _, alive = R.trace(R.Geometry.of(lens), o, d, lens.indices(), np.ones(2, bool))
    assert alive.tolist() == [True, False]


def test_pbrt_and_iset_readers_agree(tmp_path):
    dat = tmp_path / "dgauss.dat"
    dat.write_text("# D-GAUSS F/2 22deg HFOV\n# US patent 2,673,491 Tronnier\n"
                   "29.475 3.76 1.67 25.2\n84.83 0.12 1 25.2\n19.275 4.025 1.67 23\n40.77 3.275 1.699 23\n"
                   "12.75 5.705 1 18\n0 4.5 0 17.1\n-14.495 1.18 1.603 17\n40.77 6.065 1.658 20\n"
                   "-20.385 0.19 1 20\n437.065 3.22 1.717 20\n-39.73 0 1 20\r\n")
    rows = [line.split() for line in dat.read_text().splitlines() if line and not line.startswith("#")]
    iset = {"name": "dgauss", "surfaces": [{"radius": float(r), "thickness": float(t), "ior": float(n),
                                            "semi_aperture": float(a) / 2} for r, t, n, a in rows]}
    js = tmp_path / "dgauss.json"
    js.write_text(json.dumps(iset))
    a, b = P.read(dat), P.read(js)
    assert a.surfaces == b.surfaces
    assert a.source == "D-GAUSS F/2 22deg HFOV US patent 2,673,491 Tronnier"
    assert a.stop_index == 5
    # the same numbers as the shipped lens (whose glasses add V_d)
    shipped = lenses.read("dgauss_50mm")
    assert [replace(s, glass=None) for s in a.surfaces] == [replace(s, glass=None) for s in shipped.surfaces]


def test_iset_index_per_wavelength_gives_the_cauchy_abbe_number(tmp_path):
    n_d, v_d = 1.62, 36.4
    lam = np.linspace(400, 700, 13)
    n = P.lens_math.refractive_index(lam, (n_d, v_d))   # a Cauchy glass: the fit must give back n_d, V_d
    doc = {"surfaces": [{"radius": 20.0, "thickness": 3.0, "ior": [lam.tolist(), n.tolist()], "semi_aperture": 5},
                        {"radius": -30.0, "thickness": 1.0, "ior": 1, "semi_aperture": 5},
                        {"radius": 0, "thickness": 0.0, "ior": 0, "semi_aperture": 4}]}
    path = tmp_path / "l.json"
    path.write_text(json.dumps(doc))
    glass = P.read(path).surfaces[0].glass
    assert glass.n_d == pytest.approx(n_d, rel=1e-12) and glass.v_d == pytest.approx(v_d, rel=1e-9)


@pytest.mark.parametrize("text, message", [
    ("1 2 3\n", "line 1: expected four numbers"),
    ("1 2 x 4\n", "not a lens prescription"),
    ("nan 1 1.5 10\n0 1 0 5\n-20 0 1 10\n", "finite number"),
    ("20 1 1.5 10\n-20 0 1 10\n", "exactly one aperture stop"),
    ("20 1 1.5 10\n0 1 0 5\n0 1 0 5\n-20 0 1 10\n", "exactly one aperture stop"),
    ("4 1 1.5 10\n0 1 0 5\n-20 0 1 10\n", "smaller than the semi-aperture"),
    ("20 1 0.5 10\n0 1 0 5\n-20 0 1 10\n", "index 0.5"),
    ("20 1 1.5 10\n0 1 1.5 5\n-20 0 1 10\n", "stop, which must be in air"),
    ("", "no surfaces"),
])
def test_bad_pbrt_files_are_refused_with_the_line(tmp_path, text, message):
    path = tmp_path / "bad.dat"
    path.write_text(text)
    with pytest.raises(ValueError, match=message):
        P.read(path)


def test_binary_and_huge_files_are_refused(tmp_path):
    (tmp_path / "b.dat").write_bytes(b"\x00\x01\x02" * 100)
    with pytest.raises(ValueError, match="binary file"):
        P.read(tmp_path / "b.dat")
    (tmp_path / "h.dat").write_text("1 " * (P.MAX_FILE_BYTES // 2 + 10))
    with pytest.raises(ValueError, match="larger than"):
        P.read(tmp_path / "h.dat")
    (tmp_path / "a.json").write_text(json.dumps({"surfaces": [{"radius": 10, "thickness": 1, "ior": 1.5,
                                                               "semi_aperture": 2, "conic_constant": -1}]}))
    with pytest.raises(ValueError, match="aspheric surfaces in ISET.s JSON are not read"):
        P.read(tmp_path / "a.json")


def test_camsim_yaml_names_catalogue_glasses_and_refuses_unknown_ones(tmp_path):
    good = tmp_path / "l.yaml"
    good.write_text("name: t\nsurfaces:\n  - {radius_mm: 30, thickness_mm: 4, semi_aperture_mm: 6, glass: N-BK7}\n"
                    "  - {radius_mm: -30, thickness_mm: 2, semi_aperture_mm: 6}\n"
                    "  - {radius_mm: 0, thickness_mm: 0, semi_aperture_mm: 4, stop: true}\n")
    lens = lenses.read(good)
    n_588 = lens.surfaces[0].glass.index(587.5618)
    assert float(n_588) == pytest.approx(1.5168, abs=2e-5)   # SCHOTT N-BK7 data sheet
    bad = tmp_path / "u.yaml"
    bad.write_text(good.read_text().replace("N-BK7", "unobtainium"))
    with pytest.raises(ValueError, match="glass: unknown glass 'unobtainium'"):
        lenses.read(bad)
    dup = tmp_path / "d.yaml"
    dup.write_text("name: a\nname: b\nsurfaces: []\n")
    with pytest.raises(ValueError, match="d.yaml"):
        lenses.read(dup)
    with pytest.raises(ValueError, match="neither a shipped lens"):
        lenses.read("no_such_lens")


def test_every_shipped_lens_cites_its_source_and_reaches_its_focal_length():
    names = lenses.shipped_names()
    assert set(names) >= {"dgauss_50mm", "wide_22mm", "fisheye_10mm", "telephoto_250mm"}
    for name in names:
        lens = lenses.read(name)
        assert "Modern Lens Design" in lens.source and "pbrt-v4-scenes" in lens.source
        nominal = float(name.rsplit("_", 1)[1].removesuffix("mm"))
        assert lens.first_order().efl_m / MM == pytest.approx(nominal, rel=0.01)
        assert lens.scaled(35 * MM).first_order().efl_m == pytest.approx(35 * MM, rel=1e-12)


# --- against optiland -------------------------------------------------------------------------------------------



def _f(x) -> float:
    import optiland.backend as be

    return float(np.ravel(be.to_numpy(x))[0])


@pytest.fixture(scope="module", params=["dgauss_50mm", "wide_22mm", "fisheye_10mm", "telephoto_250mm",
                                        "asphere_singlet", "dgauss_asphere"])
def shipped(request):
    lens = (aspheric_lenses()[request.param] if "asphere" in request.param else
            lenses.read(request.param)).focused(math.inf)
    top = math.degrees(lens_report.max_field_rad(lens)) * lens_report.EDGE
    # the singlet passes chief rays to 88 deg, where its rays graze the asphere's rim: test it over 20 deg
    return request.param, lens, min(top, 20.0) if request.param == "asphere_singlet" else top


def test_paraxial_data_against_optiland(shipped):
    name, lens, top = shipped
    op = _optiland(lens, top, "paraxial")
    p = op.paraxial
    z = np.ravel(__import__("optiland.backend", fromlist=["to_numpy"]).to_numpy(op.surfaces.positions))
    z_last, z_image = z[-2], z[-1]
    fo = lens.first_order()
    ours = {"efl": fo.efl_m, "bfl": fo.bfl_m, "ffl": fo.ffl_m, "enp": fo.entrance_pupil_m,
            "epd": fo.entrance_pupil_diameter_m, "exp": fo.exit_pupil_m, "xpd": fo.exit_pupil_diameter_m}
    theirs = {"efl": _f(p.f2()), "bfl": z_image + _f(p.F2()) - z_last, "ffl": _f(p.F1()), "enp": _f(p.EPL()),
              "epd": _f(p.EPD()), "exp": z_image + _f(p.XPL()) - z_last, "xpd": _f(p.XPD())}
    if any(s.aspheric_m and s.aspheric_m[0] for s in lens.surfaces):
        # optiland's paraxial trace takes the base radius and leaves out an r^2 aspheric term; a real ray near the
        # axis (1e-4 of the pupil: aberrations ~1e-8 relative) sees the vertex curvature c + 2 A2, as camsim's
        import optiland.backend as be

        op.trace_generic(Hx=be.array([0.0]), Hy=be.array([0.0]), Px=0.0, Py=1e-4, wavelength=WL_UM)
        y0 = 1e-4 * _f(p.EPD()) / 2
        y, m, n = (float(be.to_numpy(a[-2, :])[0]) for a in (op.surfaces.y, op.surfaces.M, op.surfaces.N))
        theirs = {"efl": -y0 / (m / n), "bfl": -y / (m / n)}
        assert abs(_f(p.f2()) - theirs["efl"]) > 1e-3 * theirs["efl"]   # the r^2 term matters here
        for key in theirs:
            assert ours[key] / MM == pytest.approx(theirs[key], rel=1e-6), (name, key)
        return
    for key in ours:   # the bar is 0.1 %; both are exact paraxial traces, so they agree to rounding
        assert ours[key] / MM == pytest.approx(theirs[key], rel=1e-9, abs=1e-9), (name, key)


def test_real_ray_distortion_and_chief_ray_angles_against_optiland(shipped):
    import optiland.backend as be

    name, lens, top = shipped
    op = _optiland(lens, top, "robust" if name.startswith("fisheye") else "iterative")
    fields = np.array([0.2, 0.5, 0.8, 1.0]) * top
    h = be.array(fields / top)
    op.trace_generic(Hx=be.zeros_like(h), Hy=h, Px=0.0, Py=0.0, wavelength=WL_UM)
    y_theirs = be.to_numpy(op.surfaces.y[-1, :]) * MM
    cra_theirs = np.degrees(np.arctan2(be.to_numpy(op.surfaces.M[-1, :]), be.to_numpy(op.surfaces.N[-1, :])))
    # optiland's chief ray crosses the real stop's centre (iterative / robust aiming), as camsim's
    assert np.all(np.abs(be.to_numpy(op.surfaces.y[op.surfaces.stop_index, :])) < 1e-6)
    dist_theirs = 100 * (y_theirs - lens.first_order().efl_m * np.tan(np.radians(fields))) / \
        (lens.first_order().efl_m * np.tan(np.radians(fields)))
    dist_ours = R.distortion_percent(lens, np.radians(fields))
    y_ours, cra_ours, _ = R.chief_ray_image(lens, np.radians(fields))
    assert np.max(np.abs(dist_ours - dist_theirs)) < 0.02, name       # the bar: 0.02 percentage points
    assert np.allclose(y_ours, y_theirs, rtol=1e-7, atol=1e-10)
    assert np.allclose(np.degrees(cra_ours), cra_theirs, atol=1e-6)


def test_spot_sizes_against_optiland_within_their_sampling_error(shipped):
    from optiland.analysis import SpotDiagram

    name, lens, top = shipped
    op = _optiland(lens, top, "paraxial")
    # rays of one direction over a plane across the axis (paraxial aiming), overfilled so that the lens's own clear
    # apertures cut the beam: the same rays, uniform over the beam's cross-section, that camsim's bundle traces
    op.set_aperture(aperture_type="EPD", value=2.5 * lens.first_order().entrance_pupil_diameter_m / MM)
    fractions = (0.0, 0.3, 0.6)
    rms = {}
    for rings in (64, 128):
        sd = SpotDiagram(op, fields=[(0.0, f) for f in fractions], wavelengths=[WL_UM], num_rings=rings,
                         distribution="hexapolar", reference="centroid")
        rms[rings] = np.array([_f(r[0]) for r in sd.rms_spot_radius()]) * MM
    ours = {n: np.array([R.spot_rms(lens, math.radians(f * top), n=n) for f in fractions]) for n in (64, 128)}
    # each estimate's discretisation error: its change when the sampling doubles (Richardson); the two agree within
    # three times the sum, and within 10 % where the samplings themselves agree
    error = np.abs(rms[128] - rms[64]) + np.abs(ours[128] - ours[64])
    assert np.all(np.abs(ours[128] - rms[128]) <= 3 * error + 0.005 * rms[128]), (name, ours[128], rms[128], error)


def test_relative_illumination_of_an_unvignetted_distortion_free_lens_is_cos4():
    # a thin singlet (t -> 0) with the stop in contact, at small aperture: y = f tan(theta) to first order, no
    # vignetting, the pupil's projected area cos(theta): E/E0 = cos(theta) sin(theta) / (tan(theta) sec^2) = cos^4
    lens = _singlet(t=1e-3, r1=400.0, r2=-400.0, semi=40.0)
    stop = replace(lens.surfaces[0], semi_aperture_m=0.5 * MM)
    lens = replace(lens, surfaces=(stop,) + lens.surfaces[1:]).focused(math.inf)
    theta = np.radians([5.0, 10.0, 15.0])
    ri = R.relative_illumination(lens, theta, n=160)
    dist = R.distortion_percent(lens, theta) / 100
    # the lens's own small distortion D changes the image area: E ~ cos^4 / ((1 + D) (1 + D + tan d D/d tan))
    assert np.allclose(ri, np.cos(theta) ** 4, rtol=0.01 + 3 * np.max(np.abs(dist)))


def test_lenses_that_form_no_image_or_trace_wrongly_are_refused():
    glass = P.Glass("g", 1.5)
    # a stop on the flat back of a plano-convex lens: the glass-to-air refraction happens at the stop's plane
    with pytest.raises(ValueError, match="aperture stop .* must be in air on both sides"):
        P.Prescription((P.Surface(50 * MM, 4 * MM, 5 * MM, glass), P.Surface(math.inf, 0.0, 4 * MM, stop=True)))
    diverging = P.Prescription((P.Surface(math.inf, 0.0, 4 * MM, stop=True), P.Surface(-50 * MM, 3 * MM, 5 * MM, glass),
                                P.Surface(50 * MM, 0.0, 5 * MM)), name="neg")
    with pytest.raises(ValueError, match="diverges"):
        diverging.focused(math.inf)
    afocal = P.Prescription((P.Surface(math.inf, 0.0, 4 * MM, stop=True), P.Surface(math.inf, 3 * MM, 5 * MM, glass),
                             P.Surface(math.inf, 0.0, 5 * MM)), name="plate")
    with pytest.raises(ValueError, match="afocal"):
        afocal.focused(math.inf)
    with pytest.raises(ValueError, match="Abbe number V_d 0.5 below 10"):
        P.Prescription((P.Surface(math.inf, 0.0, 4 * MM, stop=True), P.Surface(50 * MM, 3 * MM, 5 * MM,
                                                                              P.Glass("g", 1.6, 0.5)),
                        P.Surface(-50 * MM, 0.0, 5 * MM)))


def test_a_catalogue_glass_from_opticalglass_gives_its_index_per_wavelength():
    pytest.importorskip("opticalglass")
    glass = P.glass_by_name("N-SK16")
    n = glass.index(np.array([486.1327, 587.5618, 656.2725]))
    assert n.shape == (3,) and n[1] == pytest.approx(1.62041, abs=5e-5)   # SCHOTT N-SK16: n_d 1.62041, V_d 60.32
    assert (n[1] - 1) / (n[0] - n[2]) == pytest.approx(60.32, abs=0.05)


@pytest.mark.parametrize("focus", [math.inf, 0.6])
def test_a_small_stop_gives_the_paraxial_irradiance(focus):
    """At f/1000 the cone onto the film is paraxial: E / L on the axis = pi sin^2 u' = pi / (4 N_w^2), N_w the
    working f-number (the f-number at infinity, N (1 + m) focused closer): the exit-pupil boxes shrink to the
    beam (none empty) and the integral over them gives it."""
    lens = lenses.read("wide_22mm").scaled(8 * MM).stopped_to(1000.0).focused(focus)
    n_w = lens.working_f_number(focus)
    e = R.film_irradiance_per_radiance(lens, [0.0])[0]
    assert e == pytest.approx(math.pi / (4 * n_w ** 2), rel=2e-3)
    boxes = R.exit_pupil_bounds(lens, 3 * MM, bins=8)
    assert np.all((boxes[:, 2] - boxes[:, 0]) * (boxes[:, 3] - boxes[:, 1]) > 0)


def test_a_zemax_file_written_by_optiland_reads_back_as_the_lens(tmp_path):
    """optiland writes the shipped double Gauss as a .zmx (model glasses: n_d and its own V_d); camsim's reader
    gives back every radius, thickness, clear aperture, the stop and n_d exactly, V_d as optiland wrote it."""
    from optiland.fileio import save_zemax_file

    lens = lenses.read("dgauss_50mm").focused(math.inf)
    save_zemax_file(_optiland(lens, 20.0, "paraxial"), str(tmp_path / "dgauss.zmx"))
    back = P.read(tmp_path / "dgauss.zmx")
    assert len(back.surfaces) == len(lens.surfaces) and back.stop_index == lens.stop_index
    for a, b in zip(back.surfaces, lens.surfaces):
        assert a.radius_m == pytest.approx(b.radius_m, rel=1e-12) and a.stop == b.stop
        assert a.thickness_m == pytest.approx(b.thickness_m, rel=1e-12, abs=1e-15)
        assert a.semi_aperture_m == pytest.approx(b.semi_aperture_m, rel=1e-12)
        assert (a.glass is None) == (b.glass is None)
        if a.glass is not None:
            assert a.glass.n_d == pytest.approx(b.glass.n_d, rel=1e-12)
            assert a.glass.v_d == pytest.approx(b.glass.v_d, rel=0.01)   # optiland's buchdahl fit of V_d
    assert back.first_order().efl_m == pytest.approx(lens.first_order().efl_m, rel=1e-12)


def test_zemax_catalogue_glasses_and_unsupported_surfaces(tmp_path):
    text = ("UNIT MM X W X CM MR CPMM\nSURF 0\n  DISZ INFINITY\nSURF 1\n  STOP\n  DISZ 0\n  DIAM 4\n"
            "SURF 2\n  TYPE STANDARD\n  CURV 0.02\n  DISZ 5\n  GLAS N-BK7 0 0 1.5168 64.17 0 0\n  DIAM 6\n"
            "SURF 3\n  CURV -0.02\n  DISZ 40\n  DIAM 6\nSURF 4\n  DISZ 0\n")
    (tmp_path / "s.zmx").write_text(text)
    lens = P.read(tmp_path / "s.zmx")
    assert lens.surfaces[1].glass.catalogue == "camsim" and lens.surfaces[1].radius_m == pytest.approx(0.05)
    (tmp_path / "a.zmx").write_text(text.replace("  CURV 0.02\n", "  CURV 0.02\n  CONI -1\n"))
    assert P.read(tmp_path / "a.zmx").surfaces[1].conic == -1.0      # a paraboloid (test_prescription_asphere.py)
    (tmp_path / "e.zmx").write_text(text.replace("SURF 2\n  TYPE STANDARD", "SURF 2\n  TYPE TOROIDAL"))
    with pytest.raises(ValueError, match="surface type 'TOROIDAL' is not supported"):
        P.read(tmp_path / "e.zmx")
    (tmp_path / "m.zmx").write_text(text.replace("GLAS N-BK7", "GLAS MIRROR"))
    with pytest.raises(ValueError, match="mirrors are not supported"):
        P.read(tmp_path / "m.zmx")
