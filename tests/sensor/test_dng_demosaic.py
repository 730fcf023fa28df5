"""DNG files read back by LibRaw (rawpy), and the demosaicing registry."""
from __future__ import annotations

import colour
import numpy as np
import pytest
import rawpy
import tifffile

from camsim.sensor import dng, isp
from camsim.sensor.cfa import mosaic
from camsim.sensor.demosaic import METHODS, demosaic
from camsim.sensor.model import SensorModel
from camsim.sensor.spectral import channel_response, illuminant_spd

BAYER = ("RGGB", "BGGR", "GRBG", "GBRG")
WAVELENGTHS = np.arange(360.0, 831.0, 5.0)
LIBRAW_INDEX = {"R": 0, "G": 1, "B": 2}


def camera(illuminant="D65"):
    sensor = SensorModel()
    qe = sensor.quantum_efficiency(WAVELENGTHS)[0]
    return qe, illuminant_spd(illuminant, WAVELENGTHS)


def write_test_dng(path, pattern, shape=(48, 64), seed=0):
    qe, ill = camera()
    raw = np.random.default_rng(seed).integers(0, 4096, shape).astype(np.uint16)
    dng.write_dng(path, raw, pattern, 64, 4095, color_matrix=dng.xyz_to_camera_matrix(WAVELENGTHS, qe, ill),
                  as_shot_neutral=dng.as_shot_neutral(WAVELENGTHS, qe, ill), exposure_time_s=0.04, f_number=4.0,
                  iso=200, focal_length_mm=8.0)
    return raw


@pytest.mark.parametrize("pattern", BAYER)
def test_dng_roundtrip_through_libraw(tmp_path, pattern):
    raw = write_test_dng(tmp_path / "x.dng", pattern)
    qe, ill = camera()
    white = channel_response(WAVELENGTHS, qe, ill)
    with rawpy.imread(str(tmp_path / "x.dng")) as r:
        assert r.raw_image.dtype == np.uint16 and np.array_equal(r.raw_image, raw)  # bit-identical
        desc = r.color_desc.decode()
        seen = "".join(desc[i] for i in r.raw_pattern.ravel())
        assert seen == pattern
        assert r.black_level_per_channel == [64, 64, 64, 64] and r.white_level == 4095
        # LibRaw's camera WB = 1 / AsShotNeutral: the illuminant's white becomes R = G = B (to the rationals'
        # 1e-4 precision).
        wb = np.array(r.camera_whitebalance[:3])
        np.testing.assert_allclose(wb / wb[1], white[1] / white, rtol=1e-4)
        np.testing.assert_allclose([r.other.shutter_speed, r.other.aperture, r.other.focal_length,
                                    r.other.iso_speed], [0.04, 4.0, 8.0, 200], rtol=1e-6)
    with tifffile.TiffFile(tmp_path / "x.dng") as tif:  # the EXIF IFD (LibRaw reads ISO only from there)
        tags = tif.pages[0].tags
        assert tags["ExifTag"].value == {"ExposureTime": (1, 25), "FNumber": (4, 1), "ISOSpeedRatings": 200,
                                         "FocalLength": (8, 1), "ExifVersion": "0230"}
        assert tags["CalibrationIlluminant1"].value == 21  # D65
        assert tags["UniqueCameraModel"].value == "camsim simulated camera"
        assert bytes(tags["DNGVersion"].value) == bytes(dng.DNG_VERSION)


def test_dng_bytes_deterministic(tmp_path):
    write_test_dng(tmp_path / "a.dng", "RGGB")
    write_test_dng(tmp_path / "b.dng", "RGGB")
    assert (tmp_path / "a.dng").read_bytes() == (tmp_path / "b.dng").read_bytes()


def test_dng_refuses_tiny_images(tmp_path):
    with pytest.raises(ValueError, match="too small.*22x22"):
        write_test_dng(tmp_path / "x.dng", "RGGB", shape=(21, 64))
    assert not list(tmp_path.iterdir())
    write_test_dng(tmp_path / "ok.dng", "RGGB", shape=(22, 22))
    with rawpy.imread(str(tmp_path / "ok.dng")) as r:
        assert r.raw_image.shape == (22, 22)


def test_color_matrix_maps_white_to_neutral():
    """ColorMatrix1 M XYZ_white = AsShotNeutral (the fit's constraint), and M reproduces the chart's raw colours."""
    qe, ill = camera()
    m = dng.xyz_to_camera_matrix(WAVELENGTHS, qe, ill)
    cmfs = colour.MSDS_CMFS[dng.CMFS][WAVELENGTHS]
    xyz_white = np.trapezoid(ill[:, None] * cmfs, WAVELENGTHS, axis=0) / np.trapezoid(ill * cmfs[:, 1], WAVELENGTHS)
    np.testing.assert_allclose(m @ xyz_white, dng.as_shot_neutral(WAVELENGTHS, qe, ill), atol=1e-12)


def chart_mosaic(pattern, patch_px=24, level=0.45):
    """A 4x6 grid of ColorChecker patches as the camera's raw DN under D65 (noise-free), and the patch boxes."""
    qe, ill = camera()
    patches = colour.SDS_COLOURCHECKERS["ColorChecker N Ohta"]
    refl = np.stack([patches[n][WAVELENGTHS] for n in patches], axis=1)
    cam = channel_response(WAVELENGTHS, qe, ill[:, None] * refl) / channel_response(WAVELENGTHS, qe, ill).max()
    image = np.kron(cam.reshape(4, 6, 3), np.ones((patch_px, patch_px, 1)))
    dn = np.rint(mosaic(image, pattern) * level * (4095 - 64) + 64).astype(np.uint16)
    return dn, qe, ill


@pytest.mark.parametrize("pattern", BAYER)
def test_libraw_development_matches_camsim(tmp_path, pattern):
    """LibRaw's development of the DNG (as-shot WB, its ColorMatrix -> sRGB) against camsim's (as-shot WB, chart
    CCM -> sRGB): Delta E 2000 over the 24 patch centres, mean below 0.2 and max below 0.4 (measured: 0.07 and
    0.20; the two matrices are fitted in opposite directions on the same chart)."""
    dn, qe, ill = chart_mosaic(pattern)
    dng.write_dng(tmp_path / "c.dng", dn, pattern, 64, 4095,
                  color_matrix=dng.xyz_to_camera_matrix(WAVELENGTHS, qe, ill),
                  as_shot_neutral=dng.as_shot_neutral(WAVELENGTHS, qe, ill))
    with rawpy.imread(str(tmp_path / "c.dng")) as r:
        theirs = r.postprocess(use_camera_wb=True, output_color=rawpy.ColorSpace.sRGB, gamma=(1, 1),
                               no_auto_bright=True, output_bps=16, user_flip=0).astype(np.float64) / 65535
    wb = isp.illuminant_white_balance_gains(WAVELENGTHS, qe, ill)
    ccm = isp.fit_ccm(*isp.chart_colours(WAVELENGTHS, qe, ill)[:2])
    ours = isp.develop(dn, pattern, 64, 4095, wb_gains=wb, ccm=ccm, demosaic_method="bilinear")
    def centres(img):  # mean of the central 8x8 px of each 24x24 px patch
        return img.reshape(4, 24, 6, 24, 3)[:, 8:16, :, 8:16].mean(axis=(1, 3)).reshape(24, 3)

    lab = [colour.XYZ_to_Lab(colour.sRGB_to_XYZ(centres(x), apply_cctf_decoding=False)) for x in (theirs, ours)]
    de = colour.delta_E(*lab, method="CIE 2000")
    assert de.mean() < 0.2 and de.max() < 0.4, (de.mean(), de.max())


def smooth_rgb(height=96, width=128):
    y, x = np.mgrid[0:height, 0:width].astype(np.float64)
    return np.stack([0.5 + 0.35 * np.sin(x / 9 + y / 13), 0.5 + 0.35 * np.cos(x / 11 - y / 7),
                     0.45 + 0.3 * np.sin((x + 2 * y) / 17)], axis=-1).astype(np.float32)


def cpsnr_db(estimate, truth, crop=8):
    err = (estimate - truth)[crop:-crop, crop:-crop]
    return 10 * np.log10(1.0 / np.mean(err.astype(np.float64) ** 2))


@pytest.mark.parametrize("pattern", BAYER)
def test_own_malvar_menon_equal_colour_demosaicing(pattern):
    import colour_demosaicing as cd  # the reference implementations (test extra)
    rgb = smooth_rgb() + np.random.default_rng(3).normal(0, 0.03, (96, 128, 3)).astype(np.float32)
    cfa = mosaic(rgb, pattern)
    np.testing.assert_allclose(demosaic(cfa, pattern, "malvar2004"),
                               cd.demosaicing_CFA_Bayer_Malvar2004(cfa.astype(np.float64), pattern), atol=1e-5)
    np.testing.assert_allclose(demosaic(cfa, pattern, "menon2007"),
                               cd.demosaicing_CFA_Bayer_Menon2007(cfa.astype(np.float64), pattern), atol=1e-5)


# Smooth noise-free image, 8 px border cropped: every method reconstructs it (LibRaw DHT is the weakest here).
MIN_CPSNR_DB = {"libraw_dht": 25.0}


@pytest.mark.parametrize("method", sorted(METHODS))
@pytest.mark.parametrize("pattern", BAYER)
def test_every_method_every_bayer_order(method, pattern):
    rgb = smooth_rgb()
    out = demosaic(mosaic(rgb, pattern), pattern, method)
    assert out.shape == rgb.shape and out.dtype == np.float32
    assert cpsnr_db(out, rgb) > MIN_CPSNR_DB.get(method, 35.0)


@pytest.mark.parametrize("method", ["malvar2004", "menon2007", "libraw_ahd", "opencv_ea"])
def test_bayer_methods_refuse_other_cfas(method):
    rgbw = (("R", "G"), ("B", "B"))
    with pytest.raises(ValueError, match="Bayer tiles"):
        demosaic(np.zeros((32, 32), np.float32), rgbw, method)


def test_unknown_method_lists_allowed():
    with pytest.raises(ValueError, match="allowed.*menon2007"):
        demosaic(np.zeros((32, 32), np.float32), "RGGB", "nope")
