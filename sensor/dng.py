"""Raw mosaics as Adobe DNG files (DNG Specification 1.4), written with tifffile, read by any camera-raw reader.

One uncompressed 16-bit CFA image in IFD 0 (PhotometricInterpretation 32803 = CFA, one strip), with the tags a
raw developer needs: the CFA layout, black and white level, ColorMatrix1 (XYZ -> camera, fitted from the
simulated camera's sensitivities) with its CalibrationIlluminant1, ForwardMatrix1 (white-balanced camera -> XYZ
D50, derived from ColorMatrix1), AsShotNeutral (the camera's response to the illuminant's white), NoiseProfile
(the exact variance of camsim's noise chain, ``noise_profile``), the sensor's name as Model and
UniqueCameraModel, and the DNG LensInfo. The EXIF tags (ExposureTime, FNumber, ISOSpeedRatings, ExifVersion,
DateTimeOriginal, FocalLength, FocalPlaneX/YResolution and their unit, LensSpecification (EXIF's LensInfo) and
LensModel) live in the EXIF IFD only, in ascending tag order, where EXIF puts them and LibRaw reads them. The only
timestamp is the configured DateTimeOriginal: the same frame gives the same bytes.
"""

import dataclasses
import io
from fractions import Fraction
from pathlib import Path

import colour
import numpy as np
import tifffile

from .cfa import pattern_array
from .spectral import channel_response

DNG_VERSION = (1, 4, 0, 0)
# LibRaw (and so rawpy, darktable, RawTherapee) refuses raw images narrower or lower than this.
MIN_SIZE_PX = 22
CFA_COLOURS = {"R": 0, "G": 1, "B": 2}
# EXIF LightSource codes (EXIF 2.3, table "LightSource") of the CIE illuminants that have one.
LIGHT_SOURCES = {"A": 17, "B": 18, "C": 19, "D55": 20, "D65": 21, "D75": 22, "D50": 23, "FL1": 12, "FL2": 14,
                 "FL3": 15, "FL7": 12, "FL11": 14}
UNKNOWN_LIGHT_SOURCE = 0
CMFS = "CIE 1931 2 Degree Standard Observer"


def xyz_to_camera_matrix(wavelengths_nm, qe, illuminant, chart="ColorChecker N Ohta"):
    """DNG ColorMatrix: 3x3 M with camera_raw = M XYZ, both for colours lit by ``illuminant``.

    Fitted by linear least squares over the chart's patches (camera R_kc = integral E rho_k w_c dlambda, XYZ with
    the CIE 1931 2 deg observer, Y of the perfect white = 1) subject to M XYZ_white = camera_white exactly, so the
    illuminant's white maps to the camera neutral; then scaled so that neutral's largest component is 1 (DNG 1.4,
    "Camera to XYZ (D50) transform": ColorMatrix maps the calibration illuminant's XYZ to reference camera space).
    """
    wavelengths_nm = np.asarray(wavelengths_nm, dtype=np.float64)
    patches = colour.SDS_COLOURCHECKERS[chart]
    reflectance = np.stack([patches[name][wavelengths_nm] for name in patches], axis=1)
    cmfs = colour.MSDS_CMFS[CMFS][wavelengths_nm]
    y_white = np.trapezoid(illuminant * cmfs[:, 1], wavelengths_nm)
    xyz = np.trapezoid((illuminant[:, None] * reflectance)[:, :, None] * cmfs[:, None, :], wavelengths_nm,
                       axis=0) / y_white
    xyz_white = np.trapezoid(illuminant[:, None] * cmfs, wavelengths_nm, axis=0) / y_white
    white = channel_response(wavelengths_nm, qe, illuminant)
    camera = channel_response(wavelengths_nm, qe, illuminant[:, None] * reflectance) / white.max()
    white = white / white.max()
    # min ||X M^T - C||^2 s.t. M xyz_white = white: per row, KKT [[X^T X, w], [w^T, 0]] [m; l] = [X^T c; white_c].
    kkt = np.block([[xyz.T @ xyz, xyz_white[:, None]], [xyz_white[None, :], np.zeros((1, 1))]])
    rhs = np.vstack([xyz.T @ camera, white[None, :]])
    return np.linalg.solve(kkt, rhs)[:3].T


def as_shot_neutral(wavelengths_nm, qe, illuminant):
    """AsShotNeutral: the camera's raw response to the illuminant's white, largest component 1 (= 1 / WB gains,
    normalised)."""
    white = channel_response(wavelengths_nm, qe, illuminant)
    return white / white.max()


def _rational(value, denominator_limit=1_000_000):
    f = Fraction(float(value)).limit_denominator(denominator_limit)
    return f.numerator, f.denominator


def _rationals(values, denominator_limit=1_000_000):
    return tuple(x for v in np.ravel(values) for x in _rational(v, denominator_limit))


def supports_pattern(pattern):
    """True for the CFA tiles this writer exports: 2x2 tiles of R, G, B (the Bayer family)."""
    if pattern is None:
        return False
    tile = pattern_array(pattern)
    return tile.shape == (2, 2) and set(tile.ravel()) <= set(CFA_COLOURS)


def check_size(shape):
    """Raise ValueError when a mosaic is too small for camera-raw readers (LibRaw needs >= 22 x 22 px)."""
    height, width = shape[:2]
    if height < MIN_SIZE_PX or width < MIN_SIZE_PX:
        raise ValueError(f"DNG: image {width}x{height} px is too small; camera-raw readers (LibRaw) need at least "
                         f"{MIN_SIZE_PX}x{MIN_SIZE_PX} px (set camera.resolution or output.dng: false)")


def write_dng(path, mosaic_uint16, pattern, black_level_dn, white_level_dn, **tags):
    """Write ``encode_dng(...)`` to ``path``."""
    data = encode_dng(mosaic_uint16, pattern, black_level_dn, white_level_dn, **tags)
    Path(path).write_bytes(data)
    return Path(path)


def write_frame(path, frame, sensor, white_level_dn, **tags):
    """A RawFrame (``sensor.model.SensorModel.expose``) as a DNG: its mosaic, black level, exposure time and ISO
    as the frame records them, and the NoiseProfile of ``sensor`` (the model that exposed it) at that ISO and
    exposure time; ``tags`` those every frame shares (``camsim.assemble.dng_tags_of``)."""
    exposure_time_s, iso = frame.metadata["exposure_time_s"], frame.metadata["iso"]
    profile = noise_profile(dataclasses.replace(sensor, iso=iso), exposure_time_s, white_level_dn)
    return write_dng(path, frame.dn, frame.cfa_pattern, frame.black_level_dn, white_level_dn,
                     exposure_time_s=exposure_time_s, iso=iso, noise_profile=profile, **tags)


# The DNG profile connection space white: D50 as DNG 1.4 chapter 6 writes it ("the XYZ D50 value of
# (0.9642, 1.0000, 0.8249)"); ForwardMatrix1 (1, 1, 1) must be this.
D50_XYZ = (0.9642, 1.0, 0.8249)
_MATRIX_DENOMINATOR = 10_000  # the colour matrices' rationals: 4 decimals, as D50_XYZ


def forward_matrix(color_matrix, camera_neutral):
    """DNG ForwardMatrix1: 3x3 F with XYZ_D50 = F c_wb for a white-balanced camera value c_wb = c / neutral.

    Derived from ColorMatrix1 M (XYZ under the calibration illuminant -> camera) and the camera neutral n of that
    illuminant, so the two tags describe the same camera: a camera value c is XYZ = M^-1 c under the illuminant,
    whose white is XYZ_w = M^-1 n; Bradford adaptation B (XYZ_w -> D50) takes it to D50, so
    F = B M^-1 diag(n). Then F (1, 1, 1) = B XYZ_w = D50 (DNG 1.4, chapter 6: "ForwardMatrix ... maps white
    balanced camera colors to XYZ D50 colors", and it maps (1, 1, 1) to the D50 white D50_XYZ).
    """
    m = np.asarray(color_matrix, dtype=np.float64)
    neutral = np.asarray(camera_neutral, dtype=np.float64)
    xyz_white = np.linalg.solve(m, neutral)
    bradford = colour.adaptation.matrix_chromatic_adaptation_VonKries(xyz_white, np.asarray(D50_XYZ), "Bradford")
    return bradford @ np.linalg.inv(m) @ np.diag(neutral)


def _forward_matrix_rationals(matrix):
    """ForwardMatrix1 as SRATIONALs over 10000 whose rows sum exactly to D50_XYZ (each row's largest entry takes
    the rounding), so a reader gets F (1, 1, 1) = D50 to the last digit."""
    q = np.rint(np.asarray(matrix, dtype=np.float64) * _MATRIX_DENOMINATOR).astype(np.int64)
    target = np.rint(np.asarray(D50_XYZ) * _MATRIX_DENOMINATOR).astype(np.int64)
    for i in range(3):
        q[i, np.argmax(np.abs(q[i]))] += target[i] - q[i].sum()
    return tuple(x for v in q.ravel() for x in (int(v), _MATRIX_DENOMINATOR))


def noise_profile(sensor, exposure_time_s, white_level_dn=None, planes=3):
    """DNG NoiseProfile (tag 51041) of one frame of ``sensor`` (``sensor.model.SensorModel``) exposed for
    ``exposure_time_s``: ``planes`` (S, O) pairs, one per CFA plane, with the noise variance of the normalised
    signal x = (DN - B) / (W - B) equal to S x + O, W the DNG's WhiteLevel (``white_level_dn``, default the
    sensor's ADC white level); None where that model cannot describe the chain (no shot noise: DNG needs S > 0).

    Exact for camsim's chain (``sensor.noise_model.simulate``): n_e ~ Poisson(mu + mu_d) with mu_d = I_d(T) t the
    dark electrons, then + row noise + read noise, x K, rounded, + B. So
    DN - B = K (n_e + r_row + r) + q with Var = K^2 (mu + mu_d) + K^2 (sigma_r^2 + sigma_row^2) + 1/12, and
    x = K (mu + mu_d) / (W - B) holds the dark signal too, hence

        S = K / (W - B),   O = (K^2 (sigma_r^2 + sigma_row^2) + 1/12) / (W - B)^2

    with K = gain_dn_per_e (DN/e-), sigma_r = read_noise_e, sigma_row = noise_model.row_noise_e (both 0 with the
    read noise off), 1/12 DN^2 the rounding (only with noise_model.quantise; exact while the noise is above about
    0.5 DN). The dark electrons' shot noise is in S x; with dark_noise off the dark mean is added without its
    noise, so O loses K^2 mu_d / (W - B)^2 (floored at 0: DNG needs O >= 0): the exposure time and temperature
    enter there. The gain is the same for every CFA plane, so every plane has the same pair. Not in the model:
    fixed-pattern noise (PRNU, DSNU, hot pixels: the same in every frame), full-well and ADC clipping.
    """
    if not sensor.shot_noise:
        return None
    k = float(sensor.gain_dn_per_e)
    white = sensor.white_level_dn if white_level_dn is None else white_level_dn
    span = float(white - sensor.black_level_dn)
    n = sensor.noise_model
    read_var_e = sensor.read_noise_e ** 2 + n.row_noise_e ** 2 if sensor.read_noise else 0.0
    offset_dn2 = k * k * read_var_e + (1.0 / 12.0 if n.quantise else 0.0)
    if not sensor.dark_noise:
        offset_dn2 -= k * k * sensor.dark_current_at_temperature_e_per_s * exposure_time_s
    scale, offset = k / span, max(offset_dn2, 0.0) / span ** 2
    return tuple(v for _ in range(planes) for v in (scale, offset))


def _check_datetime(value):
    import re
    from datetime import datetime

    if not isinstance(value, str) or not re.fullmatch(r"\d{4}:\d\d:\d\d \d\d:\d\d:\d\d", value):
        raise ValueError(f"write_dng: datetime_original must be 'YYYY:MM:DD HH:MM:SS'; got {value!r}")
    datetime.strptime(value, "%Y:%m:%d %H:%M:%S")  # a real date and time
    return value


def encode_dng(mosaic_uint16, pattern, black_level_dn, white_level_dn, *, color_matrix=None,
               calibration_illuminant="D65", as_shot_neutral=None, forward_matrix=None, exposure_time_s=None,
               f_number=None, iso=None, focal_length_mm=None, camera_model="camsim simulated camera",
               lens_model=None, lens_info=None, pixel_pitch_m=None, noise_profile=None, datetime_original=None):
    """A Bayer mosaic (uint16 [H, W], DN with the black level in it) as the bytes of an uncompressed DNG.

    pattern: a 2x2 tile of "R", "G", "B" (a Bayer name or letter array). color_matrix: 3x3 XYZ -> camera
    (``xyz_to_camera_matrix``). as_shot_neutral: camera neutral [3] (``as_shot_neutral``). forward_matrix: 3x3
    white-balanced camera -> XYZ D50 (``forward_matrix``), written with rows summing to D50_XYZ. camera_model:
    Model and UniqueCameraModel. lens_info: (min focal length mm, max focal length mm, f-number at the min, at the
    max) as DNG LensInfo and EXIF LensSpecification. pixel_pitch_m: (x, y), as EXIF FocalPlaneX/YResolution in
    pixels per centimetre. noise_profile: S, O pairs (``noise_profile``). datetime_original: 'YYYY:MM:DD HH:MM:SS'.
    """
    mosaic_uint16 = np.asarray(mosaic_uint16)
    if mosaic_uint16.dtype != np.uint16 or mosaic_uint16.ndim != 2:
        raise ValueError(f"write_dng: expected a uint16 [H, W] mosaic, got {mosaic_uint16.dtype} "
                         f"{mosaic_uint16.shape}")
    check_size(mosaic_uint16.shape)
    tile = pattern_array(pattern)
    if not supports_pattern(tile):
        raise ValueError(f"write_dng: DNG CFA export supports 2x2 tiles of R, G, B; got {tile.tolist()}")
    height, width = mosaic_uint16.shape
    tags = [
        (271, "s", 0, "camsim", True),  # Make
        (272, "s", 0, camera_model, True),  # Model
        (50706, "B", 4, DNG_VERSION, True),  # DNGVersion
        (50707, "B", 4, (1, 1, 0, 0), True),  # DNGBackwardVersion
        (50708, "s", 0, camera_model, True),  # UniqueCameraModel
        (33421, "H", 2, (2, 2), True),  # CFARepeatPatternDim
        (33422, "B", 4, tuple(CFA_COLOURS[c] for c in tile.ravel()), True),  # CFAPattern
        (50710, "B", 3, (0, 1, 2), True),  # CFAPlaneColor
        (50711, "H", 1, 1, True),  # CFALayout: rectangular
        (50713, "H", 2, (1, 1), True),  # BlackLevelRepeatDim
        (50714, "I", 1, int(black_level_dn), True),  # BlackLevel
        (50717, "I", 1, int(white_level_dn), True),  # WhiteLevel
    ]
    if color_matrix is not None:
        tags.append((50721, "2i", 9, _rationals(color_matrix, 10_000), True))  # ColorMatrix1 (SRATIONAL)
        tags.append((50778, "H", 1, LIGHT_SOURCES.get(calibration_illuminant, UNKNOWN_LIGHT_SOURCE), True))
    if as_shot_neutral is not None:
        tags.append((50728, "2I", 3, _rationals(as_shot_neutral, 10_000), True))  # AsShotNeutral
    if forward_matrix is not None:
        tags.append((50964, "2i", 9, _forward_matrix_rationals(forward_matrix), True))  # ForwardMatrix1
    if lens_info is not None:
        lens_rationals = _rationals(lens_info, 1000)
        tags.append((50736, "2I", 4, lens_rationals, True))  # LensInfo (DNG)
    if noise_profile is not None:
        tags.append((51041, "d", len(noise_profile), tuple(float(v) for v in noise_profile), True))  # NoiseProfile

    exif = []  # (tag, TIFF type, count, value bytes); EXIF 2.3 tags, written to the EXIF IFD only
    if exposure_time_s is not None:
        exif.append(_exif_entry(33434, 5, _rational(exposure_time_s)))  # ExposureTime
    if f_number is not None:
        exif.append(_exif_entry(33437, 5, _rational(f_number, 1000)))  # FNumber
    if iso is not None:
        exif.append(_exif_entry(34855, 3, (int(round(iso)),)))  # ISOSpeedRatings
    exif.append(_exif_entry(36864, 7, b"0230"))  # ExifVersion 2.30
    if datetime_original is not None:
        exif.append(_exif_entry(36867, 2, _check_datetime(datetime_original)))  # DateTimeOriginal
    if focal_length_mm is not None:
        exif.append(_exif_entry(37386, 5, _rational(focal_length_mm, 1000)))  # FocalLength
    if pixel_pitch_m is not None:
        px, py = (float(p) for p in pixel_pitch_m)
        exif.append(_exif_entry(41486, 5, _rational(0.01 / px)))  # FocalPlaneXResolution, pixels per cm
        exif.append(_exif_entry(41487, 5, _rational(0.01 / py)))  # FocalPlaneYResolution
        exif.append(_exif_entry(41488, 3, (FOCAL_PLANE_CENTIMETRES,)))  # FocalPlaneResolutionUnit
    if lens_info is not None:
        exif.append(_exif_entry(42034, 5, lens_rationals))  # LensSpecification (EXIF "LensInfo")
    if lens_model is not None:
        exif.append(_exif_entry(42036, 2, lens_model))  # LensModel

    # tifffile will not write an ExifIFD pointer (34665): write a placeholder tag that sorts into the same
    # place among IFD 0's entries and turn it into the pointer afterwards.
    tags.append((_EXIF_PLACEHOLDER, "I", 1, 0, True))
    buffer = io.BytesIO()
    with tifffile.TiffWriter(buffer, byteorder="<") as dng:
        dng.write(mosaic_uint16, photometric=32803, subfiletype=0, rowsperstrip=height, compression=None,
                  metadata=None, software=False, extratags=tags)
    return bytes(_append_exif_ifd(bytearray(buffer.getvalue()), exif))


_EXIF_PLACEHOLDER = 34666  # no TIFF/EXIF/DNG tag; between 34665 and the next IFD 0 tag present (50706)
FOCAL_PLANE_CENTIMETRES = 3  # EXIF FocalPlaneResolutionUnit: 2 inch, 3 centimetre (the only two EXIF 2.3 has)


def _exif_entry(code, type_id, value):
    """(tag, TIFF type, count, value bytes) of one EXIF entry: ASCII (2, a str, NUL-terminated), SHORT (3, ints),
    RATIONAL (5, numerator/denominator pairs) or UNDEFINED (7, bytes)."""
    import struct

    if type_id == 2:
        raw = value.encode("ascii") + b"\0"
        return code, 2, len(raw), raw
    if type_id == 7:
        return code, 7, len(value), bytes(value)
    if type_id == 3:
        return code, 3, len(value), struct.pack(f"<{len(value)}H", *value)
    return code, 5, len(value) // 2, struct.pack(f"<{len(value)}I", *value)  # RATIONAL: pairs


def _append_exif_ifd(data, exif):
    """Append an EXIF IFD holding ``exif`` (``_exif_entry`` tuples, sorted here into ascending tag order as TIFF
    requires) and point IFD 0's ExifIFD tag at it: readers such as LibRaw take ISOSpeedRatings from there only."""
    import struct

    ifd0 = struct.unpack_from("<I", data, 4)[0]
    count = struct.unpack_from("<H", data, ifd0)[0]
    entry = next(ifd0 + 2 + 12 * i for i in range(count)
                 if struct.unpack_from("<H", data, ifd0 + 2 + 12 * i)[0] == _EXIF_PLACEHOLDER)
    struct.pack_into("<H", data, entry, 34665)  # ExifIFD, type LONG, count 1: the value is the offset
    pointer_at = entry + 8
    start = len(data) + (len(data) % 2)
    entries = sorted(exif)
    ifd_size = 2 + 12 * len(entries) + 4
    payload, table = bytearray(), bytearray(struct.pack("<H", len(entries)))
    for code, type_id, n, raw in entries:
        if len(raw) <= 4:
            table += struct.pack("<HHI", code, type_id, n) + raw.ljust(4, b"\0")
        else:
            table += struct.pack("<HHII", code, type_id, n, start + ifd_size + len(payload))
            payload += raw + b"\0" * (len(raw) % 2)  # values start on a word boundary
    table += struct.pack("<I", 0)
    data += b"\0" * (start - len(data)) + table + payload
    data[pointer_at:pointer_at + 4] = struct.pack("<I", start)
    return data
