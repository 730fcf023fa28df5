"""Exposure and time against analytic answers: stops and reciprocity of the mean signal, noise and depth of field
at equal EV, motion-blur length of a panning camera, rolling-shutter skew, object motion in sub-frames, two-pose
slerp, auto exposure, clipping, kernel reuse for new motion values."""
from __future__ import annotations

import math

import numpy as np
import pytest

from camsim.optics import motion, poses as pose, spectra
from camsim.optics.thin_lens import ThinLensCamera
from camsim.renderer import motion as renderer_motion
from camsim.renderer import render, scene
from camsim.sensor import exposure as ex

SQRT2 = math.sqrt(2.0)


def _lens(f_number=4.0, resolution=(160, 120), pitch=30e-6, focus_m=2.0, pinhole=False):
    return ThinLensCamera(0.008, f_number, focus_m, (pitch, pitch), resolution, pinhole=pinhole)


def _emitter(size, z, x=0.0, velocity=(0.0, 0.0, 0.0), luminance=100.0):
    return {"type": "emitter", "size_m": size, "illuminant": "D65", "luminance_cd_m2": luminance,
            "position_m": (x, 0.0, z), "rotation_deg": (0.0, 0.0, 0.0), "velocity_m_per_s": velocity}


def _scene_dict(targets):
    return {"illumination": {"illuminant": "D65", "illuminance_lux": 0.0, "direction": (0, 0, 1)}, "targets": targets}


def _flat_band():
    wl = spectra.wavelength_grid()
    return [(wl, np.ones_like(wl))]


def _row_moments(img):
    """Per-row centroid and variance (px) of a bright feature on a black background."""
    x = np.arange(img.shape[1])
    w = img / img.sum(axis=1, keepdims=True)
    c = (w * x).sum(axis=1)
    return c, (w * (x - c[:, None]) ** 2).sum(axis=1)


R0, T0 = pose.look_at((0, 0, 0), (0, 0, 1))


# ---- exposure value, stops, reciprocity ----

def test_exposure_value_stops():
    assert ex.exposure_value(1.0, 1.0) == 0.0
    assert ex.exposure_value(4.0 * SQRT2, 0.01) - ex.exposure_value(4.0, 0.01) == pytest.approx(1.0, abs=1e-12)
    assert ex.exposure_value(4.0, 0.005) - ex.exposure_value(4.0, 0.01) == pytest.approx(1.0, abs=1e-12)
    assert ex.exposure_time_for_ev(ex.exposure_value(2.8, 1 / 125), 2.8) == pytest.approx(1 / 125)


@pytest.fixture(scope="module")
def flat_field(mi):
    """A uniform emitter filling the view, rendered at f/4 and f/5.66 (the aperture changes, the film must not)."""
    from camsim.sensor.model import SensorModel

    wl = spectra.wavelength_grid()
    # A hot sensor (50000 e-/s) so that the dark shot noise of a longer exposure is plain to see.
    sensor = SensorModel(resolution=(160, 120), pixel_pitch_m=(30e-6, 30e-6), dark_current_e_per_s=50000.0,
                         read_noise_e=5.0)
    weights, band_scale = sensor.bands(wl)
    bands = [(wl, weights[:, c]) for c in range(3)]
    sc = scene.build(mi, _scene_dict([_emitter((20.0, 20.0), 2.0, luminance=4.0)]), wl)
    films = {n: render.render(mi, sc, render.make_sensor(mi, _lens(n), R0, T0, bands, spp=4), seed=5)
             for n in (4.0, 4.0 * SQRT2, 4.0 / SQRT2)}
    return sensor, band_scale, films


def _expose(flat_field, n, t, seed=0):
    sensor, band_scale, films = flat_field
    lens = _lens(n)
    frame = sensor.expose(films[n], band_scale, lens.irradiance_factor, t,
                          np.random.default_rng(seed))
    from camsim.sensor.cfa import mosaic

    expected = mosaic(frame.electrons_mean, sensor.cfa_pattern, sensor.channel_names)
    measured = (frame.dn.astype(float) - frame.black_level_dn) / frame.gain_dn_per_e - frame.metadata["dark_mean_e"]
    return frame, expected, measured


def test_one_stop_doubles_the_mean_signal(flat_field):
    _, e_ref, m_ref = _expose(flat_field, 4.0, 0.01)
    assert m_ref.mean() < 0.5 * flat_field[0].full_well_e  # below saturation
    for n, t in [(4.0 / SQRT2, 0.01), (4.0, 0.02)]:  # one stop more light: sqrt(2) in N, or 2 in t
        _, e, m = _expose(flat_field, n, t, seed=1)
        assert e.mean() / e_ref.mean() == pytest.approx(2.0, rel=5e-3)
        assert m.mean() / m_ref.mean() == pytest.approx(2.0, rel=5e-3)


def test_equal_ev_equal_signal_but_dark_noise_grows_with_time(flat_field):
    sensor = flat_field[0]
    settings = [(4.0 / SQRT2, 0.005), (4.0, 0.01), (4.0 * SQRT2, 0.02)]
    assert np.ptp(ex.exposure_value(*np.array(settings).T)) < 1e-12
    means, variances = [], []
    for n, t in settings:
        frames = [_expose(flat_field, n, t, seed=s) for s in range(4)]  # 4 frames: 77k pixels
        frame, expected = frames[0][:2]
        residual = np.stack([m - e for _, e, m in frames])
        means.append(np.mean([m.mean() for _, _, m in frames]))
        # Per-pixel noise variance in e-^2: shot (signal + dark) + read + quantisation (1/12 DN^2).
        dark = frame.metadata["dark_mean_e"]
        predicted = (expected + dark + sensor.read_noise_e ** 2 + 1 / (12 * frame.gain_dn_per_e ** 2)).mean()
        variances.append(residual.var())
        assert residual.var() == pytest.approx(predicted, rel=0.02)
    np.testing.assert_allclose(means, means[1], rtol=5e-3)
    # Same signal, more dark charge: 0.02 s against 0.005 s adds 50000 e-/s x 15 ms = 750 e-^2 of dark shot
    # noise (the variance estimates are good to 0.5 %, 25 e-^2 of the difference).
    assert variances[2] - variances[0] == pytest.approx(sensor.dark_current_e_per_s * 0.015, rel=0.1)


def test_depth_of_field_at_equal_ev_follows_the_aperture(mi):
    """An out-of-focus vertical edge: the line spread of a uniform blur disc of diameter c has variance c^2/16, so
    c = 4 sqrt(var - var_pinhole) against c = A d1 |1/z - 1/s| (A = f/N): 1/N at equal EV (about 20 px here, so
    the sampling of the pinhole's sharp edge is negligible)."""
    z = 0.077
    sc = scene.build(mi, _scene_dict([_emitter((0.005, 0.1), z)]), spectra.wavelength_grid())

    def lsf_variance(lens):
        img = render.render(mi, sc, render.make_sensor(mi, lens, R0, T0, _flat_band(), spp=256,
                                                       irradiance_weight=False), seed=3)[..., 0]
        edge = np.diff(img[20:100].mean(axis=0))[:80]  # the left (rising) edge
        x = np.arange(edge.size)
        centre = int(np.argmax(np.convolve(edge, np.ones(9), "same")))
        w = np.where(np.abs(x - centre) <= 16, edge, 0.0)
        w = w / w.sum()
        c = (w * x).sum()
        return (w * (x - c) ** 2).sum()

    base = lsf_variance(_lens(4.0, pitch=10e-6, pinhole=True))
    for n in (4.0, 4.0 * SQRT2):
        lens = _lens(n, pitch=10e-6)
        measured = 4.0 * math.sqrt(lsf_variance(lens) - base)
        assert measured == pytest.approx(lens.blur_diameter_m(z) / lens.pixel_pitch_m[0], rel=0.05)


# ---- camera motion and shutters ----

@pytest.fixture(scope="module")
def bar_scene(mi):
    """A bright vertical bar about 4 px wide, 2 m in front of a pinhole camera (no depth of field)."""
    lens = _lens(pinhole=True)
    width = 4 * lens.pixel_pitch_m[0] * 2.0 / lens.image_distance_m
    sc = scene.build(mi, _scene_dict([_emitter((width, 3.0), 2.0)]), spectra.wavelength_grid())
    static = render.render(mi, sc, render.make_sensor(mi, lens, R0, T0, _flat_band(), spp=16), seed=1)[..., 0]
    return lens, sc, static


def _pan_render(mi, bar_scene, shutter, omega_y, spp=16):
    lens, sc, _ = bar_scene
    cam = motion.CameraMotion((0.0, 0.0, 0.0), (0.0, omega_y, 0.0))
    props = renderer_motion.plugin_properties(cam, shutter)
    return render.render(mi, sc, render.make_sensor(mi, lens, R0, T0, _flat_band(), spp, motion=props), seed=1)[..., 0]


@pytest.mark.parametrize("exposure_s", [0.005, 0.01])
def test_panning_camera_blur_length_is_speed_times_time(mi, bar_scene, exposure_s):
    """A pan at angular speed w moves the image at w f_x px/s; the blur is a box of length L = w f_x t, whose
    convolution adds L^2/12 to the bar's variance."""
    lens, _, static = bar_scene
    omega = 4000.0 / lens.K[0, 0]  # 4000 px/s: blurs of 20 and 40 px
    img = _pan_render(mi, bar_scene, motion.Shutter("global", exposure_s, 0.0, 120), omega)
    length = math.sqrt(12.0 * (_row_moments(img)[1].mean() - _row_moments(static)[1].mean()))
    expected = omega * lens.K[0, 0] * exposure_s
    assert length == pytest.approx(expected, rel=0.05)
    # The pan turns the view to +x, so the bar's mean position moves left by half the blur.
    shift = _row_moments(img)[0].mean() - _row_moments(static)[0].mean()
    assert shift == pytest.approx(-0.5 * expected, rel=0.05)


@pytest.mark.parametrize("kind", ["rolling", "mechanical", "global"])
def test_rolling_shutter_skew_is_image_speed_times_line_time(mi, bar_scene, kind):
    lens = bar_scene[0]
    omega = 2000.0 / lens.K[0, 0]  # image speed 2000 px/s
    shutter = {"rolling": motion.Shutter.create("rolling", 0.001, 120, frame_readout_s=120 * 50e-6),
               "mechanical": motion.Shutter.create("mechanical", 0.001, 120, curtain_travel_s=0.003),
               "global": motion.Shutter.create("global", 0.001, 120)}[kind]
    img = _pan_render(mi, bar_scene, shutter, omega)
    slope = np.polyfit(np.arange(img.shape[0]), _row_moments(img)[0], 1)[0]  # px per row
    expected = -2000.0 * shutter.line_time_s
    if kind == "global":
        assert abs(slope) < 0.05 * 2000.0 * 50e-6  # under 5 % of the rolling shutter's skew
    else:
        assert slope == pytest.approx(expected, rel=0.05)


def test_object_motion_in_subframes_and_kernel_reuse(mi, bar_scene):
    """A bar moving sideways during the exposure, K sub-frames: K copies spaced L/K, variance L^2 (1 - 1/K^2)/12;
    sub-frames update scene parameters and reuse the compiled kernels."""
    import drjit as dr
    from camsim import capture, config, keys

    lens, _, static = bar_scene
    speed_px = 2000.0  # blurs of 40 and 20 px
    velocity = speed_px * lens.pixel_pitch_m[0] * 2.0 / lens.image_distance_m  # m/s at 2 m
    width = 4 * lens.pixel_pitch_m[0] * 2.0 / lens.image_distance_m
    cfg = config.parse({"targets": [_emitter((width, 3.0), 2.0, velocity=(velocity, 0.0, 0.0))],
                        "views": {"poses": [{"position_m": [0, 0, 0], "look_at_m": [0, 0, 1]}]},
                        "sensor": {"exposure_time_s": 0.02}, "illumination": {"illuminance_lux": 0},
                        "camera": {"resolution": [160, 120], "pixel_pitch_um": 30.0, "focus_distance_m": 2.0},
                        "motion": {"subframes": 4}})
    sc = scene.build(mi, _scene_dict([t.model_dump() for t in cfg.targets]), spectra.wavelength_grid())
    params = mi.traverse(sc)
    targets = [t.model_dump() for t in cfg.targets]

    def render(exposure_time_s):
        request = keys.film_request(cfg, lens, R0, T0, _flat_band(), 16, 1, exposure_time_s)
        return capture.render_view(mi, sc, request, targets, scene_params=params)[..., 0]

    film = render(0.02)
    dr.set_flag(dr.JitFlag.KernelHistory, True)
    dr.kernel_history_clear()
    film2 = render(0.01)
    history = [k for k in dr.kernel_history() if k.get("type") == dr.KernelType.JIT]
    dr.set_flag(dr.JitFlag.KernelHistory, False)
    assert history and all(k["cache_hit"] for k in history)
    for img, t in ((film, 0.02), (film2, 0.01)):
        length = speed_px * t
        added = _row_moments(img)[1].mean() - _row_moments(static)[1].mean()
        assert added == pytest.approx(length ** 2 * (1 - 1 / 16) / 12, rel=0.05)


@pytest.mark.parametrize("kind, line_time_s", [("global", 0.0), ("rolling", 2e-4)])
def test_subframe_windows_sum_to_each_rows_exposure(mi, kind, line_time_s):
    """Every row's window is split among the K sub-frames without loss: sum of weights 1, times inside the
    row's window and the sub-frame's."""
    shutter = motion.Shutter(kind, 0.01, line_time_s, 120)
    rows = mi.Float(np.repeat(np.arange(120.0), 16))
    u = mi.Float(np.tile((np.arange(16) + 0.5) / 16, 120))
    total = np.zeros(120 * 16)
    for lo, hi in shutter.subframe_windows(5):
        time, weight = renderer_motion.ray_time(u, rows, line_time_s, 0.01, lo, hi)
        time, weight, r = np.array(time), np.array(weight), np.array(rows)
        inside = weight > 0
        assert np.all((time[inside] >= np.maximum(lo, r[inside] * line_time_s) - 1e-9)
                      & (time[inside] <= np.minimum(hi, r[inside] * line_time_s + 0.01) + 1e-9))
        total += weight
    np.testing.assert_allclose(total, 1.0, atol=1e-5)


def test_new_motion_values_reuse_the_compiled_kernel(mi, bar_scene):
    import drjit as dr

    lens = bar_scene[0]
    _pan_render(mi, bar_scene, motion.Shutter("rolling", 0.002, 1e-5, 120), 1.0, spp=4)
    dr.set_flag(dr.JitFlag.KernelHistory, True)
    dr.kernel_history_clear()
    _pan_render(mi, bar_scene, motion.Shutter("rolling", 0.004, 3e-5, 120), -2.5, spp=4)
    history = [k for k in dr.kernel_history() if k.get("type") == dr.KernelType.JIT]
    dr.set_flag(dr.JitFlag.KernelHistory, False)
    assert history and all(k["cache_hit"] for k in history), lens


def test_two_poses_interpolate_by_slerp():
    from scipy.spatial.transform import Rotation, Slerp

    R0_, t0_ = pose.look_at((0.1, -0.2, 0.0), (0.0, 0.0, 2.0))
    R1_, t1_ = pose.yaw_pitch_roll((0.3, 0.0, 0.1), (20.0, -10.0, 5.0))
    m = motion.CameraMotion.from_poses(R0_, t0_, R1_, t1_, 0.02)
    slerp = Slerp([0.0, 1.0], Rotation.from_matrix([R0_.T, R1_.T]))  # camera-to-world
    c0, c1 = pose.camera_center(R0_, t0_), pose.camera_center(R1_, t1_)
    for s in (0.0, 0.3, 0.5, 1.0):
        R, t = m.pose_at(R0_, t0_, 0.02 * s)
        np.testing.assert_allclose(R.T, slerp(s).as_matrix(), atol=1e-12)
        np.testing.assert_allclose(pose.camera_center(R, t), (1 - s) * c0 + s * c1, atol=1e-12)


def test_dr_rotation_matches_rodrigues(mi):
    rv = np.array([[0.3, -0.2, 0.5], [0.0, 0.0, 0.0], [1e-7, 0.0, 0.0]])
    v = np.array([[1.0, 2.0, -0.5], [0.3, 0.1, 1.0], [0.0, 1.0, 0.0]])
    out = renderer_motion.rotate(mi.Vector3f(v.T), mi.Vector3f(rv.T))
    expected = np.stack([motion.rotation_vector_rotate(a, r) for a, r in zip(v, rv)])
    np.testing.assert_allclose(np.array(out).T, expected, atol=1e-6)


# ---- auto exposure and clipping ----

def test_auto_exposure_modes_hit_their_targets():
    h, w = 120, 160
    y, x = np.mgrid[0:h, 0:w]
    rate = 1e5 * (1.0 + 4.0 * np.exp(-((x - 80) ** 2 + (y - 60) ** 2) / 400.0)) * (1 + x / w)  # bright centre
    full_well = 10000.0
    t_mean = ex.auto_exposure_time(rate, full_well, "mean")
    assert (rate * t_mean).mean() == pytest.approx(0.18 * full_well, rel=1e-9)
    t_hi = ex.auto_exposure_time(rate, full_well, "percentile", percentile=99.0)
    assert np.percentile(rate * t_hi, 99.0) == pytest.approx(0.9 * full_well, rel=1e-9)
    t_cw = ex.auto_exposure_time(rate, full_well, "centre_weighted", sigma_fraction=0.1)
    weights = np.exp(-((x - 79.5) ** 2 + (y - 59.5) ** 2) / (2 * (0.1 * math.hypot(w, h)) ** 2))
    assert (rate * t_cw * weights).sum() / weights.sum() == pytest.approx(0.18 * full_well, rel=1e-9)
    assert t_cw < t_mean  # the bright centre weighs more
    assert ex.auto_exposure_time(rate, full_well, "mean", max_exposure_time_s=1e-4) == 1e-4
    with pytest.raises(ValueError, match="auto_exposure.mode"):
        ex.auto_exposure_time(rate, full_well, "spot")


def test_clipped_fraction():
    ramp = np.linspace(0.0, 2.0, 1000, endpoint=False)[None, :] * 10000.0  # half the pixels beyond full well
    assert ex.clipped_fraction(ramp, 10000.0) == pytest.approx(0.5)
    # A gain that saturates the ADC at 7990 e-: 60 % clipped.
    assert ex.clipped_fraction(ramp, 10000.0, gain_dn_per_e=4095 / 7990, black_level_dn=0,
                               white_level_dn=4095) == pytest.approx(0.6)


# ---- a run with motion, rolling shutter and auto exposure ----

def test_run_with_motion_rolling_shutter_and_auto_exposure(tmp_path):
    import json

    from camsim.cli import main
    from conftest import small_calibration_config, write_config

    cfg = small_calibration_config(**{
        "camera.resolution": [160, 120], "camera.pixel_pitch_um": 30.0, "render.spp": 8,
        "calibration.enabled": False,
        "views": {"poses": [{"position_m": [0.1, 0.06, -0.5], "look_at_m": [0.1, 0.06, 0.0]}]},
        "sensor.shutter": {"type": "rolling", "frame_readout_s": 0.01},
        "sensor.auto_exposure": {"mode": "percentile", "percentile": 99.0},
        "motion": {"camera": {"angular_velocity_deg_per_s": [0.0, 20.0, 0.0]}}})
    assert main(["run", str(write_config(tmp_path / "scene.yaml", cfg)), "--out", str(tmp_path / "out"),
                 "--quiet"]) == 0
    rec = json.loads((tmp_path / "out" / "exposure.json").read_text())["view_000"]
    assert rec["shutter"] == "rolling" and rec["line_time_s"] == pytest.approx(0.01 / 120)
    assert rec["ev"] == pytest.approx(math.log2(4.0 ** 2 / rec["exposure_time_s"]))
    assert rec["camera_angular_velocity_rad_per_s"][1] == pytest.approx(math.radians(20.0))
    assert 0.0 <= rec["clipped_fraction"] < 0.02  # the 99th percentile sits at 90 % of full well


@pytest.mark.parametrize("bad, message", [
    ({"sensor.shutter": {"type": "rolling"}}, "exactly one of line_time_s or frame_readout_s"),
    ({"sensor.shutter": {"type": "global", "line_time_s": 1e-5}}, "applies to a rolling shutter only"),
    ({"motion": {"camera": {"angular_velocity_deg_per_s": [0, 1, 0], "end_pose": {
        "position_m": [0, 0, -1], "look_at_m": [0, 0, 0]}}}}, "either velocities or end_pose"),
    ({"sensor.auto_exposure": {"mode": "spot"}}, "auto_exposure.mode"),
    ({"sensor.shutter": {"type": "rolling", "line_s": 1e-5}}, "sensor.shutter.line_s: unknown key (allowed here: type, line_time_s"),
])
def test_bad_motion_and_shutter_configs_exit_2(tmp_path, capsys, bad, message):
    from camsim.cli import main
    from conftest import small_calibration_config, write_config

    assert main(["validate", str(write_config(tmp_path / "x.yaml", small_calibration_config(**bad)))]) == 2
    err = capsys.readouterr().err
    assert err.startswith("camsim: error: ") and message in err


def test_end_pose_config_reaches_the_end_pose():
    from camsim import config, keys
    from camsim.optics.thin_lens import ThinLensCamera

    cfg = config.parse({"targets": [_emitter((1.0, 1.0), 2.0)],
                        "views": {"poses": [{"position_m": [0, 0, 0], "look_at_m": [0, 0, 1]}]},
                        "motion": {"camera": {"end_pose": {"position_m": [0.05, 0, 0], "yaw_pitch_roll_deg": [3, 1, 0]},
                                              "end_time_s": 0.02}}})
    assert keys.time_matters(cfg)
    m = keys.camera_motion_of(cfg, R0, T0, exposure_time_s=0.01)
    R1, t1 = pose.yaw_pitch_roll((0.05, 0, 0), (3, 1, 0))
    R, t = m.pose_at(R0, T0, 0.02)
    np.testing.assert_allclose(R, R1, atol=1e-12)
    np.testing.assert_allclose(t, t1, atol=1e-12)
    lens = ThinLensCamera(0.008, 4.0, 1.0, (3.75e-6, 3.75e-6), (64, 48))

    def shared(c, f_number, exposure_time_s):
        from dataclasses import replace

        return keys.shared_render(c, replace(lens, f_number=f_number), R0, T0, _flat_band(), exposure_time_s)

    assert shared(cfg, 4.0, 0.01) != shared(cfg, 4.0, 0.02)
    static = config.parse({"targets": [_emitter((1.0, 1.0), 2.0)],
                           "views": {"poses": [{"position_m": [0, 0, 0], "look_at_m": [0, 0, 1]}]},
                           "sensor": {"shutter": {"type": "rolling", "line_time_s": 1e-5}}})
    assert shared(static, 4.0, 0.01) == shared(static, 4.0, 0.02) != shared(static, 5.6, 0.01)
