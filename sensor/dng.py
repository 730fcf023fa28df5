"""Raw mosaics as Adobe DNG files (DNG Specification 1.4), written with tifffile, read by any camera-raw reader.

One uncompressed 16-bit CFA image in IFD 0 (PhotometricInterpretation 32803 = CFA, one strip), with the tags a
raw developer needs: the CFA layout, black and white level, ColorMatrix1 (XYZ -> camera, fitted from the
simulated camera's sensitivities) with its CalibrationIlluminant1, AsShotNeutral (the camera's response to the
illuminant's white) and the EXIF exposure settings (ExposureTime, FNumber, ISOSpeedRatings, FocalLength), which
DNG allows in IFD 0. No timestamps: the same frame gives the same bytes.
"""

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


def encode_dng(mosaic_uint16, pattern, black_level_dn, white_level_dn, *, color_matrix=None,
              calibration_illuminant="D65", as_shot_neutral=None, exposure_time_s=None, f_number=None, iso=None,
              focal_length_mm=None, camera_model="camsim simulated camera"):
    """A Bayer mosaic (uint16 [H, W], DN with the black level in it) as the bytes of an uncompressed DNG.

    pattern: a 2x2 tile of "R", "G", "B" (a Bayer name or letter array). color_matrix: 3x3 XYZ -> camera
    (``xyz_to_camera_matrix``). as_shot_neutral: camera neutral [3] (``as_shot_neutral``).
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
    if exposure_time_s is not None:
        tags.append((33434, "2I", 1, _rational(exposure_time_s), True))  # ExposureTime
    if f_number is not None:
        tags.append((33437, "2I", 1, _rational(f_number, 1000), True))  # FNumber
    if iso is not None:
        tags.append((34855, "H", 1, int(round(iso)), True))  # ISOSpeedRatings
    if focal_length_mm is not None:
        tags.append((37386, "2I", 1, _rational(focal_length_mm, 1000), True))  # FocalLength

    exif = [t for t in tags if t[0] in EXIF_TAGS]
    if exif:
        # tifffile will not write an ExifIFD pointer (34665): write a placeholder tag that sorts into the same
        # place among IFD 0's entries and turn it into the pointer afterwards.
        tags.append((_EXIF_PLACEHOLDER, "I", 1, 0, True))
    buffer = io.BytesIO()
    with tifffile.TiffWriter(buffer, byteorder="<") as dng:
        dng.write(mosaic_uint16, photometric=32803, subfiletype=0, rowsperstrip=height, compression=None,
                  metadata=None, software=False, extratags=tags)
    data = bytearray(buffer.getvalue())
    if exif:
        data = _append_exif_ifd(data, exif)
    return bytes(data)


_EXIF_PLACEHOLDER = 34666  # no TIFF/EXIF/DNG tag; between 34665 and the next tag present (34855)
EXIF_TAGS = (33434, 33437, 34855, 37386)  # ExposureTime, FNumber, ISOSpeedRatings, FocalLength
_TIFF_TYPES = {"H": (3, "<H", 2), "2I": (5, "<II", 8)}


def _append_exif_ifd(data, exif):
    """Append an EXIF IFD holding ``exif`` (tifffile extratag tuples) plus ExifVersion 0230, and point IFD 0's
    ExifIFD tag at it: readers such as LibRaw take ISOSpeedRatings from there only."""
    import struct

    ifd0 = struct.unpack_from("<I", data, 4)[0]
    count = struct.unpack_from("<H", data, ifd0)[0]
    entry = next(ifd0 + 2 + 12 * i for i in range(count)
                 if struct.unpack_from("<H", data, ifd0 + 2 + 12 * i)[0] == _EXIF_PLACEHOLDER)
    struct.pack_into("<H", data, entry, 34665)  # ExifIFD, type LONG, count 1: the value is the offset
    pointer_at = entry + 8
    start = len(data) + (len(data) % 2)
    entries = sorted(exif) + [(36864, "B", 4, b"0230", True)]
    ifd_size = 2 + 12 * len(entries) + 4
    payload, table = bytearray(), bytearray(struct.pack("<H", len(entries)))
    for code, dtype, count, value, _ in entries:
        if dtype == "B":  # ExifVersion: UNDEFINED, 4 bytes inline
            table += struct.pack("<HHI", code, 7, 4) + bytes(value)
            continue
        type_id, fmt, size = _TIFF_TYPES[dtype]
        if size <= 4:
            table += struct.pack("<HHI", code, type_id, 1) + struct.pack(fmt, value).ljust(4, b"\0")
        else:
            table += struct.pack("<HHII", code, type_id, 1, start + ifd_size + len(payload))
            payload += struct.pack(fmt, *value)
    table += struct.pack("<I", 0)
    data += b"\0" * (start - len(data)) + table + payload
    data[pointer_at:pointer_at + 4] = struct.pack("<I", start)
    return data
