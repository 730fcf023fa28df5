"""A user's Mitsuba scene (``scene:`` block) through camsim's camera, checked against Mitsuba itself and physics.

Every tolerance comes from the test's own Monte Carlo statistics: each image is rendered n = 4 times with
independent seeds, the per-pixel variance of their mean is the sample variance / n, and a block (or row, column,
image) mean has the standard error sqrt(sum of those) / pixels (four renders rather than two: path-tracing noise
is heavy-tailed, and 3 degrees of freedom per pixel keep the 4-sigma checks honest). Where neighbouring pixels'
noise may be correlated (a 3 x 3 block, a stratifying sampler) the error comes from the spread of the block mean
over 16 renders instead. Two-sided checks allow 4 sigma (4.5 for the 128 row and column profiles of test 1); the
fixed tolerances of the requirements (0.5 %, 1 %) are asserted as well.
"""
from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path

import numpy as np
import pytest
import yaml

from conftest import ROOT, refused, write_config

KM = 683.002          # lm/W, the CIE's K_m (user_scene.KM_LM_PER_W)
CORNELL_FOV_DEG = 39.3077
FLAT = (np.array([360.0, 830.0]), np.array([1.0, 1.0]))            # band value = integral of L over 360-830 nm


def _mean_and_var(renders):
    """(mean image, per-pixel variance of that mean) from n independent renders [H, W(, C)]."""
    x = np.asarray(renders, np.float64)
    return x.mean(axis=0), x.var(axis=0, ddof=1) / len(x)


def _z(diff_sum, var_sum):
    """diff / sigma where sigma > 0; 0 where both images are exactly equal there (e.g. black in both)."""
    diff_sum, var_sum = np.asarray(diff_sum, float), np.asarray(var_sum, float)
    out = np.zeros_like(diff_sum)
    ok = var_sum > 0
    out[ok] = diff_sum[ok] / np.sqrt(var_sum[ok])
    assert np.all(diff_sum[~ok] == 0), "a difference where neither image has any noise"
    return out


def _blocks(x, size):
    h, w = x.shape
    return x.reshape(h // size, size, w // size, size).sum(axis=(1, 3))


def _cornell(mi, kind="path", max_depth=6):
    from camsim.renderer import scene as scene_builder
    from camsim.renderer import user_scene

    user = user_scene.load(mi, None, "cornell_box").scene
    return user, user_scene.composed(mi, user, {}, 1.0, scene_builder.integrator_spec(kind, max_depth))


def _cornell_lens(width):
    """A pinhole with the Cornell box sensor's 39.3077 deg field of view on a square ``width`` px image."""
    from camsim.optics.thin_lens import ThinLensCamera

    f, s = 0.01, 3.9
    d1 = f * s / (s - f)
    pitch = 2 * d1 * math.tan(math.radians(CORNELL_FOV_DEG / 2)) / width
    return ThinLensCamera(f, 4.0, s, (pitch, pitch), (width, width), pinhole=True)


SEEDS_A, SEEDS_B = (1, 2, 3, 4), (5, 6, 7, 8)


def _renders(mi, scene, sensor, seeds):
    from camsim.renderer import render

    return [render.render(mi, scene, sensor, seed=s).astype(np.float64) for s in seeds]


# 1. Geometry and radiometry against Mitsuba's own perspective sensor ----------------------------------------------

def test_cornell_box_matches_mitsuba_perspective(mi):
    from camsim.renderer import render, spectra, user_scene

    W, spp = 64, 256
    user, scene = _cornell(mi)
    R, t, focus = user_scene.sensor_pose(mi, user, 1.0)
    assert focus is None  # a perspective sensor sets no focus
    np.testing.assert_allclose(-R.T @ t, [0.0, 0.0, 3.9], atol=1e-6)
    np.testing.assert_allclose(R[2], [0.0, 0.0, -1.0], atol=1e-6)   # looks down -z
    np.testing.assert_allclose(R[1], [0.0, -1.0, 0.0], atol=1e-6)   # image down = world -y
    lens = _cornell_lens(W)
    assert lens.fov_deg()["horizontal"] == pytest.approx(CORNELL_FOV_DEG, abs=1e-9)
    assert lens.principal_point_px == ((W - 1) / 2, (W - 1) / 2)

    # Mitsuba's reference: the box's own sensor (its own pose, fov 39.3077 on the smaller axis), with a specfilm of
    # the same band, a box filter and the same sampler and spp.
    ref = dict(mi.cornell_box()["sensor"])
    ref["film"] = {"type": "specfilm", "width": W, "height": W, "rfilter": {"type": "box"},
                   "component_format": "float32", "band_000": spectra.to_mitsuba(*FLAT)}
    ref["sampler"] = {"type": render.sampler_for("auto", "path", spp, True), "sample_count": spp}
    ref = mi.load_dict(ref)
    B, vb = _mean_and_var(np.array(_renders(mi, scene, ref, SEEDS_B))[..., 0])

    def compare(lens_):
        cam = render.make_sensor(mi, lens_, R, t, [FLAT], spp, irradiance_weight=False, integrator="path",
                                 area_lights=True)
        A, va = _mean_and_var(np.array(_renders(mi, scene, cam, SEEDS_A))[..., 0])
        d, v = A - B, va + vb
        return (A, _z(_blocks(d, 16), _blocks(v, 16)), _z(d.sum(axis=0), v.sum(axis=0)),
                _z(d.sum(axis=1), v.sum(axis=1)), d.sum() / B.sum(), math.sqrt(v.sum()) / B.sum())

    _, z_blocks, z_cols, z_rows, rel, rel_sigma = compare(lens)
    print(f"\n[1] 16x16 blocks: max |z| {np.abs(z_blocks).max():.2f}; columns {np.abs(z_cols).max():.2f}, rows "
          f"{np.abs(z_rows).max():.2f}; whole image {100 * rel:+.3f} % (sigma {100 * rel_sigma:.3f} %)")
    assert np.abs(z_blocks).max() < 4.0, np.round(z_blocks, 2)
    assert np.abs(z_cols).max() < 4.5 and np.abs(z_rows).max() < 4.5
    assert abs(rel) < min(0.005, 4 * rel_sigma), (rel, rel_sigma)
    assert 4 * rel_sigma < 0.005  # the statistics resolve the 0.5 % requirement

    # The comparison sees a quarter-pixel error of the pixel convention (negative control).
    _, z_shift, z_cols_shift, _, _, _ = compare(dataclasses.replace(lens, principal_point_offset_px=(0.25, 0.0)))
    print(f"    principal point moved 0.25 px: max block |z| {np.abs(z_shift).max():.1f}, column "
          f"{np.abs(z_cols_shift).max():.1f}")
    assert np.abs(z_shift).max() > 8.0 and np.abs(z_cols_shift).max() > 8.0


# 2. White furnace ------------------------------------------------------------------------------------------------

def test_white_furnace_sphere(mi):
    from camsim.optics.poses import look_at
    from camsim.optics.thin_lens import ThinLensCamera
    from camsim.renderer import render
    from camsim.renderer import scene as scene_builder
    from camsim.renderer import user_scene

    L, W = 2.5, 16
    user = mi.load_dict({
        "type": "scene",
        "ball": {"type": "sphere", "radius": 0.5,
                 "bsdf": {"type": "diffuse", "reflectance": {"type": "uniform", "value": 1.0}}},
        "sky": {"type": "constant", "radiance": {"type": "uniform", "value": L}}})
    scene = user_scene.composed(mi, user, {}, 1.0, scene_builder.integrator_spec("path", 64))
    R, t = look_at([0.0, 0.0, -1.6], [0.0, 0.0, 0.0], (0.0, 1.0, 0.0))
    lens = ThinLensCamera(0.01, 4.0, 1.6, (0.01 / W, 0.01 / W), (W, W), pinhole=True)
    band = (FLAT[0], FLAT[1] / (FLAT[0][1] - FLAT[0][0]))  # mean radiance over 360-830 nm: L for a flat L
    cam = render.make_sensor(mi, lens, R, t, [band], 4096, irradiance_weight=False, integrator="path",
                             area_lights=True)
    A, v = _mean_and_var(np.array(_renders(mi, scene, cam, SEEDS_A))[..., 0])
    ball = v > 0  # the sky pixels are exactly L (no noise)
    assert ball.sum() > 0.3 * W * W and np.all(np.abs(A[~ball] - L) < 1e-5 * L)
    worst = np.abs(A / L - 1).max()
    mean_rel, mean_sigma = A[ball].mean() / L - 1, math.sqrt(v[ball].sum()) / ball.sum() / L
    print(f"\n[2] furnace: worst pixel {100 * worst:.3f} % off L (pixel sigma {100 * math.sqrt(v[ball].mean()) / L:.3f}"
          f" %); sphere mean {100 * mean_rel:+.4f} % (sigma {100 * mean_sigma:.4f} %)")
    assert worst < 0.01
    # The sphere's mean is L to float32 film accumulation and ray-offset precision (~1e-4) on top of its noise.
    assert abs(mean_rel) < 4 * mean_sigma + 2e-4


# 3. The lux meter ------------------------------------------------------------------------------------------------

def _rect_form_factor(a: float, b: float, h: float) -> float:
    """Point-to-parallel-rectangle form factor, the point below one corner of the a x b rectangle at height h."""
    A, B = a / h, b / h
    return (A / math.sqrt(1 + A * A) * math.atan(B / math.sqrt(1 + A * A))
            + B / math.sqrt(1 + B * B) * math.atan(A / math.sqrt(1 + B * B))) / (2 * math.pi)


def _plane_scene(mi, light: dict, rho: float):
    T = mi.ScalarTransform4f
    return mi.load_dict({
        "type": "scene",
        "plane": {"type": "rectangle", "to_world": T().scale([2.0, 2.0, 1.0]),
                  "bsdf": {"type": "diffuse", "reflectance": {"type": "uniform", "value": rho}}},
        "light": light})


def test_meter_against_plane_luminance(mi):
    from camsim.optics import spectra as spectra_math
    from camsim.optics.poses import look_at
    from camsim.optics.thin_lens import ThinLensCamera
    from camsim.renderer import render
    from camsim.renderer import scene as scene_builder
    from camsim.renderer import user_scene

    T = mi.ScalarTransform4f
    wl = spectra_math.wavelength_grid()
    vlam = KM * spectra_math.photopic_efficiency(wl)
    rho, Le, h, centre, half = 0.8, 3.0, 0.8, (0.3, 0.2), 1.2
    light = {"type": "rectangle",
             "to_world": T().translate([*centre, h]) @ T().rotate([1, 0, 0], 180) @ T().scale([half, half, 1.0]),
             "emitter": {"type": "area", "radiance": {"type": "uniform", "value": Le}},
             "bsdf": {"type": "diffuse", "reflectance": {"type": "uniform", "value": 0.0}}}  # no interreflection
    user = _plane_scene(mi, light, rho)
    integrator = scene_builder.integrator_spec("path", 6)

    # The meter: E_v at the origin, facing up, four independent seeds.
    readings = [user_scene.meter_lux(mi, user, {}, 1.0, [0, 0, 0], [0, 0, 1], integrator, wl, seed=s)
                for s in range(4)]
    E = float(np.mean(readings))
    # Analytic: E_v = pi L_v F, F the form factor of the light (four rectangles with a corner above the origin).
    Lv = Le * np.trapezoid(vlam, wl)
    F = sum(_rect_form_factor(abs(cx - sx * half), abs(cy - sy * half), h) for sx in (-1, 1) for sy in (-1, 1)
            for cx, cy in [centre])
    # The meter's estimator is pi L_v x Bernoulli(F) per sample (cosine-weighted rays): its own standard error.
    p = E / (math.pi * Lv)
    e_sigma = math.sqrt((1 - p) / (p * user_scene.METER_SPP * len(readings)))
    print(f"\n[3] meter {E:.1f} lux, analytic {math.pi * Lv * F:.1f} lux ({100 * (E / (math.pi * Lv * F) - 1):+.3f} "
          f"%, meter sigma {100 * e_sigma:.3f} %)")
    assert abs(E / (math.pi * Lv * F) - 1) < 4 * e_sigma

    # camsim's camera, film band K_m V(lambda), looking at the origin: luminance rho E / pi there.
    scene = user_scene.composed(mi, user, {}, 1.0, integrator)
    R, t = look_at([-0.6, -0.5, 0.7], [0.0, 0.0, 0.0], (0.0, 0.0, 1.0))
    W = 33  # odd: the principal point is the centre of the middle pixel
    lens = ThinLensCamera(0.01, 4.0, 1.0, (2e-5, 2e-5), (W, W), pinhole=True)
    cam = render.make_sensor(mi, lens, R, t, [(wl, vlam)], 256, irradiance_weight=False, integrator="path",
                             area_lights=True)
    c = W // 2
    block = (slice(c - 1, c + 2), slice(c - 1, c + 2))  # 3 x 3 px around the point: linear variation cancels
    # 16 renders: the block mean's standard error from its spread over renders (15 degrees of freedom, and any
    # correlation between neighbouring pixels' noise included).
    means = np.array([r[block].mean() for r in _renders(mi, scene, cam, range(1, 17))])
    lum, lum_sigma = means.mean(), means.std(ddof=1) / math.sqrt(len(means))
    rel = lum / (rho * E / math.pi) - 1
    sigma = math.hypot(lum_sigma / lum, e_sigma)
    print(f"    luminance {lum:.2f} cd/m^2 vs rho E / pi {rho * E / math.pi:.2f}: {100 * rel:+.3f} % (sigma "
          f"{100 * sigma:.3f} %)")
    assert abs(rel) < min(0.01, 4 * sigma)
    # And against the analytic rho L_v F (no meter noise in this one).
    exact = lum / (rho * Lv * F) - 1
    print(f"    luminance vs analytic rho L_v F: {100 * exact:+.3f} % (sigma {100 * lum_sigma / lum:.3f} %)")
    assert abs(exact) < 4 * lum_sigma / lum

    # A meter facing away from every light reads 0 (capture.meter_scale refuses it: test 6).
    assert user_scene.meter_lux(mi, user, {}, 1.0, [0, 0, -0.1], [0, 0, -1], integrator, wl) == 0.0


def test_meter_sees_a_point_light(mi):
    from camsim.optics import spectra as spectra_math
    from camsim.renderer import scene as scene_builder
    from camsim.renderer import user_scene

    wl = spectra_math.wavelength_grid()
    intensity, h = 10.0, 1.0
    user = _plane_scene(mi, {"type": "point", "position": [0.0, 0.0, h],
                             "intensity": {"type": "uniform", "value": intensity}}, 0.8)
    E = user_scene.meter_lux(mi, user, {}, 1.0, [0, 0, 0], [0, 0, 1], scene_builder.integrator_spec("direct"), wl)
    expected = KM * np.trapezoid(spectra_math.photopic_efficiency(wl), wl) * intensity / h ** 2  # I_v / h^2
    assert E == pytest.approx(expected, rel=1e-3)


# 4. Units --------------------------------------------------------------------------------------------------------

def _units_xml(k: float) -> str:
    """A floor, a ball and an area light in metres (k = 1) or scaled by k (k = 100: centimetres)."""
    scale = f'<scale value="{k:g}"/>' if k != 1 else ""
    return f"""<scene version="3.0.0">
  <sensor type="perspective"><float name="fov" value="40"/>
    <transform name="to_world"><lookat origin="0, {-2 * k:g}, {1.2 * k:g}" target="0, 0, {0.3 * k:g}" up="0, 0, 1"/>
    </transform>
  </sensor>
  <shape type="rectangle"><transform name="to_world">{scale}</transform>
    <bsdf type="diffuse"><spectrum name="reflectance" value="0.6"/></bsdf></shape>
  <shape type="sphere"><transform name="to_world"><scale value="0.3"/><translate value="0.2, 0, 0.3"/>{scale}
    </transform><bsdf type="diffuse"><spectrum name="reflectance" value="0.5"/></bsdf></shape>
  <shape type="rectangle">
    <transform name="to_world"><scale value="0.4"/><rotate x="1" angle="180"/><translate value="-0.3, 0.2, 1.5"/>
      {scale}</transform>
    <emitter type="area"><spectrum name="radiance" value="10"/></emitter>
    <bsdf type="diffuse"><spectrum name="reflectance" value="0"/></bsdf></shape>
</scene>
"""


def test_scene_in_centimetres_matches_metres(mi, tmp_path):
    from camsim.optics import spectra as spectra_math
    from camsim.optics.thin_lens import ThinLensCamera
    from camsim.renderer import render
    from camsim.renderer import scene as scene_builder
    from camsim.renderer import user_scene

    wl = spectra_math.wavelength_grid()
    band = (wl, KM * spectra_math.photopic_efficiency(wl))
    integrator = scene_builder.integrator_spec("path", 6)
    W, spp = 32, 64
    lens = ThinLensCamera(0.01, 4.0, 2.0, (2.5e-4, 2.5e-4), (W, W), pinhole=True)
    out = {}
    for name, k, unit_m, seeds in (("m", 1, 1.0, SEEDS_A), ("cm", 100, 0.01, SEEDS_B)):
        path = tmp_path / f"scene_{name}.xml"
        path.write_text(_units_xml(k))
        user = user_scene.load(mi, str(path), None).scene
        R, t, _ = user_scene.sensor_pose(mi, user, unit_m)
        scene = user_scene.composed(mi, user, {}, unit_m, integrator)
        cam = render.make_sensor(mi, lens, R, t, [band], spp, irradiance_weight=False, unit_m=unit_m,
                                 integrator="path", area_lights=True)
        out[name] = dict(
            extent=user_scene.extent_m(user, unit_m), R=R, t=t,
            images=_renders(mi, scene, cam, seeds),
            same_seed=render.render(mi, scene, cam, seed=11).astype(np.float64),
            meter=user_scene.meter_lux(mi, user, {}, unit_m, [0.5, -0.5, 0.0], [0, 0, 1], integrator, wl, seed=5))
    m, cm = out["m"], out["cm"]
    assert m["extent"] == pytest.approx(2.0, rel=1e-6) and cm["extent"] == pytest.approx(m["extent"], rel=1e-6)
    np.testing.assert_allclose(cm["R"], m["R"], atol=1e-6)
    np.testing.assert_allclose(cm["t"], m["t"], atol=1e-5)
    A, va = _mean_and_var(np.array(m["images"])[..., 0])
    B, vb = _mean_and_var(np.array(cm["images"])[..., 0])
    z = _z(_blocks(A - B, 8), _blocks(va + vb, 8))
    same = abs(cm["same_seed"].sum() / m["same_seed"].sum() - 1)
    print(f"\n[4] cm vs m, independent seeds: 8x8 blocks max |z| {np.abs(z).max():.2f}, image "
          f"{100 * ((A - B).sum() / B.sum()):+.3f} % (sigma {100 * math.sqrt((va + vb).sum()) / B.sum():.3f} %); "
          f"same seed: image {100 * same:.2e} %, meter {100 * abs(cm['meter'] / m['meter'] - 1):.2e} %")
    assert np.abs(z).max() < 4.0, np.round(z, 2)
    assert same < 1e-3
    assert cm["meter"] == pytest.approx(m["meter"], rel=1e-3) and m["meter"] > 0


# 5. Interreflection ----------------------------------------------------------------------------------------------

def test_cornell_colour_bleeding(mi):
    from camsim.renderer import render, user_scene

    W, spp = 64, 64
    lens = _cornell_lens(W)
    red = (np.array([599.0, 600.0, 700.0, 701.0]), np.array([0.0, 1.0, 1.0, 0.0]))
    green = (np.array([499.0, 500.0, 570.0, 571.0]), np.array([0.0, 1.0, 1.0, 0.0]))

    user, _ = _cornell(mi)
    R, t, _ = user_scene.sensor_pose(mi, user, 1.0)

    def pixels(x0, x1):  # pixel index ranges of the back wall (z = -1), x in [x0, x1], y in [0.35, 0.95]
        uv = [lens.K @ (R @ np.array([x, y, -1.0]) + t) for x in (x0, x1) for y in (0.35, 0.95)]
        u = sorted(p[0] / p[2] for p in uv)
        v = sorted(p[1] / p[2] for p in uv)
        return slice(math.ceil(v[0]), math.floor(v[-1]) + 1), slice(math.ceil(u[0]), math.floor(u[-1]) + 1)

    near_red, near_green = pixels(-0.95, -0.65), pixels(0.65, 0.95)  # red wall at x = -1, green at x = +1

    def red_over_green(renders, block):
        """R/G of a block's mean and its variance (delta method, with the R-G covariance)."""
        x = np.asarray([r[block].reshape(-1, 2) for r in renders])  # [n, pixels, 2]
        n, px = x.shape[:2]
        d = x - x.mean(axis=0)
        r, g = x[..., 0].mean(), x[..., 1].mean()
        cov = np.einsum("kpi,kpj->ij", d, d) / (n - 1) / n / px ** 2  # 2x2 covariance of the block means
        q = r / g
        return q, q * q * (cov[0, 0] / r ** 2 + cov[1, 1] / g ** 2 - 2 * cov[0, 1] / (r * g))

    result = {}
    for kind in ("path", "direct"):
        _, scene = _cornell(mi, kind)
        cam = render.make_sensor(mi, lens, R, t, [red, green], spp, irradiance_weight=False, integrator=kind,
                                 area_lights=True)
        renders = _renders(mi, scene, cam, SEEDS_A)
        (ql, vl), (qr, vr) = red_over_green(renders, near_red), red_over_green(renders, near_green)
        x = ql / qr
        result[kind] = (x, x * math.sqrt(vl / ql ** 2 + vr / qr ** 2))
    (xp, sp), (xd, sd) = result["path"], result["direct"]
    print(f"\n[5] (R/G near the red wall) / (R/G near the green wall): path {xp:.4f} +- {sp:.4f} "
          f"({(xp - 1) / sp:.0f} sigma), direct {xd:.5f} +- {sd:.5f} ({(xd - 1) / sd:+.2f} sigma)")
    assert xp > 1.1 and (xp - 1) > 8 * sp
    assert abs(xd - 1) < 4 * sd


# 6. Bad scenes through the command line --------------------------------------------------------------------------

BASE = {"name": "t", "scene": {"builtin": "cornell_box", "camera_from_scene": True},
        "camera": {"resolution": [32, 32], "pixel_pitch_um": 40}, "render": {"spp": 8},
        "calibration": {"enabled": False}, "output": {"dng": True}}
VIEWS = {"poses": [{"name": "v", "position_m": [0.0, 0.0, 3.9], "look_at_m": [0.0, 0.0, 0.0],
                    "up": [0.0, 1.0, 0.0]}]}
SYNTAX_ERROR = '<scene version="3.0.0">\n  <shape type="sphere">\n    <float name="radius" value="1"/>\n  </shape\n</scene>\n'
XML = {
    "syntax.xml": SYNTAX_ERROR,
    "teapot.xml": '<scene version="3.0.0">\n  <shape type="teapot_of_doom"/>\n</scene>\n',
    "dark.xml": '<scene version="3.0.0">\n  <shape type="sphere"/>\n</scene>\n',
    "nosensor.xml": '<scene version="3.0.0">\n  <shape type="sphere"/>\n  <emitter type="constant"/>\n</scene>\n',
    # 20 units across: 20 km at unit_m 1000
    "huge.xml": '<scene version="3.0.0">\n  <shape type="rectangle"><transform name="to_world"><scale value="10"/>'
                '</transform></shape>\n  <emitter type="constant"/>\n</scene>\n',
}
BAD = {  # name: (scene block changes, views or None, words the message must contain, also checked by validate)
    "missing file": ({"file": "missing.xml", "builtin": None}, None, ["scene.file", "missing.xml", "not found"], True),
    "syntax error": ({"file": "syntax.xml", "builtin": None}, None, ["scene.file", "syntax.xml", "line 5"], True),
    "unknown plugin": ({"file": "teapot.xml", "builtin": None}, None, ["teapot_of_doom", "teapot.xml", "line 2"],
                       True),
    "no light": ({"file": "dark.xml", "builtin": None, "camera_from_scene": False}, VIEWS, ["no light"], True),
    "meter in the dark": ({"camera_from_scene": False, "emitters": {"meter": {
        "position_m": [0.0, -1.5, 0.0], "normal": [0.0, -1.0, 0.0], "illuminance_lux": 100}}}, VIEWS,
        ["scene.emitters.meter", "sees no light"], False),  # validate does not render, so it cannot know
    "unit_m beyond the schema": ({"unit_m": 10000}, None, ["scene.unit_m", "1000"], True),
    "absurd extent": ({"file": "huge.xml", "builtin": None, "unit_m": 1000, "camera_from_scene": False}, VIEWS,
                      ["scene.unit_m", "2e+04 m across"], True),
    "no sensor": ({"file": "nosensor.xml", "builtin": None}, None, ["scene.camera_from_scene", "no sensor"], True),
}


@pytest.mark.parametrize("case", list(BAD))
def test_bad_scene_refused(mi, tmp_path, capsys, case):
    changes, views, words, by_validate = BAD[case]
    for name, text in XML.items():
        (tmp_path / name).write_text(text)
    cfg = json.loads(json.dumps(BASE))
    cfg["scene"].update(changes)
    cfg["scene"] = {k: v for k, v in cfg["scene"].items() if v is not None}
    if views is not None:
        cfg["views"] = views
    config = write_config(tmp_path / "scene.yaml", cfg)
    before = sorted(p.name for p in tmp_path.iterdir())
    out = tmp_path / "out"
    commands = [["run", config, "--out", out, "--quiet"]] + ([["validate", config]] if by_validate else [])
    for argv in commands:
        line = refused(argv, capsys)
        assert all(w in line for w in words), (words, line)
        assert str(config) in line  # the config file (and its line) first
        assert not out.exists() and sorted(p.name for p in tmp_path.iterdir()) == before


# 7. A run, its truth and the meter's scaling ---------------------------------------------------------------------

def test_cornell_run_truth_and_meter_scaling(mi, tmp_path, capsys):
    import imageio.v3 as iio
    import OpenEXR

    from camsim.cli import main

    results = {}
    for lux in (100, 200):
        cfg = json.loads(json.dumps(BASE))
        cfg["seed"] = 5
        # On the floor (y = -1), 1 mm up, facing up, between the boxes and lit by the lamp.
        cfg["scene"]["emitters"] = {"meter": {"position_m": [-0.5, -0.999, 0.6], "normal": [0, 1, 0],
                                              "illuminance_lux": lux}}
        cfg["sensor"] = {"exposure_time_s": 0.0002}  # nothing clips at 200 lux
        config = write_config(tmp_path / f"lux{lux}.yaml", cfg)
        out = tmp_path / f"out{lux}"
        assert main(["run", str(config), "--out", str(out), "--quiet"]) == 0, capsys.readouterr().err
        truth = out / "truth" / "view_000_truth.exr"
        assert truth.is_file(), sorted(p.relative_to(out).as_posix() for p in out.rglob("*"))
        with OpenEXR.File(str(truth), separate_channels=True) as f:
            depth = np.asarray(f.channels()["depth.Z"].pixels)
        assert depth.shape == (32, 32)
        np.testing.assert_allclose(depth[0], 4.9, atol=1e-4)  # the top row sees the back wall, z = -1
        resolved = yaml.safe_load((out / "config.resolved.yaml").read_text())
        meter = json.loads((out / "render" / "scene.json").read_text())["meter"]
        exposure = json.loads((out / "exposure.json").read_text())["view_000"]
        dn = iio.imread(out / "raw" / "view_000.png").astype(np.float64)
        assert exposure["clipped_fraction"] == 0.0 and dn.max() < 2 ** resolved["sensor"]["adc_bits"] - 1
        signal = dn - resolved["sensor"]["black_level_dn"]
        gain = resolved["sensor"]["base_gain_dn_per_e"]
        # Per-pixel DN variance: shot noise g * signal, read noise (g sigma_r)^2, quantisation 1/12.
        var = gain * np.clip(signal, 0, None) + (gain * resolved["sensor"]["read_noise_e"]) ** 2 + 1 / 12
        results[lux] = (signal.mean(), math.sqrt(var.sum()) / signal.size, meter, exposure["mean_charge_e"])
    (s1, e1, m1, q1), (s2, e2, m2, q2) = results[100], results[200]
    assert m1["requested_lux"] == 100 and m2["requested_lux"] == 200
    assert m2["measured_unscaled_lux"] == pytest.approx(m1["measured_unscaled_lux"], rel=1e-5)
    assert m2["scale"] / m1["scale"] == pytest.approx(2.0, rel=1e-5)
    assert q2 / q1 == pytest.approx(2.0, rel=1e-4)
    ratio = s2 / s1
    sigma = ratio * math.hypot(e1 / s1, e2 / s2)
    print(f"\n[7] meter {m1['measured_unscaled_lux']:.1f} lux unscaled; raw signal above black {s1:.2f} DN at 100 lux, "
          f"{s2:.2f} DN at 200 lux: ratio {ratio:.4f} (sigma {sigma:.4f}); mean charge ratio {q2 / q1:.6f}")
    assert abs(ratio - 2) < 4 * sigma


# 8. A scene in mi.load_dict form from the Python API -------------------------------------------------------------

def test_scene_dict_from_the_api(mi, tmp_path):
    """mi.cornell_box() given as a dict (with its ScalarTransform4f entries) renders the very bytes of the builtin;
    the resolved config records its transforms as matrices; a dict Mitsuba cannot load is a ConfigError."""
    import camsim

    mi_api = camsim.mitsuba()
    assert mi_api.variant() == mi.variant()
    spec = mi_api.cornell_box()
    raws = {}
    for name, scene in (("builtin", {"builtin": "cornell_box"}), ("dict", {"mitsuba_dict": spec})):
        cfg = json.loads(json.dumps({**BASE, "seed": 3}))
        cfg["scene"] = {**scene, "camera_from_scene": True}
        result = camsim.run(camsim.load(cfg), tmp_path / name)
        raws[name] = (result.out_dir / "raw" / "view_000.png").read_bytes()
        resolved = yaml.safe_load((result.out_dir / "config.resolved.yaml").read_text())
    assert raws["dict"] == raws["builtin"]
    floor = resolved["scene"]["mitsuba_dict"]["floor"]["to_world"]["matrix"]
    np.testing.assert_allclose(floor, np.asarray(spec["floor"]["to_world"].matrix, float).reshape(4, 4))
    bad = json.loads(json.dumps({**BASE, "views": VIEWS}))
    bad["scene"] = {"mitsuba_dict": {"type": "scene", "s": {"type": "teapot_of_doom"},
                                     "light": {"type": "constant"}}}
    with pytest.raises(camsim.ConfigError, match=r"scene\.mitsuba_dict.*teapot_of_doom"):
        camsim.assembly(bad)
    with pytest.raises(camsim.ConfigError, match=r"scene\.mitsuba_dict.*'type' must be 'scene'"):
        camsim.load({**bad, "scene": {"mitsuba_dict": {"type": "sphere"}}})


def test_scene_run_is_byte_identical_across_processes(tmp_path):
    """Mitsuba lists a loaded file's shapes in a different order from one process to the next, and adds a
    radiance meter's samples with atomics: two processes must still write the same bytes (image, truth, meter)."""
    import subprocess
    import sys

    cfg = yaml.safe_load((ROOT / "scenes" / "dof_lab.yaml").read_text())
    cfg["scene"]["file"] = str(ROOT / "scenes" / cfg["scene"]["file"])
    cfg["camera"]["resolution"], cfg["camera"]["pixel_pitch_um"] = [64, 48], 75.0
    cfg["render"]["spp"] = 4
    cfg.pop("study")
    config = write_config(tmp_path / "lab.yaml", cfg)
    outs = []
    for k in range(2):
        outs.append(tmp_path / f"out{k}")
        subprocess.run([str(Path(sys.executable).parent / "camsim"), "run", str(config), "--out", str(outs[-1]),
                        "--quiet"], check=True, capture_output=True)
    files = sorted(p.relative_to(outs[0]) for p in outs[0].rglob("*") if p.is_file())
    assert any(p.parts[0] == "truth" for p in files) and (outs[0] / "render" / "scene.json").is_file()
    differ = [str(p) for p in files if (outs[0] / p).read_bytes() != (outs[1] / p).read_bytes()]
    assert not differ, differ
