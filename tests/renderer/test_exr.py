"""What image files say about themselves: the channel-integral EXR (quantity, units, sensor channels, and no
chromaticities: it is not colour), the linear EXRs' chromaticities, the 16-bit TIFFs' ICC profiles (parsed by
LittleCMS through Pillow's ImageCms), the spectral EXR's RGB preview."""
from __future__ import annotations

import hashlib
import io

import numpy as np
import OpenEXR
import pytest
import tifffile

from camsim.renderer import exr
from camsim.sensor import io as sensor_io
from camsim.sensor import pipeline

ImageCms = pytest.importorskip("PIL.ImageCms")

# Published values, written out here rather than taken from colour-science: SMPTE ST 2065-1 (ACES2065-1, AP0 and
# the ACES white) and ITU-R BT.709 / IEC 61966-2-1 (sRGB, D65).
AP0_D60 = (0.7347, 0.2653, 0.0, 1.0, 0.0001, -0.0770, 0.32168, 0.33767)
REC709_D65 = (0.64, 0.33, 0.30, 0.60, 0.15, 0.06, 0.3127, 0.3290)
D50_ICC = (0.9642, 1.0, 0.8249)


def _header(path):
    return OpenEXR.File(str(path)).header()


@pytest.mark.parametrize("names", [("R", "G", "B"), ("R", "G", "B", "W")])
def test_channel_integral_exr_says_what_it_holds(tmp_path, names):
    values = np.random.default_rng(0).uniform(1e16, 1e17, (6, 5, len(names))).astype(np.float32)
    path = sensor_io.write_channel_integrals(tmp_path / "view_000.exr", values, names)
    header = _header(path)
    print({k: header[k] for k in ("quantity", "units", "sensorChannels")})
    assert header["units"] == "electrons s^-1 m^-2 sr^-1"
    assert header["quantity"].startswith("sensor channel integrals B_c = integral of L(lambda) cos^4(theta) "
                                         "QE_c(lambda) lambda / (h c) dlambda")
    assert header["sensorChannels"] == ",".join(names)
    assert "chromaticities" not in header
    # Named by the sensor's channels, not R, G, B: a reader would take those for Rec. 709 colour (OpenEXR's own
    # groups them into one "RGB" image).
    assert set(OpenEXR.File(str(path)).channels()) == {f"sensor_{n}" for n in names}
    f = OpenEXR.File(str(path), separate_channels=True)
    for c, name in enumerate(names):
        np.testing.assert_array_equal(f.channels()[f"sensor_{name}"].pixels, values[..., c])
    np.testing.assert_array_equal(sensor_io.read_channel_integrals(path, names), values)
    with pytest.raises(ValueError, match="no channel sensor_X"):
        sensor_io.read_channel_integrals(path, ("R", "X"))


def test_write_exr_without_attributes_writes_none_and_refuses_its_own_keys(tmp_path):
    header = _header(sensor_io.write_exr(tmp_path / "a.exr", np.zeros((2, 2, 3))))
    assert not {"chromaticities", "quantity", "units"} & set(header)
    with pytest.raises(ValueError, match="compression"):
        sensor_io.write_exr(tmp_path / "b.exr", np.zeros((2, 2, 3)), attributes={"compression": 0})


@pytest.mark.parametrize("colourspace, expected", [("ACES2065-1", AP0_D60), ("sRGB", REC709_D65)])
def test_linear_exr_carries_its_chromaticities(tmp_path, colourspace, expected):
    rgb = np.random.default_rng(1).uniform(0, 1, (4, 4, 3)).astype(np.float32)
    pipeline.linear_exr(pipeline.PipelineState(rgb, None, 0, 1, out_stem=tmp_path / "v"), colourspace)
    chroma = _header(tmp_path / "v.exr")["chromaticities"]
    print(colourspace, "chromaticities", chroma)
    np.testing.assert_allclose(chroma, expected, atol=1e-7)  # float32 attribute


def test_mono_linear_exr_has_no_chromaticities(tmp_path):
    pipeline.linear_exr(pipeline.PipelineState(np.ones((4, 4, 1), np.float32), None, 0, 1, out_stem=tmp_path / "m"))
    header = _header(tmp_path / "m.exr")
    assert "chromaticities" not in header and [c.name for c in header["channels"]] == ["Y"]


def _profile_of(tif):
    with tifffile.TiffFile(tif) as f:
        tag = f.pages[0].tags[34675]
        assert tag.name == "InterColorProfile" and tag.dtype == 7  # UNDEFINED, as TIFF/EP and ICC.1 B.4 ask
        data = bytes(tag.value)
    return data, ImageCms.getOpenProfile(io.BytesIO(data))


def _adapted_white_xy(profile):
    """The device white: the PCS white D50 (what v4 wtpt holds) taken back through the inverse of ``chad``."""
    chad = np.array(profile.profile.chromatic_adaptation[0])
    xyz = np.linalg.solve(chad, np.array(profile.profile.media_white_point[0]))
    return xyz[:2] / xyz.sum()


@pytest.mark.parametrize("encoding, name", [("srgb", "sRGB IEC61966-2.1 (camsim)"),
                                            ("linear", "linear sRGB: Rec. 709 primaries, D65, gamma 1.0 (camsim)")])
def test_tiff16_carries_the_icc_profile_of_its_encoding(tmp_path, encoding, name):
    x = np.linspace(0, 1, 256, dtype=np.float32)
    rgb = np.stack([x, x[::-1], np.full_like(x, 0.5)], axis=1)[None].repeat(2, axis=0)
    pipeline.tiff16(pipeline.PipelineState(rgb, None, 0, 1, out_stem=tmp_path / "t"), encoding)
    data, profile = _profile_of(tmp_path / "t.tif")
    p = profile.profile
    print(encoding, ImageCms.getProfileDescription(profile).strip(), p.version, p.xcolor_space, p.media_white_point[0])
    assert ImageCms.getProfileDescription(profile).strip() == name
    assert p.version == 4.3 and p.device_class == "mntr" and p.xcolor_space == "RGB " and p.is_matrix_shaper
    np.testing.assert_allclose(p.media_white_point[0], D50_ICC, atol=2e-5)
    np.testing.assert_allclose(_adapted_white_xy(profile), REC709_D65[6:], atol=2e-5)
    chad = np.array(p.chromatic_adaptation[0])
    for colorant, xy in zip((p.red_colorant, p.green_colorant, p.blue_colorant), np.reshape(REC709_D65[:6], (3, 2))):
        xyz = np.linalg.solve(chad, np.array(colorant[0]))  # back from D50 to the device's own white
        np.testing.assert_allclose(xyz[:2] / xyz.sum(), xy, atol=1e-4)
    # The colorants are LittleCMS's own sRGB's (Bradford-adapted to D50) to the s15Fixed16 step.
    builtin = ImageCms.getOpenProfile(io.BytesIO(ImageCms.ImageCmsProfile(ImageCms.createProfile("sRGB")).tobytes()))
    for mine, theirs in (("red_colorant", "red_colorant"), ("green_colorant", "green_colorant"),
                         ("blue_colorant", "blue_colorant")):
        np.testing.assert_allclose(getattr(p, mine)[0], getattr(builtin.profile, theirs)[0], atol=2e-5)
    # Profile ID: MD5 of the profile with flags, rendering intent and the ID zeroed (ICC.1 7.2.18).
    zeroed = bytearray(data)
    zeroed[44:48], zeroed[64:68], zeroed[84:100] = b"\0" * 4, b"\0" * 4, b"\0" * 16
    assert hashlib.md5(zeroed).digest() == data[84:100] and int.from_bytes(data[:4], "big") == len(data)
    # The tone curve, through LittleCMS: the TIFF's codes converted to its built-in sRGB give sRGB's encoding of
    # the linear values (the linear profile), or the same codes (the sRGB one), to one 8-bit code.
    import colour
    from PIL import Image

    codes = np.arange(256, dtype=np.uint8)
    image = Image.fromarray(np.stack([codes] * 3, axis=1)[None])
    to_srgb = ImageCms.buildTransform(profile, ImageCms.createProfile("sRGB"), "RGB", "RGB", renderingIntent=1)
    out = np.asarray(ImageCms.applyTransform(image, to_srgb))[0].astype(int)
    expected = codes if encoding == "srgb" else np.rint(255 * colour.cctf_encoding(codes / 255, function="sRGB"))
    assert np.abs(out - expected[:, None]).max() <= 1


@pytest.mark.parametrize("encoding", ["srgb", "linear"])
def test_grey_tiff16_carries_a_grey_profile(tmp_path, encoding):
    pipeline.tiff16(pipeline.PipelineState(np.full((4, 4, 1), 0.5, np.float32), None, 0, 1,
                                           out_stem=tmp_path / "g"), encoding)
    data, profile = _profile_of(tmp_path / "g.tif")
    assert profile.profile.xcolor_space == "GRAY" and "grey" in ImageCms.getProfileDescription(profile)
    np.testing.assert_allclose(_adapted_white_xy(profile), REC709_D65[6:], atol=2e-5)


def test_icc_profiles_are_reproducible():
    """No creation time in the header (LittleCMS's own profiles carry one): the same bytes every call."""
    for encoding in ("srgb", "linear"):
        assert sensor_io.icc_profile(encoding) == sensor_io.icc_profile(encoding)
        assert sensor_io.icc_profile(encoding)[24:36] == bytes.fromhex("07e8000100010000" "00000000")


# IEC 61966-2-1 XYZ -> linear sRGB, as the standard prints it.
XYZ_TO_SRGB = np.array([[3.2406, -1.5372, -0.4986], [-0.9689, 1.8758, 0.0415], [0.0557, -0.2040, 1.0570]])


def _preview_reference(spectrum, centres):
    """Linear sRGB of one spectrum of band means, written out: XYZ = 683 lm/W sum_i L_i xyz_bar(lambda_i) 30 nm,
    the CIE 1931 2 deg table read at the (whole-nm) band centres, then the standard's matrix."""
    import colour

    cmfs = colour.MSDS_CMFS["CIE 1931 2 Degree Standard Observer"]
    rows = [int(np.flatnonzero(cmfs.wavelengths == c)[0]) for c in centres]
    xyz = 683.0 * 30.0 * np.asarray(spectrum, np.float64) @ cmfs.values[rows]
    return XYZ_TO_SRGB @ xyz


def test_spectral_exr_rgb_preview(tmp_path):
    from camsim.renderer import render

    centres, _ = render.spectral_cube_bands((400.0, 700.0), 10)
    cube = np.random.default_rng(2).uniform(0.0, 0.02, (5, 7, 10)).astype(np.float32)
    path = tmp_path / "cube.exr"
    exr.write_spectral(path, cube, centres)
    f = OpenEXR.File(str(path), separate_channels=True)
    header = f.header()
    np.testing.assert_allclose(header["chromaticities"], REC709_D65, atol=1e-7)
    assert header["whiteLuminance"] == 1.0 and "cd m^-2" in header["rgbPreview"]
    rgb = np.stack([f.channels()[c].pixels for c in "RGB"], axis=-1)
    for y, x in [(0, 0), (2, 3), (4, 6)]:
        np.testing.assert_allclose(rgb[y, x], _preview_reference(cube[y, x], centres), rtol=5e-4)
    wl, cube_back, _ = exr.read_spectral(path)  # the spectral reader sees the S0 channels only
    np.testing.assert_array_equal(wl, centres)
    np.testing.assert_array_equal(cube_back, cube)


def test_spectral_exr_single_band_has_no_preview(tmp_path):
    exr.write_spectral(tmp_path / "one.exr", np.ones((2, 2, 1), np.float32), [550.0])
    f = OpenEXR.File(str(tmp_path / "one.exr"), separate_channels=True)
    assert list(f.channels()) == ["S0.550nm"] and "chromaticities" not in f.header()
