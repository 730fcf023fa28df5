"""YAML scene description (plain dictionaries, already validated by camsim.config) -> Mitsuba scene."""
from __future__ import annotations

import numpy as np

from . import pose, spectra, targets


def target_to_world(target: dict) -> np.ndarray:
    """4x4 placement of a target's own frame in the world (``position_m``, ``rotation_deg`` about x, y, z)."""
    m = np.eye(4)
    m[:3, :3] = pose.rotation_from_euler_deg(*target.get("rotation_deg", (0.0, 0.0, 0.0)))
    m[:3, 3] = target.get("position_m", (0.0, 0.0, 0.0))
    return m


def target_points_world(target: dict) -> np.ndarray | None:
    """World positions of a checkerboard's inner corners (None for targets without corners)."""
    if target["type"] != "checkerboard":
        return None
    pts = targets.object_points(target["inner_corners"], target["square_mm"] * 1e-3)
    m = target_to_world(target)
    return pts @ m[:3, :3].T + m[:3, 3]


def colorchecker_patches_world(target: dict) -> np.ndarray:
    """[24, 4, 3] world positions of each ColorChecker patch's corners (targets.colorchecker_patch_corners)."""
    corners = targets.colorchecker_patch_corners(target["patch_mm"] * 1e-3, target["gap_mm"] * 1e-3)
    m = target_to_world(target)
    return corners @ m[:3, :3].T + m[:3, 3]


def target_outline_world(target: dict, pattern_only: bool = False) -> np.ndarray:
    """The four corners of a target's printed or emitting area in world coordinates (for visibility checks);
    ``pattern_only``: a checkerboard's squares without the white margin."""
    if target["type"] == "checkerboard":
        x0, x1, y0, y1 = targets.checkerboard_extent_m(target["inner_corners"], target["square_mm"] * 1e-3,
                                                       0 if pattern_only else target["margin_squares"])
    elif target["type"] == "colorchecker":
        x0, x1, y0, y1 = targets.colorchecker_extent_m(target["patch_mm"] * 1e-3, target["gap_mm"] * 1e-3,
                                                       0.0 if pattern_only else target["border_mm"] * 1e-3)
    else:
        w, h = target["size_m"]
        x0, x1, y0, y1 = -w / 2, w / 2, -h / 2, h / 2
    pts = np.array([[x0, y0, 0], [x1, y0, 0], [x1, y1, 0], [x0, y1, 0]], float)
    m = target_to_world(target)
    return pts @ m[:3, :3].T + m[:3, 3]


def build(mi, scene: dict, wavelengths_nm: np.ndarray):
    """Load the Mitsuba scene for ``scene`` = {"illumination": {...}, "targets": [...]}.

    Illumination is a directional emitter shining along the world +z axis (onto targets facing -z) whose spectral
    irradiance is the named illuminant scaled to ``illuminance_lux`` on a surface facing it. Direct lighting
    suffices for planar targets, so the ``direct`` integrator is exact here and keeps Monte Carlo noise low.
    """
    light = scene["illumination"]
    spec: dict = {"type": "scene", "integrator": {"type": "direct", "emitter_samples": 1, "bsdf_samples": 0}}
    if light["illuminance_lux"] > 0:
        irradiance = spectra.illuminant_spd(light["illuminant"], wavelengths_nm, light["illuminance_lux"])
        spec["sun"] = {"type": "directional", "direction": list(light["direction"]),
                       "irradiance": spectra.to_mitsuba(wavelengths_nm, irradiance)}
    for i, target in enumerate(scene["targets"]):
        to_world = target_to_world(target)
        if target["type"] == "checkerboard":
            spec[f"target_{i}"] = targets.checkerboard_shape(
                mi, target["inner_corners"], target["square_mm"] * 1e-3, target["margin_squares"],
                target["white_reflectance"], target["black_reflectance"], to_world, wavelengths_nm)
        elif target["type"] == "colorchecker":
            for key, shape in targets.colorchecker_shapes(
                    mi, target["chart"], target["patch_mm"] * 1e-3, target["gap_mm"] * 1e-3,
                    target["border_mm"] * 1e-3, target["background_reflectance"], to_world,
                    wavelengths_nm).items():
                spec[f"target_{i}_{key}"] = shape
        else:
            radiance = spectra.illuminant_spd(target["illuminant"], wavelengths_nm, target["luminance_cd_m2"])
            spec[f"target_{i}"] = targets.emitter_shape(mi, target["size_m"], radiance, to_world, wavelengths_nm)
    return mi.load_dict(spec)
