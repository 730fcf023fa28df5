"""The checks of an assembly before anything renders (``camsim.assemble.assemble`` runs them): views that see no
target or not the whole board to calibrate (a ConfigError below MIN_CALIBRATION_VIEWS such views), and the
exposure of the brightest surface on the axis against the full well, the ADC's top code and the read noise. Each
returns warnings located at their config key.
"""
from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

from camsim.optics import poses, projection, spectra
from camsim.optics import targets as target_geometry
from camsim.optics.thin_lens import ThinLensCamera

from . import config as cfgmod

if TYPE_CHECKING:
    from .assemble import Assembly, ConfigView

MIN_CALIBRATION_VIEWS = 3


def _in_view(lens: ThinLensCamera, view: ConfigView, outline: np.ndarray) -> bool:
    """Whether any part of a target's outline (four corners, in front of the lens) reaches the image: the corners'
    bounding box in pixels overlaps it (a coarse test; it never misses a target that is in view)."""
    uv, z = projection.project_lens(lens, view.R, view.t, outline)
    if not np.all(z > lens.focal_length_m):
        return bool(np.any(z > lens.focal_length_m))  # reaches behind the lens: may be in view
    (w, h), lo, hi = lens.resolution, uv.min(axis=0), uv.max(axis=0)
    return bool(lo[0] <= w - 0.5 and lo[1] <= h - 0.5 and hi[0] >= -0.5 and hi[1] >= -0.5)


def check_views(asm: Assembly) -> list[str]:
    """Warnings for views that see no target at all, and, when calibrating, for views that do not show the whole
    board, with a ConfigError when fewer than MIN_CALIBRATION_VIEWS do."""
    cfg, lens = asm.cfg, asm.lens
    outlines = [target_geometry.target_outline_world(t.model_dump()) for t in cfg.targets]
    # In a scene a view sees the scene even where it sees no target.
    empty = [] if cfg.scene is not None else [v for v in asm.views if not any(_in_view(lens, v, o)
                                                                              for o in outlines)]
    warnings = [cfg.locate(v.key, f"view {v.name!r} sees no target (its image is black)") for v in empty]
    if not asm.calibrates:
        return warnings
    if cfg.calibration.per_channel and "G" not in asm.sensor.channel_names:
        raise cfg.error(("calibration", "per_channel"), "calibrates the R, G and B planes against G: it needs a "
                        f"colour sensor; this one has {', '.join(asm.sensor.channel_names)}")
    board = asm.board.model_dump()
    outline = target_geometry.target_outline_world(board, pattern_only=True)
    normal = target_geometry.face_normal_world(board)
    (w, h), out, seen, reasons = lens.resolution, [], [], []
    for v in asm.views:
        centre = poses.camera_center(v.R, v.t)
        uv, z = projection.project_lens(lens, v.R, v.t, outline)
        if np.dot(centre - outline.mean(axis=0), normal) <= 0:
            why = "sees the board from behind (its printed face looks away)"
        elif np.any(z <= lens.focal_length_m) or not np.all((uv >= 0) & (uv <= [w - 1, h - 1])):
            why = "does not show the whole board (its squares leave the image)"
        else:
            seen.append(v.name)
            continue
        out.append(cfg.locate(v.key, f"view {v.name!r} {why}; calibration skips it"))
        reasons.append(f"{v.name} {why}")
    if len(seen) < MIN_CALIBRATION_VIEWS:
        why = "" if not reasons else f"{reasons[0]}" + (f"; and {len(reasons) - 1} more" if len(reasons) > 1 else "")
        raise cfg.error(("views",), f"calibration needs the whole board in at least {MIN_CALIBRATION_VIEWS} views; "
                        f"{len(seen)} of {len(asm.views)} show it ({why + '; ' if why else ''}set calibration.enabled: "
                        "false to render without calibrating)")
    return warnings + out


def _brightest_radiance(cfg: cfgmod.Config, wavelengths: np.ndarray):
    """(spectral radiance [n_wl] W m^-2 sr^-1 nm^-1 of the brightest surface, its key) over the targets: a white
    square, patch or bright half under the light (at its incidence on the target), or an emitter."""
    import colour

    best, key, best_y = None, None, -1.0
    light = cfg.illumination
    irradiance = spectra.illuminant_spd(light.illuminant, wavelengths, light.illuminance_lux) \
        if light.illuminance_lux > 0 else None
    d = np.asarray(light.direction, float) / np.linalg.norm(light.direction)
    for i, t in enumerate(cfg.targets):
        if t.type == "emitter":
            radiance = spectra.illuminant_spd(t.illuminant, wavelengths, t.luminance_cd_m2)
        elif irradiance is None:
            continue
        else:
            cos_i = max(0.0, -float(d @ target_geometry.face_normal_world(t.model_dump())))
            if t.type in ("checkerboard", "charuco", "aprilgrid"):
                rho = np.full_like(wavelengths, t.white_reflectance)
            elif t.type == "edge":
                rho = np.full_like(wavelengths, t.bright_reflectance)
            else:
                patches = colour.SDS_COLOURCHECKERS[t.chart]
                rho = np.max([np.asarray(patches[n][wavelengths], float) for n in patches], axis=0)
            radiance = rho * irradiance * cos_i / math.pi
        y = float(np.trapezoid(radiance, wavelengths))
        if y > best_y:
            best, key, best_y = radiance, ("targets", i), y
    return best, key


def check_exposure(asm: Assembly) -> list[str]:
    """Warnings when the brightest surface, seen on the axis (cos^4 = 1), collects more than the full well or the
    ADC's top code at the configured exposure, or less than ten times the read noise (auto exposure chooses its
    own time: no check), and when nothing is lit; a ConfigError when the board to calibrate gets no light."""
    cfg, lens, sensor, colour = asm.cfg, asm.lens, asm.sensor, asm.colour
    if cfg.scene is not None:
        return []  # a scene's light is known once it renders: each view's exposure.json gives its clipping
    radiance, key = _brightest_radiance(cfg, colour.wavelengths)
    if radiance is None or not np.trapezoid(radiance, colour.wavelengths) > 0:
        if asm.calibrates:
            raise cfg.error(("illumination",), "no light reaches the checkerboard (illuminance_lux is 0, or the "
                            "light falls on its back) and nothing emits: calibration would find no board")
        return [cfg.locate(("illumination",), "nothing in the scene is lit or emits: every image is black")]
    if cfg.sensor.auto_exposure is not None:
        return []
    band = np.trapezoid(radiance[:, None] * colour.band_weights, colour.wavelengths, axis=0)
    from camsim.sensor import radiometry

    electrons = float(radiometry.mean_electrons(band, colour.band_scale, lens.irradiance_factor,
                                                radiometry.pixel_area_m2(*lens.pixel_pitch_m),
                                                cfg.sensor.exposure_time_s).max())
    electrons += sensor.dark_current_at_temperature_e_per_s * cfg.sensor.exposure_time_s
    limit = min(sensor.full_well_e, (sensor.white_level_dn - sensor.black_level_dn) / sensor.gain_dn_per_e)
    noise_e = max(sensor.read_noise_e if sensor.read_noise else 0.0, 1.0)
    if electrons < 10 * noise_e:
        return [cfg.locate(("sensor", "exposure_time_s"),
                           f"the brightest target (targets[{key[1]}]) collects only {electrons:.3g} e- on the axis, "
                           f"less than 10 times the {noise_e:g} e- read noise: the images are mostly noise")]
    if electrons < limit:
        return []
    what = "full well" if limit == sensor.full_well_e else "ADC's top code"
    return [cfg.locate(("sensor", "exposure_time_s"),
                       f"the brightest target (targets[{key[1]}]) collects {electrons:.0f} e- on the axis, "
                       f"{100 * electrons / limit:.0f} % of the {what} ({limit:.0f} e-): it clips (shorten the "
                       "exposure, stop down or lower the ISO)")]
