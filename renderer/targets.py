"""Planar calibration targets and emitters as Mitsuba shapes (their geometry: ``camsim.optics.targets``).

The checkerboard pattern is a bitmap with one texel per square and nearest-neighbour
lookup, so edges are exact at any resolution; it blends two diffuse materials of spectral reflectance.
"""
from __future__ import annotations

import numpy as np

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
