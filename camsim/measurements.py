"""What a run measures in its own images besides the geometric calibration (``measurements.json``, per view; the
metrics ``camsim sweep`` collects), each next to what the camera's model predicts:

- **SNR** of every uniform emitter target, on the raw mosaic's green photosites inside the patch (clear of its
  edge over the whole exposure). One frame gives the total noise, temporal and fixed-pattern: the noise is the
  spread of DN - K mu_e about the frame's own expectation (K the conversion gain, mu_e the expected electrons of
  each photosite from the render, so the lens falloff across the patch is not counted as noise), the signal the
  mean DN above black and dark. Predicted by EMVA 1288's total SNR,
  mu_e / sqrt(sigma_d^2 + sigma_q^2 / K^2 + mu_e + DSNU^2 + PRNU^2 mu_e^2), with sigma_d^2 = read^2 + row^2 +
  mu_dark and the sensor's pixel, row and column DSNU and PRNU added in quadrature (hot pixels left out: a
  patch with one reads noisier than predicted).
- **Blur and MTF50** of every edge target: the blur-circle diameter by the disc-ESF fit (``calibrate.blur``) and
  the slanted-edge MTF (``calibrate.mtf``, ISO 12233) on the white-balanced raw mosaic (a full-resolution gray
  image of grey targets, without the demosaicing low-pass), against the thin lens's c = A d1 |1/z - 1/s|.
- **Delta E 2000** of a ColorChecker: the patches of the developed image (the pipeline's linear sRGB output,
  corrected for the cos^4 falloff the truth's K gives, and scaled so the white patch's Y matches its truth)
  against the truth: the XYZ of each patch's rendered reflectance under the scene's illuminant, adapted to D65
  (``sensor.isp.chart_colours``, the colours the sensitivities' CCM aims at); mean and worst patch.
"""
from __future__ import annotations

import math

import numpy as np

from . import config as cfgmod

# The central share of each ColorChecker patch that is measured (clear of its blurred edges).
PATCH_SHRINK = 0.6


def project_points(lens, R, t, pts):
    """Pixels of world points through the lens, distortion included (camsim.optics.projection)."""
    from camsim.optics.projection import project

    return project(lens.K, lens.distortion, R, t, pts)[0]


def target_at(target: dict, time_s: float, pts):
    return pts + np.asarray(target["velocity_m_per_s"]) * time_s


def patch_pixels(cfg, lens, R, t, target: dict, exposure_time_s: float, margin_px: float):
    """(rows, cols) slices of the patch interior that stays inside the patch over the whole exposure."""
    from camsim.optics.targets import target_outline_world

    from . import keys

    outline = target_outline_world(target)
    cam_motion = keys.camera_motion_of(cfg, R, t, exposure_time_s)
    span = keys.shutter_of(cfg, exposure_time_s).frame_span_s
    boxes = [project_points(lens, *cam_motion.pose_at(R, t, s), target_at(target, s, outline)) for s in (0.0, span)]
    lo = np.max([b.min(axis=0) for b in boxes], axis=0) + margin_px
    hi = np.min([b.max(axis=0) for b in boxes], axis=0) - margin_px
    w, h = lens.resolution
    c0, r0 = np.maximum(np.ceil(lo), 0).astype(int)
    c1, r1 = np.minimum(np.floor(hi), [w - 1, h - 1]).astype(int)
    if c1 - c0 < 4 or r1 - r0 < 4:
        raise cfg.error(("study", "flat_patches"), "a flat patch is too small (or moves too far) to measure")
    return slice(r0, r1 + 1), slice(c0, c1 + 1)


def raw_gray(frame, wb_gains) -> np.ndarray:
    """The raw mosaic normalised to [0, 1] and white balanced (``wb_gains`` None: as it is) [H, W]: for grey
    targets every photosite then reads the same scene value."""
    from camsim.sensor import isp

    gray = isp.normalise_raw(frame.dn, frame.black_level_dn, frame.white_level_dn)
    if wb_gains is not None:
        gray = isp.apply_white_balance(gray, wb_gains, frame.cfa_pattern, frame.channel_names)
    return gray.mean(axis=2) if gray.ndim == 3 else gray


def edge_region(lens, R, t, outline_world, margin_px: float, max_rows: int = 128):
    """Pixel slice (rows, cols) inside a target's projected outline, at least ``margin_px`` from its border over
    at most ``max_rows`` rows around its middle (they hold every sub-pixel phase of a few-degree edge many times
    over); None if that leaves too little."""
    import cv2

    uv = project_points(lens, R, t, outline_world)
    w, h = lens.resolution
    mask = np.zeros((h, w), np.uint8)
    cv2.fillPoly(mask, [np.round(uv * 16).astype(np.int32)], 1, lineType=cv2.LINE_8, shift=4)
    m = int(math.ceil(margin_px))
    mask = cv2.erode(mask, np.ones((2 * m + 1, 2 * m + 1), np.uint8), borderValue=1)
    rows_in = np.nonzero(mask.any(axis=1))[0]
    if rows_in.size < 16:
        return None
    mid = int(0.5 * (rows_in[0] + rows_in[-1]))
    r0, r1 = max(rows_in[0], mid - max_rows // 2), min(rows_in[-1], mid + max_rows // 2)
    cols = np.nonzero(mask[r0:r1 + 1].all(axis=0))[0]
    if cols.size < 16:
        return None
    runs = np.split(cols, np.nonzero(np.diff(cols) > 1)[0] + 1)
    run = max(runs, key=len)
    if run.size < 16:
        return None
    return slice(r0, r1 + 1), slice(run[0], run[-1] + 1)


def edge_metrics(gray, region, pitch_um: float) -> dict | None:
    """Blur-circle diameter (disc ESF) and slanted-edge MTF of ``gray[region]``; None when it cannot be fitted."""
    from camsim.calibrate import blur, mtf

    if region is None:
        return None
    patch = gray[region]
    try:
        b = blur.blur_diameter(patch)
        m = mtf.slanted_edge_mtf(patch, pixel_pitch_um=pitch_um)
    except ValueError:
        return None
    return {"blur_px": b.diameter_px, "high": b.high, "mtf50_cy_px": m.mtf50_cy_px, "mtf50_lp_mm": m.mtf50_lp_mm,
            "mtf_half_nyquist": m.mtf_half_nyquist}


def predicted_snr(sensor, mu_e: float, dark_e: float) -> float:
    """EMVA 1288's total SNR of a photosite collecting ``mu_e`` signal and ``dark_e`` dark electrons (module
    docstring), with the sensor's noise switches: a noise switched off adds no variance."""
    from camsim.calibrate.emva1288 import QUANTISATION_VAR_DN2

    fpn, k = sensor.noise_model, sensor.gain_dn_per_e
    var = ((mu_e if sensor.shot_noise else 0.0) + (dark_e if sensor.dark_noise else 0.0)
           + (sensor.read_noise_e ** 2 if sensor.read_noise else 0.0) + fpn.row_noise_e ** 2
           + QUANTISATION_VAR_DN2 / k ** 2 + fpn.dsnu_pixel_e ** 2 + fpn.dsnu_row_e ** 2 + fpn.dsnu_column_e ** 2
           + (fpn.prnu_pixel ** 2 + fpn.prnu_row ** 2 + fpn.prnu_column ** 2) * mu_e ** 2)
    return mu_e / math.sqrt(var)


def green_plane(frame, sensor, lens, integrals, band_scale, exposure_time_s: float):
    """(DN [H, W], expected signal electrons [H, W], photosites of the measured channel [H, W] bool): the green
    photosites of a mosaic, or a sensor without one (mono, three-chip, stacked) its green (or only) plane."""
    from camsim.sensor.cfa import channel_index_map, mosaic

    from .capture import channel_rate_e_per_s

    names = list(sensor.channel_names)
    channel = names.index("G") if "G" in names else 0
    rate = channel_rate_e_per_s(sensor, lens, integrals, band_scale)
    if sensor.cfa_pattern is None:
        dn = frame.dn[..., channel] if frame.dn.ndim == 3 else frame.dn
        return dn, rate[..., channel] * exposure_time_s, np.ones(dn.shape, bool)
    sel = channel_index_map(sensor.cfa_pattern, frame.dn.shape, sensor.channel_names) == channel
    return frame.dn, mosaic(rate, sensor.cfa_pattern, sensor.channel_names) * exposure_time_s, sel


def patch_snr(frame, sensor, plane, rows: slice, cols: slice) -> dict:
    """Measured and predicted SNR of one frame's photosites of ``plane`` (``green_plane``) in a patch (module
    docstring); NaN when any of them clips."""
    dn_all, expected_e, sel_all = plane
    dn = dn_all[rows, cols].astype(np.float64)
    sel = sel_all[rows, cols]
    k, dark = frame.gain_dn_per_e, frame.metadata["dark_mean_e"]
    mu = expected_e[rows, cols][sel].astype(np.float64)
    signal_dn = dn[sel] - frame.black_level_dn - k * dark
    out = {"pixels": int(sel.sum()), "signal_e": float(mu.mean())}
    if (dn[sel] >= frame.white_level_dn).any() or (mu + dark >= sensor.full_well_e).any():
        return out | {"snr_measured": math.nan, "snr_predicted": math.nan}
    noise_dn = float(np.std(signal_dn - k * mu, ddof=1))
    return out | {"snr_measured": float(signal_dn.mean() / noise_dn) if noise_dn > 0 else math.inf,
                  "snr_predicted": predicted_snr(sensor, float(mu.mean()), dark)}


def chart_delta_e(linear_rgb: np.ndarray, polygons, K, truth_xyz: np.ndarray, names) -> dict:
    """Delta E 2000 of the ColorChecker in the pipeline's linear output against the patches' true XYZ (D65, the
    perfect white Y = 1; module docstring)."""
    from camsim.calibrate import colour as cc
    from camsim.optics.thin_lens import cos4_falloff

    rgb = np.asarray(linear_rgb, np.float64)
    rgb = rgb / cos4_falloff(rgb.shape, K)[..., None]
    camera, _ = cc.patch_means(rgb, cc.check_polygons(polygons, rgb.shape), PATCH_SHRINK)
    xyz = cc.linear_srgb_to_xyz(camera)
    white = cc.NEUTRALS.start
    xyz = xyz * (truth_xyz[white, 1] / max(xyz[white, 1], 1e-12))
    de = cc.delta_e_2000(xyz, truth_xyz)
    return {"delta_e_2000_mean": float(de.mean()), "delta_e_2000_max": float(de.max()),
            "worst_patch": str(names[int(np.argmax(de))]), "delta_e_2000": de.round(4).tolist()}


def measurable(cfg) -> bool:
    return any(t.type in ("emitter", "edge", "colorchecker") for t in cfg.targets)


def view_measurements(asm, view, integrals, frame, state, exposure_time_s: float, chart_polygons=None) -> dict:
    """One view's measurements (module docstring) by target index: ``snr`` of the emitters, ``edges``, and
    ``chart``."""
    from camsim.optics.targets import target_outline_world

    cfg, lens, sensor = asm.cfg, asm.lens, asm.sensor
    R, t = view.R, view.t
    out: dict = {}
    emitters = [(k, tg) for k, tg in enumerate(cfg.targets) if tg.type == "emitter"]
    if emitters:
        plane = green_plane(frame, sensor, lens, integrals, asm.colour.band_scale, exposure_time_s)
        for k, tg in emitters:
            try:
                rows, cols = patch_pixels(cfg, lens, R, t, tg.model_dump(), exposure_time_s, 3.0)
            except cfgmod.ConfigError:  # too small, or outside this view: nothing to measure
                continue
            out.setdefault("snr", {})[str(k)] = patch_snr(frame, sensor, plane, rows, cols)
    edges = [(k, tg) for k, tg in enumerate(cfg.targets) if tg.type == "edge"]
    if edges:
        gray = raw_gray(frame, asm.colour.wb_gains)
        pitch = lens.pixel_pitch_m[0]
        for k, tg in edges:
            z = float((np.asarray(tg.position_m) @ R.T + t)[2])
            c_px = float(lens.blur_diameter_m(z)) / pitch
            region = edge_region(lens, R, t, target_outline_world(tg.model_dump()), 0.5 * c_px + 3.0)
            m = edge_metrics(gray, region, pitch * 1e6) or {}
            out.setdefault("edges", {})[str(k)] = {
                "object_distance_m": z, "blur_predicted_px": c_px, "blur_px": m.get("blur_px", math.nan),
                "mtf50_cy_px": m.get("mtf50_cy_px", math.nan), "mtf50_lp_mm": m.get("mtf50_lp_mm", math.nan)}
    if chart_polygons is not None and np.ndim(state.image) == 3:
        from camsim.sensor import isp

        chart = next(tg for tg in cfg.targets if tg.type == "colorchecker")
        colour = asm.colour
        _, _, truth_xyz, names = isp.chart_colours(colour.wavelengths, colour.qe_rgb, colour.illuminant,
                                                   chart.chart)
        try:
            out["chart"] = chart_delta_e(state.image, chart_polygons, lens.K, truth_xyz, names)
        except ValueError as exc:  # the chart is not (wholly) in this view
            out["chart"] = {"skipped": str(exc)}
    return out
