"""YAML scene description (plain dictionaries, already validated by camsim.config) -> Mitsuba scene."""
from __future__ import annotations

import numpy as np

from ..optics import spectra as spectra_math
from ..optics.boards import board_extent_m
from ..optics.targets import checkerboard_extent_m, target_to_world
from . import spectra, targets


def shape_key(index: int) -> str:
    """The Mitsuba scene-parameter prefix of target ``index`` (``{key}.to_world``)."""
    return f"target_{index}"


def shape_to_world(target: dict, time_s: float = 0.0) -> np.ndarray:
    """The 4x4 ``to_world`` of a target's Mitsuba rectangle at ``time_s``, moved by ``velocity_m_per_s`` x time."""
    if target["type"] == "checkerboard":
        extent = checkerboard_extent_m(target["inner_corners"], target["square_mm"] * 1e-3,
                                               target["margin_squares"])
    elif target["type"] in ("charuco", "aprilgrid"):
        extent = board_extent_m(target)
    else:
        w, h = target["size_m"]
        extent = (-w / 2, w / 2, -h / 2, h / 2)
    m = targets._rectangle_to_world(extent, target_to_world(target))
    m[:3, 3] += np.asarray(target.get("velocity_m_per_s", (0.0, 0.0, 0.0)), float) * time_s
    return m


def place_targets(mi, params, scene: dict, time_s: float) -> None:
    """Move the scene's moving targets to where they are at ``time_s`` (a scene-parameter update; the transform is
    made opaque, so the compiled kernels are reused). ``params`` is ``mi.traverse(scene)``."""
    import drjit as dr

    for i, target in enumerate(scene["targets"]):
        if any(target.get("velocity_m_per_s", (0.0, 0.0, 0.0))):
            key = f"{shape_key(i)}.to_world"
            transform = type(params[key])(shape_to_world(target, time_s))
            dr.make_opaque(transform)
            params[key] = transform
    params.update()


DIRECT = {"type": "direct", "emitter_samples": 1, "bsdf_samples": 0}


def integrator_spec(kind: str, max_depth: int = 8, rr_depth: int = 5) -> dict:
    """Mitsuba integrator of ``kind``: direct (one light sample per hit, exact for flat targets under a distant
    light), path or volpath (with max_depth and the Russian-roulette depth)."""
    if kind == "direct":
        return dict(DIRECT)
    return {"type": kind, "max_depth": max_depth, "rr_depth": rr_depth}


def build(mi, scene: dict, wavelengths_nm: np.ndarray, integrator: dict | None = None, user=None,
          unit_m: float = 1.0):
    """Load the Mitsuba scene for ``scene`` = {"illumination": {...} or None, "targets": [...]}, rendered by
    ``integrator`` (default ``direct``), inside the user's loaded Mitsuba scene ``user`` (``renderer.user_scene``,
    ``unit_m`` metres per scene unit) when given.

    Illumination is a directional emitter shining along the world +z axis (onto targets facing -z) whose spectral
    irradiance is the named illuminant scaled to ``illuminance_lux`` on a surface facing it. Direct lighting
    suffices for planar targets, so the ``direct`` integrator is exact here and keeps Monte Carlo noise low.
    """
    spec = {"type": "scene", "integrator": integrator or dict(DIRECT), **entries(mi, scene, wavelengths_nm)}
    if user is None:
        return mi.load_dict(spec)
    from . import user_scene

    return user_scene.composed(mi, user, {k: v for k, v in spec.items() if k not in ("type", "integrator")},
                               unit_m, spec["integrator"])


def entries(mi, scene: dict, wavelengths_nm: np.ndarray) -> dict:
    """The Mitsuba dict entries (lights and shapes, in metres) of camsim's own targets and distant light."""
    light = scene["illumination"]
    spec: dict = {}
    if light is not None and light["illuminance_lux"] > 0:
        irradiance = spectra_math.illuminant_spd(light["illuminant"], wavelengths_nm, light["illuminance_lux"])
        spec["sun"] = {"type": "directional", "direction": list(light["direction"]),
                       "irradiance": spectra.to_mitsuba(wavelengths_nm, irradiance)}
    for i, target in enumerate(scene["targets"]):
        to_world = target_to_world(target)
        if target["type"] == "checkerboard":
            spec[f"target_{i}"] = targets.checkerboard_shape(
                mi, target["inner_corners"], target["square_mm"] * 1e-3, target["margin_squares"],
                target["white_reflectance"], target["black_reflectance"], to_world, wavelengths_nm)
        elif target["type"] in ("charuco", "aprilgrid"):
            spec[f"target_{i}"] = targets.coded_board_shape(mi, target, to_world, wavelengths_nm)
        elif target["type"] == "colorchecker":
            for key, shape in targets.colorchecker_shapes(
                    mi, target["chart"], target["patch_mm"] * 1e-3, target["gap_mm"] * 1e-3,
                    target["border_mm"] * 1e-3, target["background_reflectance"], to_world,
                    wavelengths_nm).items():
                spec[f"target_{i}_{key}"] = shape
        elif target["type"] == "edge":
            spec[f"target_{i}"] = targets.edge_shape(mi, target["size_m"], target["dark_reflectance"],
                                                     target["bright_reflectance"], to_world, wavelengths_nm,
                                                     target.get("edge_angle_deg", 0.0))
        else:
            radiance = spectra_math.illuminant_spd(target["illuminant"], wavelengths_nm, target["luminance_cd_m2"])
            spec[f"target_{i}"] = targets.emitter_shape(mi, target["size_m"], radiance, to_world, wavelengths_nm)
    return spec
