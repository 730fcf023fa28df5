"""The DNG's tags: EXIF only in the EXIF IFD and in order (exiftool -validate is silent), NoiseProfile against the
measured noise of simulated flat frames, ForwardMatrix1 against ColorMatrix1, the lens and focal-plane tags,
DateTimeOriginal from the config, and a Model / UniqueCameraModel per sensor."""
from __future__ import annotations

import shutil
import struct
import subprocess

import colour
import numpy as np
import pytest
import rawpy
import tifffile

from camsim import assemble, config
from camsim.sensor import dng, noise_model
from camsim.sensor.model import SensorModel
from camsim.sensor.noise_model import NoiseModel
from camsim.sensor.spectral import illuminant_spd
from conftest import small_calibration_config

WAVELENGTHS = np.arange(360.0, 831.0, 5.0)
EXIF_CODES = {33434, 33437, 34855, 36864, 36867, 37386, 41486, 41487, 41488, 42034, 42036}
PITCH_M = (3.75e-6, 3.75e-6)


def full_tags(sensor=None, exposure_time_s=0.04):
    sensor = sensor or SensorModel()
    qe = sensor.quantum_efficiency(WAVELENGTHS)[0]
    ill = illuminant_spd("D65", WAVELENGTHS)
    cm, neutral = dng.xyz_to_camera_matrix(WAVELENGTHS, qe, ill), dng.as_shot_neutral(WAVELENGTHS, qe, ill)
    return dict(color_matrix=cm, as_shot_neutral=neutral, forward_matrix=dng.forward_matrix(cm, neutral),
                exposure_time_s=exposure_time_s, f_number=2.8, iso=200, focal_length_mm=25.0,
                camera_model="camsim test sensor", lens_model="camsim thin lens 25 mm f/2.8",
                lens_info=(25.0, 25.0, 2.8, 2.8), pixel_pitch_m=PITCH_M,
                noise_profile=dng.noise_profile(sensor, exposure_time_s), datetime_original="2021:06:30 12:34:56")


def write_full(path, seed=0, **overrides):
    raw = np.random.default_rng(seed).integers(64, 4096, (48, 64)).astype(np.uint16)
    dng.write_dng(path, raw, "RGGB", 64, 4095, **{**full_tags(), **overrides})
    return raw


def ifd_entries(data, offset):
    """[(tag, type, count, value/offset field bytes)] of the IFD at ``offset`` (little-endian), parsed here."""
    n = struct.unpack_from("<H", data, offset)[0]
    return [struct.unpack_from("<HHI4s", data, offset + 2 + 12 * i) for i in range(n)]


def test_exif_tags_only_in_exif_ifd_and_in_order(tmp_path):
    write_full(tmp_path / "x.dng")
    data = (tmp_path / "x.dng").read_bytes()
    assert data[:4] == b"II*\0"
    ifd0 = ifd_entries(data, struct.unpack_from("<I", data, 4)[0])
    codes0 = [e[0] for e in ifd0]
    assert codes0 == sorted(codes0) and len(set(codes0)) == len(codes0)
    assert not EXIF_CODES & set(codes0)  # nothing written twice
    pointer = next(e for e in ifd0 if e[0] == 34665)
    assert pointer[1] == 4 and pointer[2] == 1
    exif_at = struct.unpack("<I", pointer[3])[0]
    assert exif_at % 2 == 0
    exif = ifd_entries(data, exif_at)
    codes = [e[0] for e in exif]
    assert codes == sorted(codes) and set(codes) == EXIF_CODES
    for code, type_id, count, field in exif:  # every value that does not fit inline starts on a word boundary
        size = {2: 1, 3: 2, 5: 8, 7: 1}[type_id] * count
        if size > 4:
            assert struct.unpack("<I", field)[0] % 2 == 0


@pytest.mark.skipif(shutil.which("exiftool") is None, reason="exiftool not installed")
def test_exiftool_validate_is_silent(tmp_path):
    write_full(tmp_path / "x.dng")
    out = subprocess.run(["exiftool", "-validate", "-warning", "-a", str(tmp_path / "x.dng")], capture_output=True,
                         text=True, check=True)
    lines = [line.split(":", 1) for line in out.stdout.strip().splitlines()]
    assert [(k.strip(), v.strip()) for k, v in lines] == [("Validate", "OK")], out.stdout + out.stderr
    assert not out.stderr


def test_tags_read_back_by_tifffile_and_libraw(tmp_path):
    raw = write_full(tmp_path / "x.dng")
    with tifffile.TiffFile(tmp_path / "x.dng") as tif:
        tags = tif.pages[0].tags
        assert np.array_equal(tif.pages[0].asarray(), raw)
        exif = tags["ExifTag"].value
        assert exif["ExposureTime"] == (1, 25) and exif["FNumber"] == (14, 5) and exif["ISOSpeedRatings"] == 200
        assert exif["FocalLength"] == (25, 1) and exif["ExifVersion"] == "0230"
        assert exif["DateTimeOriginal"] == "2021:06:30 12:34:56"
        assert exif["LensModel"] == "camsim thin lens 25 mm f/2.8"
        # LensSpecification / LensInfo: f_min, f_max, N at f_min, N at f_max; a prime: f f N N.
        assert exif["LensSpecification"] == (25, 1, 25, 1, 14, 5, 14, 5)
        assert tags["LensInfo"].value == (25, 1, 25, 1, 14, 5, 14, 5)
        # pixels per centimetre: 1 cm / 3.75 um = 2666.67 = 8000 / 3, unit 3 = cm
        assert exif["FocalPlaneXResolution"] == (8000, 3) and exif["FocalPlaneYResolution"] == (8000, 3)
        assert exif["FocalPlaneResolutionUnit"] == 3
        assert tags["Model"].value == tags["UniqueCameraModel"].value == "camsim test sensor"
    with rawpy.imread(str(tmp_path / "x.dng")) as r:
        assert np.array_equal(r.raw_image, raw)
        np.testing.assert_allclose([r.other.shutter_speed, r.other.aperture, r.other.focal_length,
                                    r.other.iso_speed], [0.04, 2.8, 25.0, 200], rtol=1e-6)
        assert r.other.timestamp.strftime("%Y:%m:%d %H:%M:%S") == "2021:06:30 12:34:56"


def test_full_dng_bytes_deterministic(tmp_path):
    write_full(tmp_path / "a.dng")
    write_full(tmp_path / "b.dng")
    assert (tmp_path / "a.dng").read_bytes() == (tmp_path / "b.dng").read_bytes()


@pytest.mark.parametrize("bad", ["2021-06-30 12:34:56", "2021:02:30 00:00:00", "2021:6:30 1:2:3"])
def test_writer_refuses_bad_datetime(tmp_path, bad):
    with pytest.raises(ValueError):
        write_full(tmp_path / "x.dng", datetime_original=bad)


def bradford(source_white, target_white):
    """von Kries adaptation in Bradford's cone space (Lam 1985): M^-1 diag(M w_t / M w_s) M."""
    m = np.array([[0.8951, 0.2664, -0.1614], [-0.7502, 1.7135, 0.0367], [0.0389, -0.0685, 1.0296]])
    return np.linalg.inv(m) @ np.diag((m @ target_white) / (m @ source_white)) @ m


def rationals(values):
    v = np.asarray(values, dtype=np.float64).reshape(-1, 2)
    return v[:, 0] / v[:, 1]


def test_forward_matrix_maps_unit_to_d50_and_agrees_with_color_matrix(tmp_path):
    """ForwardMatrix1 (1, 1, 1) = D50 (0.9642, 1, 0.8249) exactly in the stored rationals; and F diag(1/n) M =
    the Bradford adaptation of the illuminant's white (from the CIE 1931 observer) to D50: both matrices describe
    the same camera."""
    write_full(tmp_path / "x.dng")
    with tifffile.TiffFile(tmp_path / "x.dng") as tif:
        tags = tif.pages[0].tags
        fm = rationals(tags["ForwardMatrix1"].value).reshape(3, 3)
        cm = rationals(tags["ColorMatrix1"].value).reshape(3, 3)
        neutral = rationals(tags["AsShotNeutral"].value)
    np.testing.assert_allclose(fm @ np.ones(3), [0.9642, 1.0, 0.8249], atol=1e-12)
    ill = illuminant_spd("D65", WAVELENGTHS)
    cmfs = colour.MSDS_CMFS["CIE 1931 2 Degree Standard Observer"][WAVELENGTHS]
    xyz_white = np.trapezoid(ill[:, None] * cmfs, WAVELENGTHS, axis=0) / np.trapezoid(ill * cmfs[:, 1], WAVELENGTHS)
    expected = bradford(xyz_white, np.array([0.9642, 1.0, 0.8249]))
    # the stored rationals carry 1e-4 each (ColorMatrix1's to 1/10000 denominators): a few 1e-4 in the product
    np.testing.assert_allclose(fm @ np.diag(1 / neutral) @ cm, expected, atol=1.5e-3)


def expected_profile(k, span, read_e, row_e, quantise, dark_e, dark_noise):
    """S and O of Var((DN - B) / (W - B)) = S x + O for DN - B = K (Poisson(mu + d) + row + read) + rounding (with
    dark noise; without it the dark mean d is added noise-free, so Var = K^2 mu + ... = S x - K^2 d / span^2 + ...)."""
    offset = k**2 * (read_e**2 + row_e**2) + (1 / 12 if quantise else 0.0) - (0.0 if dark_noise else k**2 * dark_e)
    return k / span, offset / span**2


NOISY = dict(read_noise_e=3.0, dark_current_e_per_s=40.0, full_well_e=10500.0, base_gain_dn_per_e=0.37, iso=100,
             noise_model=NoiseModel(temperature_c=39.0, row_noise_e=1.2, prnu_pixel=0.01, dsnu_pixel_e=2.0,
                                    dsnu_row_e=1.0, fpn_seed=7))
EXPOSURE_S = 0.5  # dark current 40 e-/s x 2^(14 K / 7 K) = 160 e-/s at 39 deg C: 80 dark electrons


def test_noise_profile_formula_and_switches():
    k, span = 0.37, 4095 - 64
    sensor = SensorModel(**NOISY)
    d = 40.0 * 2 ** (14 / 7) * EXPOSURE_S
    np.testing.assert_allclose(dng.noise_profile(sensor, EXPOSURE_S),
                               3 * expected_profile(k, span, 3, 1.2, True, d, True), rtol=1e-12)
    no_dark = SensorModel(**{**NOISY, "dark_noise": False})
    s, o = dng.noise_profile(no_dark, 0.02)[:2]
    np.testing.assert_allclose([s, o], expected_profile(k, span, 3, 1.2, True, 40 * 4 * 0.02, False), rtol=1e-12)
    assert dng.noise_profile(no_dark, 10.0)[1] == 0.0  # DNG needs O >= 0: floored
    quiet = SensorModel(**{**NOISY, "read_noise": False,
                           "noise_model": NoiseModel(row_noise_e=1.2, quantise=False)})
    np.testing.assert_allclose(dng.noise_profile(quiet, EXPOSURE_S), (k / span, 0.0) * 3, rtol=1e-12)
    assert dng.noise_profile(SensorModel(**{**NOISY, "shot_noise": False}), EXPOSURE_S) is None  # needs S > 0


def test_frame_writer_takes_exposure_time_and_iso_from_the_frame(tmp_path):
    """A frame exposed at ISO 400 for 0.5 s by a sensor configured at ISO 100: the DNG states the frame's ISO and
    exposure time, and its NoiseProfile is that of the gain at ISO 400, K = 0.37 x 400 / 100 DN/e-."""
    frame = SensorModel(**{**NOISY, "iso": 400, "resolution": (32, 24)}).expose(
        np.full((24, 32, 3), 1e-3, np.float32), 1e18, 1e-3, EXPOSURE_S, np.random.default_rng(0))
    dng.write_frame(tmp_path / "f.dng", frame, SensorModel(**{**NOISY, "resolution": (32, 24)}), 4095)
    with tifffile.TiffFile(tmp_path / "f.dng") as tif:
        exif, tags = tif.pages[0].tags["ExifTag"].value, tif.pages[0].tags
        assert exif["ISOSpeedRatings"] == 400 and exif["ExposureTime"] == (1, 2)
        assert np.array_equal(tif.pages[0].asarray(), frame.dn)
        d = 40.0 * 2 ** (14 / 7) * EXPOSURE_S
        np.testing.assert_allclose(tags["NoiseProfile"].value,
                                   3 * expected_profile(0.37 * 4, 4095 - 64, 3, 1.2, True, d, True), rtol=1e-12)


@pytest.mark.parametrize("dark_noise", [True, False])
@pytest.mark.parametrize("signal_e", [100.0, 1500.0, 7000.0])
def test_noise_profile_matches_simulated_flat_frames(signal_e, dark_noise):
    """Var of the difference of two flat frames / 2 (PRNU and DSNU cancel) against (S x + O) (W - B)^2 at the
    measured x, and against the test's own formula at the known signal: within 3 % and within 5 standard
    errors, SE^2 = 2 var^2 / n (n pixels) + 2 v_row^2 / n_rows (the row noise is shared by a row)."""
    exposure = EXPOSURE_S if dark_noise else 0.05  # without dark noise, a short exposure keeps O > 0
    sensor = SensorModel(**{**NOISY, "dark_noise": dark_noise})
    k, black, white = sensor.gain_dn_per_e, sensor.black_level_dn, sensor.white_level_dn
    span, dark_e = white - black, sensor.dark_current_at_temperature_e_per_s * exposure
    signal = np.full((4096, 256), signal_e, np.float32)
    frames = [noise_model.simulate(signal, np.random.default_rng(seed), dark_mean_e=dark_e,
                                   full_well_e=sensor.full_well_e, read_noise_e=sensor.read_noise_e, gain_dn_per_e=k,
                                   black_level_dn=black, white_level_dn=white, noise=sensor.noise_model,
                                   dark_noise=dark_noise).astype(np.float64) for seed in (1, 2)]
    diff = frames[0] - frames[1]
    measured = diff.var() / 2
    x = ((frames[0] + frames[1]) / 2 - black).mean() / span
    s, o = dng.noise_profile(sensor, exposure)[:2]
    from_tag = (s * x + o) * span**2
    s_t, o_t = expected_profile(k, span, 3.0, 1.2, True, dark_e, dark_noise)
    from_formula = (s_t * k * (signal_e + dark_e) / span + o_t) * span**2
    row_var = (k * 1.2) ** 2
    se = np.sqrt(2 * measured**2 / diff.size + 2 * row_var**2 / diff.shape[0])
    print(f"signal {signal_e:g} e-, dark noise {dark_noise}: measured {measured:.4f} DN^2, NoiseProfile "
          f"{from_tag:.4f}, formula {from_formula:.4f}, SE {se:.4f}")
    for predicted in (from_tag, from_formula):
        assert abs(measured - predicted) < 0.03 * predicted
        assert abs(measured - predicted) < 5 * se, (measured, predicted, se)


def assembled_tags(**overrides):
    cfg = config.parse(small_calibration_config(**overrides))
    lens, sensor = assemble.lens_of(cfg), assemble.sensor_of(cfg)
    return assemble.dng_tags_of(cfg, lens, sensor, assemble.colour_of(cfg, sensor))


def test_assembled_tags_name_the_sensor_and_take_the_configured_datetime():
    default = assembled_tags()
    assert default["datetime_original"] == "2000:01:01 00:00:00"  # the documented fixed default
    assert default["camera_model"] == "camsim Nikon 5100 (NPL) RGGB 7.5 um"
    assert default["lens_info"][0] == default["lens_info"][1] == default["focal_length_mm"]
    assert default["lens_info"][2] == default["lens_info"][3] == default["f_number"]
    preset = assembled_tags(**{"sensor.preset": "imx363_phone", "output.datetime_original": "2021:06:30 12:34:56"})
    assert preset["camera_model"] == "camsim imx363_phone"
    assert preset["datetime_original"] == "2021:06:30 12:34:56"
    other = assembled_tags(**{"sensor.cfa": "BGGR"})
    assert other["camera_model"] == "camsim Nikon 5100 (NPL) BGGR 7.5 um"
    np.testing.assert_allclose(default["forward_matrix"] @ np.ones(3), dng.D50_XYZ, atol=1e-12)


@pytest.mark.parametrize("bad", ["2021-06-30 12:34:56", "2021:13:01 00:00:00", "noon"])
def test_config_refuses_bad_datetime(bad):
    with pytest.raises(config.ConfigError, match=r"output\.datetime_original: must be a date and time "
                                                 r"'YYYY:MM:DD HH:MM:SS'"):
        config.parse(small_calibration_config(**{"output.datetime_original": bad}))


def test_libraw_develops_the_runs_spectrally_flat_board_to_neutral(small_run):
    """The default run's DNG through LibRaw (rawpy: as-shot white balance, its colour matrix, linear sRGB): the
    board's squares reflect a flat spectrum (white and black alike, so their blurred edges too), so every board
    pixel is neutral; R/G and B/G of their mean within 1 %, and the mean over 10^5 pixels leaves a shot-noise
    error far below that (the per-pixel ratio spread ~3 % / sqrt(10^5) ~ 1e-4)."""
    with rawpy.imread(str(small_run / "out" / "raw" / "view_000.dng")) as r:
        rgb = r.postprocess(use_camera_wb=True, output_color=rawpy.ColorSpace.sRGB, gamma=(1, 1),
                            no_auto_bright=True, output_bps=16, user_flip=0).astype(np.float64)
    g = rgb[..., 1]
    board = g > 0.2 * np.percentile(g, 99.9)  # the lit board; the background is black
    assert board.sum() > 1e5
    mean = rgb[board].mean(axis=0)
    assert mean[0] / mean[1] == pytest.approx(1.0, abs=0.01) and mean[2] / mean[1] == pytest.approx(1.0, abs=0.01)


def test_a_clipped_white_develops_neutral_in_libraw_and_in_camsim(tmp_path):
    """An emitter of illuminant A (white balance gains far from 1) exposed 30x past the full well: LibRaw
    (rawpy, as-shot white balance, highlight mode 0 = clip, as dcraw -H 0) and camsim's own pipeline
    (pipeline.highlights: clip) both develop it to R = G = B. Without the DNG's WhiteLevel at the saturation
    level (the full well fills before the ADC's maximum here) LibRaw would balance the clipped raw to magenta."""
    from PIL import Image

    from camsim.cli import main
    from conftest import tiny_config, write_config

    cfg = tiny_config(**{"sensor.exposure_time_s": 0.5, "targets": [
        {"type": "emitter", "size_m": [2.0, 2.0], "position_m": [0.0, 0.0, 1.0], "illuminant": "A",
         "luminance_cd_m2": 100.0}]})
    assert main(["run", str(write_config(tmp_path / "c.yaml", cfg)), "--out", str(tmp_path / "o"), "--quiet"]) == 0
    with rawpy.imread(str(tmp_path / "o" / "raw" / "v.dng")) as r:
        assert r.raw_image.min() >= r.white_level  # every photosite saturated
        rgb = r.postprocess(use_camera_wb=True, output_color=rawpy.ColorSpace.sRGB, gamma=(1, 1),
                            no_auto_bright=True, output_bps=16, user_flip=0, highlight_mode=rawpy.HighlightMode.Clip
                            ).astype(np.float64)[4:-4, 4:-4].reshape(-1, 3).mean(axis=0)
    assert rgb[0] / rgb[1] == pytest.approx(1.0, abs=0.01) and rgb[2] / rgb[1] == pytest.approx(1.0, abs=0.01)
    ours = np.asarray(Image.open(tmp_path / "o" / "images" / "v.png"), np.float64)[4:-4, 4:-4].reshape(-1, 3)
    assert np.all(ours == 255)  # clipped white is white in every channel
