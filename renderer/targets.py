"""Planar calibration targets and emitters as Mitsuba shapes (their geometry: ``camsim.optics.targets``).

The checkerboard pattern is a bitmap with one texel per square and nearest-neighbour
lookup, so edges are exact at any resolution; it blends two diffuse materials of spectral reflectance.
"""
from __future__ import annotations

import numpy as np

from ..optics import boards as board_geometry
from ..optics.targets import checkerboard_extent_m, colorchecker_extent_m, colorchecker_patch_corners
from . import spectra


def checkerboard_mask(inner_corners: tuple[int, int], margin_squares: int) -> np.ndarray:
    """1 where the board is white, one entry per square, row 0 at the board's top (smallest y).

    The square left of and above the first inner corner is black; the margin is white."""
    nx, ny = inner_corners
    m = margin_squares
    a = np.arange(-1 - m, nx + m)[None, :]
    b = np.arange(-1 - m, ny + m)[:, None]
    white = ((a + b) % 2 == 1).astype(np.float32)
    inside = (a >= -1) & (a <= nx - 1) & (b >= -1) & (b <= ny - 1)
    return np.where(inside, white, 1.0).astype(np.float32)


def _rectangle_to_world(extent, board_to_world: np.ndarray) -> np.ndarray:
    """Map Mitsuba's rectangle ([-1, 1]^2 in local xy, normal +z, uv = (x+1)/2, (1-y)/2... see below) onto the
    board extent so that its normal faces -z of the board and texel row 0 lands at the board's top."""
    x0, x1, y0, y1 = extent
    # local (x, y, z) -> board (cx + hx x, cy + hy y, -z): a reflection in z plus scale keeps +local y -> +board y
    # (Mitsuba's uv.y grows with local y, and bitmap row 0 sits at uv.y = 0: the top, smallest board y).
    local = np.diag([0.5 * (x1 - x0), 0.5 * (y1 - y0), -1.0, 1.0])
    local[:2, 3] = [0.5 * (x0 + x1), 0.5 * (y0 + y1)]
    return board_to_world @ local


def checkerboard_shape(mi, inner_corners, square_m: float, margin_squares: int, white_reflectance: float,
                       black_reflectance: float, board_to_world: np.ndarray, wavelengths_nm) -> dict:
    mask = checkerboard_mask(inner_corners, margin_squares)
    texture = {"type": "bitmap", "bitmap": mi.Bitmap(mask[:, :, None]), "raw": True,
               "filter_type": "nearest", "wrap_mode": "clamp"}
    return {
        "type": "rectangle",
        "to_world": mi.ScalarTransform4f(_rectangle_to_world(
            checkerboard_extent_m(inner_corners, square_m, margin_squares), board_to_world)),
        "bsdf": {"type": "blendbsdf", "weight": texture,
                 "bsdf_0": {"type": "diffuse", "reflectance": spectra.to_mitsuba(wavelengths_nm, black_reflectance)},
                 "bsdf_1": {"type": "diffuse", "reflectance": spectra.to_mitsuba(wavelengths_nm, white_reflectance)}},
    }


def emitter_shape(mi, size_m: tuple[float, float], radiance_spd: np.ndarray, board_to_world: np.ndarray,
                  wavelengths_nm) -> dict:
    """A uniform Lambertian emitter of spectral radiance ``radiance_spd`` (W m^-2 sr^-1 nm^-1), centred on the
    origin of its frame and facing -z."""
    w, h = size_m
    return {
        "type": "rectangle",
        "to_world": mi.ScalarTransform4f(_rectangle_to_world((-w / 2, w / 2, -h / 2, h / 2), board_to_world)),
        "bsdf": {"type": "diffuse", "reflectance": spectra.to_mitsuba(wavelengths_nm, 0.0)},
        "emitter": {"type": "area", "radiance": spectra.to_mitsuba(wavelengths_nm, radiance_spd)},
    }


def colorchecker_shapes(mi, chart: str, patch_m: float, gap_m: float, border_m: float,
                        background_reflectance: float, board_to_world: np.ndarray, wavelengths_nm) -> dict:
    """The 24-patch ColorChecker: a diffuse board of flat reflectance and one diffuse rectangle per patch with the
    patch's spectral reflectance from ``colour.SDS_COLOURCHECKERS[chart]`` (tabulated at 5 or 10 nm, linearly
    interpolated onto the render grid, held constant beyond its ends). Patches sit 0.1 mm in front of the board."""
    import colour

    patches = colour.SDS_COLOURCHECKERS[chart]
    shapes = {"board": {
        "type": "rectangle",
        "to_world": mi.ScalarTransform4f(_rectangle_to_world(
            colorchecker_extent_m(patch_m, gap_m, border_m), board_to_world)),
        "bsdf": {"type": "diffuse", "reflectance": spectra.to_mitsuba(wavelengths_nm, background_reflectance)}}}
    lift = np.eye(4)
    lift[2, 3] = -1e-4  # towards the camera (-z of the chart frame)
    corners = colorchecker_patch_corners(patch_m, gap_m)
    for k, name in enumerate(patches):
        sd = patches[name].copy()
        sd.interpolator = colour.LinearInterpolator
        sd.extrapolator_kwargs = {"method": "Constant"}
        x0, y0 = corners[k, 0, :2]
        x1, y1 = corners[k, 2, :2]
        shapes[f"patch_{k:02d}"] = {
            "type": "rectangle",
            "to_world": mi.ScalarTransform4f(_rectangle_to_world((x0, x1, y0, y1), board_to_world @ lift)),
            "bsdf": {"type": "diffuse", "reflectance": spectra.to_mitsuba(
                wavelengths_nm, np.asarray(sd[np.asarray(wavelengths_nm, float)], float))}}
    return shapes


def edge_shape(mi, size_m: tuple[float, float], dark_reflectance: float, bright_reflectance: float,
               board_to_world: np.ndarray, wavelengths_nm, edge_angle_deg: float = 0.0) -> dict:
    """A straight reflectance edge: a ``size_m`` rectangle centred on its frame's origin, facing -z, dark on the
    side x < y tan(alpha) and bright on the other, alpha = ``edge_angle_deg`` (the edge passes through the origin
    at alpha from the frame's y axis; the rectangle itself stays axis-aligned). Two texels with nearest lookup
    keep the edge exact; the slant is a shear of the texture coordinates, u' = u - tan(alpha) (h / w) (v - 1/2)."""
    w, h = size_m
    mask = np.array([[[0.0], [1.0]], [[0.0], [1.0]]], dtype=np.float32)  # two rows (see below), dark | bright
    k = np.tan(np.radians(edge_angle_deg)) * h / w
    texture = {"type": "bitmap", "bitmap": mi.Bitmap(mask), "raw": True, "filter_type": "nearest",
               "wrap_mode": "clamp", "to_uv": mi.ScalarTransform3f([[1.0, -k, 0.5 * k], [0, 1, 0], [0, 0, 1]])}
    return {
        "type": "rectangle",
        "to_world": mi.ScalarTransform4f(_rectangle_to_world((-w / 2, w / 2, -h / 2, h / 2), board_to_world)),
        "bsdf": {"type": "blendbsdf", "weight": texture,
                 "bsdf_0": {"type": "diffuse", "reflectance": spectra.to_mitsuba(wavelengths_nm, dark_reflectance)},
                 "bsdf_1": {"type": "diffuse", "reflectance": spectra.to_mitsuba(wavelengths_nm, bright_reflectance)}},
    }


# --- coded boards (geometry: camsim.optics.boards) ------------------------------------------------------------

def _marker_cells(dictionary: str, marker_id: int) -> np.ndarray:
    """(bits + 2)^2 cells of an ArUco/AprilTag marker, 1 white, 0 black, one-cell black border: OpenCV's own
    drawing (generateImageMarker at one pixel per cell, which is exact)."""
    import cv2

    d = cv2.aruco.getPredefinedDictionary(getattr(cv2.aruco, dictionary))
    cells = d.markerSize + 2
    return (cv2.aruco.generateImageMarker(d, int(marker_id), cells, borderBits=1) > 127).astype(np.float32)


def charuco_mask(target: dict) -> np.ndarray:
    """Texture of a ChArUco board (1 white), row 0 at the board's top, one texel of ``boards.board_texel_m``:
    squares black where column + row is even, marker k (id first_id + k) centred in the k-th white square."""
    nx, ny = target["squares"]
    bits = board_geometry.ARUCO_DICTIONARIES[target["dictionary"]][0]
    k = int(round(target["square_mm"] * 1e-3 / board_geometry.board_texel_m(target)))
    a = np.arange(nx * k)[None, :] // k
    b = np.arange(ny * k)[:, None] // k
    mask = ((a + b) % 2 == 1).astype(np.float32)
    marker_tx = int(round(k * target["marker_mm"] / target["square_mm"]))
    cell_tx = marker_tx // (bits + 2)
    off = (k - marker_tx) // 2
    for n, (col, row) in enumerate(board_geometry.charuco_white_squares((nx, ny))):
        cells = _marker_cells(target["dictionary"], target["first_id"] + n)
        y0, x0 = row * k + off, col * k + off
        mask[y0:y0 + marker_tx, x0:x0 + marker_tx] = np.kron(cells, np.ones((cell_tx, cell_tx), np.float32))
    m = board_geometry.drawn_margin_texels(target)
    return np.pad(mask, m, constant_values=1.0)


def aprilgrid_mask(target: dict) -> np.ndarray:
    """Texture of a Kalibr AprilGrid (1 white), row 0 at the board's top (-y, Kalibr's top): tag i (id
    first_id + i) at tag column i mod C, tag row i div C counted from the bottom, each AprilTag 36h11 upright;
    with ``corner_squares`` Kalibr's black squares of side g in the gaps' crossings and around the outside."""
    cols, rows = target["tags"]
    k = board_geometry.aprilgrid_texels_per_cell(target["tag_spacing"])
    tag_tx = board_geometry.APRILTAG_CELLS * k
    gap_tx = int(round(target["tag_spacing"] * tag_tx))
    pitch = tag_tx + gap_tx
    pad = gap_tx if target.get("corner_squares", False) else 0
    w, h = cols * pitch - gap_tx + 2 * pad, rows * pitch - gap_tx + 2 * pad
    mask = np.ones((h, w), np.float32)
    for i in range(cols * rows):
        cells = _marker_cells(board_geometry.APRILGRID_DICTIONARY, target["first_id"] + i)
        y0, x0 = pad + (rows - 1 - i // cols) * pitch, pad + (i % cols) * pitch
        mask[y0:y0 + tag_tx, x0:x0 + tag_tx] = np.kron(cells, np.ones((k, k), np.float32))
    if pad:
        for r in range(rows + 1):
            for c in range(cols + 1):
                mask[r * pitch:r * pitch + gap_tx, c * pitch:c * pitch + gap_tx] = 0.0
    m = board_geometry.drawn_margin_texels(target)
    return np.pad(mask, m, constant_values=1.0)


def coded_board_shape(mi, target: dict, board_to_world: np.ndarray, wavelengths_nm) -> dict:
    """A ChArUco or AprilGrid board: one rectangle over ``boards.board_extent_m`` with the binary texture
    (nearest lookup, exact edges) blending the black and the white diffuse reflectance."""
    mask = charuco_mask(target) if target["type"] == "charuco" else aprilgrid_mask(target)
    texture = {"type": "bitmap", "bitmap": mi.Bitmap(mask[:, :, None]), "raw": True,
               "filter_type": "nearest", "wrap_mode": "clamp"}
    return {
        "type": "rectangle",
        "to_world": mi.ScalarTransform4f(_rectangle_to_world(board_geometry.board_extent_m(target),
                                                             board_to_world)),
        "bsdf": {"type": "blendbsdf", "weight": texture,
                 "bsdf_0": {"type": "diffuse", "reflectance": spectra.to_mitsuba(
                     wavelengths_nm, target["black_reflectance"])},
                 "bsdf_1": {"type": "diffuse", "reflectance": spectra.to_mitsuba(
                     wavelengths_nm, target["white_reflectance"])}},
    }
