"""``camsim study dof CONFIG --out DIR``: depth of field swept over f-number x focus distance (x focal length,
x ISO), measured on renders of slanted edges at several depths.

The config is a scene config (``camsim.config``) with a ``study`` block: ``f_numbers``, ``focus_distances_m``,
optional ``focal_lengths_mm`` and ``isos``, ``keep_exposure``. The camera renders from ``views.poses[0]``; every
``edge`` target is measured in the region its outline projects to (shrunk by the largest blur radius, so no target
border or neighbour enters): the blur-circle diameter by the disc-ESF fit (``calibrate.blur``) and the slanted-edge
MTF (``calibrate.mtf``), on the sensor's white-balanced raw mosaic: the targets are grey, so white balance makes
every photosite read the same scene value and the mosaic is a full-resolution gray image with the sensor's noise
and pixel aperture but without the demosaicing low-pass. What is measured therefore includes diffraction and the
pixel: near focus the measured blur levels off at their disc-equivalent size while the thin lens predicts 0.

Per setting the CSV holds the focal length in pixels of the truth's K (focus breathing: d_1 / p for the thin
lens, the fit to the chief rays of a real lens), the thin-lens ground truth (depth-of-field near/far/total and
hyperfocal distance for ``camera.circle_of_confusion_um``, predicted blur per target), the measurements, MTF50
at the focus plane (the target nearest the focus distance) and the exposure change in stops relative to the first
setting:
H / H_0 = [(f/d_1)^2 / N^2 t] / [(f_0/d_1,0)^2 / N_0^2 t_0] (camera equation; with ``keep_exposure`` the exposure
time compensates the aperture and the ISO, so the image brightness stays constant and the lens' change is
reported on its own).

Reuse: a render depends only on (focal length, f-number, focus distance); the settings that change only the sensor
(ISO, the exposure time) expose the same rendered (and diffracted) radiance again.
"""
from __future__ import annotations

import dataclasses
import math
import time
from pathlib import Path
from typing import Annotated, Literal

import numpy as np
from pydantic import Field

from .. import assemble, html_report, outdir, seeds
from .. import config as cfgmod
from ..report import draft_mark
from . import common, depth_edges, dof_plots

class DofStudyConfig(cfgmod.Strict):
    """The sweep. Every combination of the lists is one setting."""

    f_numbers: list[cfgmod.FNumber] = Field(
        min_length=1, max_length=100, description="f-numbers N to sweep (0.5-1000).")
    focus_distances_m: list[Annotated[float, Field(gt=0, le=1e6)]] = Field(
        min_length=1, max_length=100, description="Focus distances s, metres.")
    focal_lengths_mm: list[Annotated[float, Field(ge=0.1, le=1e4)]] | None = Field(
        None, max_length=100, description="Focal lengths, mm (default: the camera's).")
    isos: list[Annotated[float, Field(ge=1, le=1e6)]] | None = Field(
        None, max_length=100, description="ISO settings (sensor only: renders are reused; default: the sensor's).")
    keep_exposure: bool = Field(True, description="Keep the image brightness of the first setting: the exposure "
                                                  "time scales with (N d_1 / f)^2 / ISO (a higher ISO then "
                                                  "collects less light, with more noise).")
    sampling: Literal["measured", "image"] = Field(
        "measured", description="With render.spp: auto in a scene: 'measured' samples the depth-edge regions "
                                "the study measures as their shot noise needs (up to render.max_spp) and the "
                                "rest of the image, which only the contact sheet shows, as a preview "
                                "(render.min_spp samples per pixel, one pixel of each 2 x 2 block rendered); "
                                "'image' every pixel as its shot noise needs.")


SETTINGS = DofStudyConfig


def check(cfg: cfgmod.Config, study: DofStudyConfig) -> None:
    """What the sweep needs of the scene: focus beyond every focal length, one camera, edge targets."""
    focal_mm = study.focal_lengths_mm or [cfg.camera.focal_length_mm]
    for i, s in enumerate(study.focus_distances_m):
        if s * 1e3 <= max(focal_mm):
            raise cfg.error(("study", "focus_distances_m", i), f"must be beyond the longest focal length "
                            f"({max(focal_mm)} mm); got {s}")
    from_scene = cfg.scene is not None and cfg.scene.camera_from_scene
    if not from_scene and (cfg.views is None or cfg.views.poses is None or len(cfg.views.poses) != 1):
        raise cfg.error(("views",), "the dof study renders from one camera: give exactly one entry in views.poses"
                        + (" (or scene.camera_from_scene: true)" if cfg.scene is not None else ""))
    if cfg.scene is None and not any(t.type == "edge" for t in cfg.targets):
        raise cfg.error(("targets",), "the dof study measures edge targets (type: edge) or the depth edges of a "
                        "scene: block; neither is configured")


def load(path: Path) -> tuple[cfgmod.Config, DofStudyConfig, dict]:
    """(scene config, study block, resolved study dict) from a study YAML; ConfigError naming key and line."""
    cfg, study = common.load_study(path, DofStudyConfig, check)
    cfg = cfg.model_copy(update={"study": None})  # the resolved file writes the validated study block instead
    return cfg, study, study.model_dump(mode="json")


@dataclasses.dataclass
class Setting:
    index: int
    focal_length_mm: float
    f_number: float
    focus_distance_m: float
    iso: float

    @property
    def render_key(self) -> tuple[float, float, float]:
        return (self.focal_length_mm, self.f_number, self.focus_distance_m)

    @property
    def label(self) -> str:
        return f"f={self.focal_length_mm:g}mm f/{self.f_number:g} s={self.focus_distance_m:g}m ISO{self.iso:g}"


def settings_of(cfg: cfgmod.Config, study: DofStudyConfig) -> list[Setting]:
    """Every combination, ordered so that the settings sharing a render are consecutive."""
    out = []
    for f in study.focal_lengths_mm or [cfg.camera.focal_length_mm]:
        for s in study.focus_distances_m:
            for n in study.f_numbers:
                for iso in study.isos or [cfg.sensor.iso]:
                    out.append(Setting(len(out), f, n, s, iso))
    return out


def _predicted_mtf50(lens, blur_px, diffraction_on, wavelengths, weights_gray):
    from camsim.calibrate import mtf
    from camsim.optics import diffraction

    f = np.linspace(0.0, 1.0, 4001)
    model = mtf.defocus_mtf(f, blur_px) * mtf.pixel_aperture_mtf(f)
    if diffraction_on:
        model = model * diffraction.polychromatic_otf(f / lens.pixel_pitch_m[0], wavelengths, weights_gray,
                                                      lens.working_f_number)[:, 0]
    return mtf.frequency_at(f, model)


def _ordinals(keys) -> dict:
    """Each distinct key's position in order of first appearance."""
    return {k: i for i, k in enumerate(dict.fromkeys(keys))}


def cells_of(cfg: cfgmod.Config, study: DofStudyConfig) -> list[dict]:
    """The engine's cells: the settings that share a render (focal length, f-number, focus distance; ISO only
    re-exposes), or in a scene those that share the focus's truth and sharp reference render (focal length,
    focus distance)."""
    settings = settings_of(cfg, study)
    group = (lambda st: st.render_key[::2]) if cfg.scene is not None else (lambda st: st.render_key)
    cells: dict = {}
    for st in settings:
        cells.setdefault(group(st), []).append(st.index)
    return [{"settings": indices} for indices in cells.values()]


def _exposure_s(cfg, study, lens_gain: float, ref_gain: float, iso: float) -> float:
    """The exposure time of a setting: with ``keep_exposure`` scaled by the lens' gain and the ISO relative to the
    first setting (the camera equation), else the sensor's."""
    return cfg.sensor.exposure_time_s * (ref_gain / lens_gain * cfg.sensor.iso / iso if study.keep_exposure else 1.0)


def _prepare(cfg, study):
    return cfg.model_copy(update={"study": None})


@dataclasses.dataclass
class _Cell:
    """What every setting of a cell shares: the camera, the view, the edge targets and the reference exposure."""

    cfg: cfgmod.Config
    study: DofStudyConfig
    cam: object
    settings: list
    gray_weights: np.ndarray     # the white-balanced mosaic's mix of the channels' spectra
    edges: list                  # (index, target) of the edge targets
    outlines: dict
    depths: dict                 # each edge target's depth in the camera frame [m]
    render_no: dict              # seeds and the table's running render count
    probe_no: dict
    ref_gain: float
    ref_exposure_s: float

    def lens(self, st: Setting):
        return _lens(self.cam.asm.lens, st)


def _lens(lens0, st: Setting):
    """The camera's lens at the setting's focal length, f-number and focus distance."""
    return common.lens_at(lens0, st.focal_length_mm, st.f_number, st.focus_distance_m)


def _gray_weights(cfg, asm) -> np.ndarray:
    """The white-balanced mosaic mixes the channels' PSFs in proportion to their photosites (RGGB: 1/4, 1/2, 1/4)."""
    from camsim.optics import diffraction as optics_diffraction
    from camsim.sensor.cfa import channel_index_map

    from .. import diffraction

    sensor, colour = asm.sensor, asm.colour
    channels = len(sensor.channel_names)
    share = (np.full(channels, 1.0 / channels) if sensor.cfa_pattern is None else
             np.bincount(channel_index_map(sensor.cfa_pattern, (2, 2), sensor.channel_names).ravel(),
                         minlength=channels) / 4.0)
    return optics_diffraction.channel_weights(colour.wavelengths, colour.band_weights, diffraction.scene_spectrum(
        cfg, colour.wavelengths)) @ share[:, None]


def _cell(cfg, study, cam) -> _Cell:
    from camsim.optics.targets import target_outline_world

    view = cam.asm.views[0]
    edges = [(k, tg) for k, tg in enumerate(cfg.targets) if tg.type == "edge"]
    settings = settings_of(cfg, study)
    ref_gain = _lens(cam.asm.lens, settings[0]).irradiance_factor
    return _Cell(cfg, study, cam, settings, _gray_weights(cfg, cam.asm), edges,
                 {k: target_outline_world(tg.model_dump()) for k, tg in edges},
                 {k: float((np.asarray(tg.position_m) @ view.R.T + view.t)[2]) for k, tg in edges},
                 _ordinals(st.render_key for st in settings), _ordinals(st.render_key[::2] for st in settings),
                 ref_gain, _exposure_s(cfg, study, ref_gain, ref_gain, settings[0].iso))


def _render(c: _Cell, st: Setting, lens, state: dict, files: dict) -> None:
    """The diffracted film of the setting's render key into ``state`` (kept while the key repeats); in a scene
    the cell's probe (once) and the film's depth-edge measures."""
    from .. import engine

    cfg, cam, view = c.cfg, c.cam, c.cam.asm.views[0]
    if st.render_key == state.get("key"):
        return
    if cfg.scene is not None and state.get("probe") is None:  # one (focal length, focus) per cell
        state["probe"] = _scene_probe(cam, lens, view.R, view.t, c.study,
                                      seeds.render_seed(cfg.seed, 100_000 + c.probe_no[st.render_key[::2]]))
        files["edges.json"] = engine.json_bytes([[e.rows.start, e.rows.stop, e.cols.start, e.cols.stop]
                                                 for e in state["probe"]["edges"]])
    n = c.render_no[st.render_key]
    state["integrals"] = cam.diffracted(lens, cam.film(lens, view.R, view.t, seeds.render_seed(cfg.seed, n),
                                                       cfg.sensor.exposure_time_s, label=f"render_{n:03d}",
                                                       preview=_preview(c, lens, state)))
    state["key"] = st.render_key
    if state.get("probe") is not None:  # the film's channel sum: every channel carries the same defocus disc
        film_gray = np.asarray(state["integrals"], np.float64).sum(axis=2)
        state["edge_measures"] = {j: depth_edges.measure(film_gray, e) for j, e in enumerate(state["probe"]["edges"])}


def _preview(c: _Cell, lens, state):
    """spp: auto with ``study.sampling`` 'measured' in a scene: [H, W] the pixels outside the depth-edge regions
    the study measures, a preview (render.min_spp samples per pixel in 2 x 2 blocks, ``camsim.adaptive``: the
    contact sheet); else None (every pixel as its shot noise needs; so too with edge targets, which are measured
    wherever they project)."""
    if c.cfg.render.spp != "auto" or c.study.sampling != "measured" or state.get("probe") is None or c.edges:
        return None
    w, h = lens.resolution
    preview = np.ones((h, w), bool)
    for e in state["probe"]["edges"]:
        preview[e.rows, e.cols] = False
    return preview


def _measure_targets(c: _Cell, lens, gray) -> tuple[dict, dict]:
    """(predicted, measured) blur and MTF of every edge target, each in the region its outline projects to,
    shrunk by the largest blur radius and the Airy disc."""
    from camsim.optics import diffraction as optics_diffraction

    from .. import measurements

    view, pitch = c.cam.asm.views[0], lens.pixel_pitch_m[0]
    predicted = {k: float(lens.blur_diameter_m(c.depths[k])) / pitch for k, _ in c.edges}
    airy_px = (optics_diffraction.airy_first_zero_m(700e-9, lens.working_f_number) / pitch
               if c.cfg.camera.diffraction else 0.0)
    margin = 0.5 * max(predicted.values(), default=0.0) + airy_px + 3.0
    measured = {k: measurements.edge_metrics(gray, measurements.edge_region(lens, view.R, view.t, c.outlines[k],
                                                                            margin), pitch * 1e6)
                for k, _ in c.edges}
    return predicted, measured


def _setting_row(c: _Cell, st: Setting, lens, exposure_s: float, measured: dict) -> tuple[dict, dict]:
    """(the table's row of the setting, the focus target's measures): thin-lens truth, exposure change,
    MTF at the focus plane."""
    cfg = c.cfg
    dof = lens.depth_of_field(cfg.camera.circle_of_confusion_um * 1e-6)
    focus_k = min(c.depths, key=lambda k: abs(c.depths[k] - st.focus_distance_m), default=None)
    fm = (measured[focus_k] or {}) if focus_k is not None else {}
    stops_lens = round(math.log2(lens.irradiance_factor / c.ref_gain), 9)  # 1e-9: no -8.9e-16 in the table
    stops = round(stops_lens + math.log2(exposure_s / c.ref_exposure_s), 9)
    row = {"setting": st.index, "focal_length_mm": st.focal_length_mm, "f_number": st.f_number,
           "focus_distance_m": st.focus_distance_m, "iso": st.iso, "exposure_time_s": exposure_s,
           "image_distance_mm": lens.image_distance_m * 1e3, "working_f_number": lens.working_f_number,
           "focal_length_px": float(lens.K[0, 0]),   # breathing: the truth's fx (a real lens's fitted one)
           "coc_um": cfg.camera.circle_of_confusion_um, "dof_near_m": dof["near_m"], "dof_far_m": dof["far_m"],
           "dof_total_m": dof["total_m"], "hyperfocal_m": dof["hyperfocal_m"],
           "lens_exposure_change_stops": stops_lens, "exposure_change_stops": stops,
           "measured_exposure_change_stops": float("nan"), "focus_target_depth_m": c.depths.get(focus_k, float("nan")),
           "mtf50_focus_cy_px": fm.get("mtf50_cy_px", float("nan")),
           "mtf50_focus_lp_mm": fm.get("mtf50_lp_mm", float("nan")),
           "mtf_half_nyquist_focus": fm.get("mtf_half_nyquist", float("nan")),
           "rendered": c.render_no[st.render_key] + 1}
    return row, fm


def _long_row(c: _Cell, st: Setting, lens, target, depth_m: float, predicted_px: float, m: dict) -> dict:
    """targets.csv's row of one target (or depth edge) at one setting."""
    return {"setting": st.index, "focal_length_mm": st.focal_length_mm, "f_number": st.f_number,
            "focus_distance_m": st.focus_distance_m, "iso": st.iso, "target": target,
            "object_distance_m": depth_m, "blur_predicted_px": predicted_px,
            "blur_measured_px": m.get("blur_px", float("nan")), "mtf50_cy_px": m.get("mtf50_cy_px", float("nan")),
            "mtf50_predicted_cy_px": _predicted_mtf50(lens, predicted_px, c.cfg.camera.diffraction,
                                                      c.cam.asm.colour.wavelengths, c.gray_weights)}


def _target_rows(c: _Cell, st: Setting, lens, predicted: dict, measured: dict, row: dict) -> list[dict]:
    """Every edge target's columns of ``row`` and its rows of targets.csv."""
    long_rows = []
    for k, _ in c.edges:
        m = measured[k] or {}
        tag = f"z{c.depths[k]:.3g}m"
        row[f"blur_predicted_px_{tag}"] = predicted[k]
        row[f"blur_measured_px_{tag}"] = m.get("blur_px", float("nan"))
        row[f"mtf50_cy_px_{tag}"] = m.get("mtf50_cy_px", float("nan"))
        long_rows.append(_long_row(c, st, lens, k, c.depths[k], predicted[k], m))
    return long_rows


def _scene_rows(c: _Cell, st: Setting, lens, state: dict, row: dict, files: dict, long_rows: list) -> list[dict]:
    """In a scene: the setting's c map (``coc_NNNN.npy`` at the first ISO), its sharp fraction, and per depth edge
    the blur measured against the c map (depth_edges.csv's rows; targets.csv's appended to ``long_rows``)."""
    from .. import engine

    probe, edge_measures, pitch = state["probe"], state["edge_measures"], lens.pixel_pitch_m[0]
    coc_map = np.asarray(lens.blur_diameter_m(probe["depth_m"])) / pitch
    hit = np.isfinite(probe["depth_m"])
    row["sharp_fraction"] = float(np.mean(coc_map[hit] <= c.cfg.camera.circle_of_confusion_um * 1e-6 / pitch))
    if st.iso == (c.study.isos or [c.cfg.sensor.iso])[0]:
        files[f"coc_{st.index:04d}.npy"] = engine.array_bytes(np.where(hit, coc_map, np.nan))
    ratios, edge_rows = [], []
    for j, e in enumerate(probe["edges"]):
        m = edge_measures[j] or {}
        predicted_px = float(lens.blur_diameter_m(e.near_m)) / pitch
        measured_px = m.get("blur_px", float("nan"))
        ratios.append(measured_px / predicted_px if predicted_px >= depth_edges.MIN_RATIO_BLUR_PX else float("nan"))
        edge_rows.append({"setting": st.index, "focal_length_mm": st.focal_length_mm, "f_number": st.f_number,
                          "focus_distance_m": st.focus_distance_m, "iso": st.iso, "edge": j,
                          "u_px": e.centre_px[0], "v_px": e.centre_px[1],
                          "orientation": "horizontal" if e.horizontal else "vertical",
                          "near_m": e.near_m, "far_m": e.far_m, "near_shape": e.near_shape,
                          "far_shape": e.far_shape, "c_predicted_px": predicted_px,
                          "c_measured_px": measured_px, "measured_over_predicted": ratios[-1],
                          "fit_rms_of_contrast": m.get("fit_rms_of_contrast", float("nan")),
                          "mtf50_cy_px": m.get("mtf50_cy_px", float("nan"))})
        long_rows.append(_long_row(c, st, lens, f"edge{j}", e.near_m, predicted_px, m))
    row["depth_edges"] = len(probe["edges"])
    row["depth_edge_blur_ratio_median"] = float(np.nanmedian(ratios)) if np.isfinite(ratios).any() else float("nan")
    return edge_rows


def _run_setting(c: _Cell, st: Setting, state: dict, files: dict) -> dict:
    """Render (or reuse), expose and measure one setting: its entry of ``settings.json``."""
    from .. import engine, measurements

    cfg, cam = c.cfg, c.cam
    lens = c.lens(st)
    _render(c, st, lens, state, files)
    exposure_s = _exposure_s(cfg, c.study, lens.irradiance_factor, c.ref_gain, st.iso)
    frame = cam.expose(state["integrals"], lens, exposure_s, seeds.stage_rng(cfg.seed, "sensor", st.index),
                       iso=st.iso, keep_electrons_mean=False)
    srgb = cam.asm.preview(frame)
    # The targets are grey: the white-balanced raw mosaic is a full-resolution gray image without the
    # demosaicing low-pass (which would otherwise dominate the in-focus MTF).
    gray = measurements.raw_gray(frame, cam.asm.colour.wb_gains)
    files[f"thumb_{st.index:04d}.npy"] = engine.array_bytes(srgb[::2, ::2])
    predicted, measured = _measure_targets(c, lens, gray)
    row, fm = _setting_row(c, st, lens, exposure_s, measured)
    # The bright side's level in the gray image, per unit conversion gain: proportional to electrons (the
    # measured exposure change is taken against the first setting that has one, in ``analyse``).
    signal = fm["high"] / frame.gain_dn_per_e if fm and fm["high"] > 0 else None
    long_rows = _target_rows(c, st, lens, predicted, measured, row)
    edge_rows = _scene_rows(c, st, lens, state, row, files, long_rows) if state.get("probe") is not None else []
    return {"row": row, "signal": signal, "long_rows": long_rows, "edge_rows": edge_rows}


def run_cell(task: dict) -> dict:
    """Render, expose and measure one cell's settings (``camsim.engine``); per setting its table rows
    (``settings.json``), the contact sheet's thumbnail and, in a scene, the c map (``.npy``)."""
    from .. import engine

    cfg, study, cam = common.context(task, DofStudyConfig, _prepare)
    before, start = cam.store.stats.as_dict(), common.drawn(cam)
    c = _cell(cfg, study, cam)
    files, state = {}, {}
    out = [_run_setting(c, c.settings[i], state, files) for i in task["cell"]["settings"]]
    labels = {f"render_{c.render_no[c.settings[i].render_key]:03d}" for i in task["cell"]["settings"]}
    adaptive = [{k: r[k] for k in ("pixels", "samples", "pilot_samples", "spp_max", "preview_pixels", "preview_spp")
                 if k in r}
                for label, r in cam.noise.get("adaptive_per_view", {}).items() if label in labels]
    files["settings.json"] = engine.json_bytes({"spp": cam.spp, "settings": out, "drawn": common.drawn(cam, start),
                                                "adaptive": adaptive})
    return {"files": files, "renders": common.renders_since(cam, before)}


def _collect(settings, cells, results) -> dict:
    """The cells' files gathered: the table's rows (with the measured exposure change against the first setting
    that has a signal), the targets' and depth edges' rows, thumbnails, c maps, the last focus's edges, spp, the
    cells' render seconds and rays."""
    from types import SimpleNamespace

    got = {"rows": [], "long_rows": [], "edge_rows": [], "thumbs": {}, "coc_maps": [], "edges": [], "spp": None,
           "drawn": [], "adaptive": []}
    ref_signal = None
    for cell, files in zip(cells, results):
        record = files.json("settings.json")
        got["spp"] = record["spp"]
        got["drawn"].append(record.get("drawn"))
        got["adaptive"] += record.get("adaptive", [])
        for entry in record["settings"]:
            row = entry["row"]
            if entry["signal"] is not None:
                ref_signal = entry["signal"] if ref_signal is None else ref_signal
                row["measured_exposure_change_stops"] = math.log2(entry["signal"] / ref_signal)
            got["rows"].append(row)
            got["long_rows"] += entry["long_rows"]
            got["edge_rows"] += entry["edge_rows"]
            i = row["setting"]
            got["thumbs"][i] = files.array(f"thumb_{i:04d}.npy")
            if files.get(f"coc_{i:04d}.npy") is not None:
                got["coc_maps"].append((settings[i], files.array(f"coc_{i:04d}.npy")))
        if files.get("edges.json") is not None:  # the boxes drawn on the c maps: the last focus's edges
            got["edges"] = [SimpleNamespace(rows=slice(r0, r1), cols=slice(c0, c1)) for r0, r1, c0, c1 in
                            files.json("edges.json")]
    return got


def _plots(folder: Path, cfg, study, settings, got: dict) -> None:
    long_rows = got["long_rows"]
    if long_rows:
        dof_plots.plot_blur(folder / "blur_vs_distance.png", long_rows, assemble.assemble(cfg).lens, study, cfg)
    target_rows = [r for r in long_rows if isinstance(r["target"], int)]  # depth edges: depth_edge_blur.png
    if target_rows:
        dof_plots.plot_mtf50(folder / "mtf50_vs_f_number.png", target_rows, study, cfg)
    dof_plots.contact_sheet(folder / "contact_sheet.png", [got["thumbs"][st.index] for st in settings], settings,
                            list(study.f_numbers))
    if cfg.scene is not None:
        if got["edge_rows"]:
            dof_plots.plot_depth_edges(folder / "depth_edge_blur.png", got["edge_rows"])
        dof_plots.plot_coc_maps(folder / "coc_maps.png", got["coc_maps"], got["edges"], cfg)


def _spp_text(cfg, got: dict) -> str:
    """The samples per pixel: render.spp, or with spp: auto the settings' renders' mean (the pilot's apart) and
    where they went."""
    if got["spp"] is not None or not got["adaptive"]:
        return f"{got['spp'] if got['spp'] is not None else cfg.render.spp} spp"
    recs = got["adaptive"]
    pixels = sum(r["pixels"] for r in recs)
    preview = [r for r in recs if r.get("preview_pixels")]
    where = (f"the measured depth edges up to {cfg.render.max_spp} spp, the other "
             f"{100 * sum(r['preview_pixels'] for r in preview) / pixels:.0f} % a preview of "
             f"{preview[0]['preview_spp']} spp in 2 x 2 blocks" if preview else f"up to {cfg.render.max_spp}")
    return (f"spp: auto ({where}): {sum(r['samples'] for r in recs) / pixels:.1f} spp + "
            f"{sum(r['pilot_samples'] for r in recs) / pixels:.1f} of pilot on average")


def _summary(cfg, settings, cells, got: dict, wall: float) -> str:
    renders = len(dict.fromkeys(st.render_key for st in settings))
    sharp_renders = len(cells) if cfg.scene is not None else 0
    n_edges = sum(1 for tg in cfg.targets if tg.type == "edge")
    edges, scene_part = got["edges"], ""
    if cfg.scene is not None:
        ratios = np.array([r["measured_over_predicted"] for r in got["edge_rows"]], float)
        scene_part = (f", {sharp_renders} sharp reference render{'s' if sharp_renders != 1 else ''}; "
                      f"{len(edges)} measurable depth edges"
                      + (f" (measured / c map where c >= {depth_edges.MIN_RATIO_BLUR_PX:g} px: median "
                         f"{np.nanmedian(ratios):.3f}, {np.nanmin(ratios):.3f}-{np.nanmax(ratios):.3f})"
                         if np.isfinite(ratios).any() else "" if edges else
                         " (none: no straight occlusion edge between uniform surfaces"
                         + (", or a draft's sharp render too noisy to tell)" if draft_mark(cfg) else ")")))
    return (f"{draft_mark(cfg)}camsim study dof '{cfg.name}': {len(settings)} settings, {renders} renders "
            f"({len(settings) - renders} reused){scene_part}, {n_edges} edge targets, "
            f"{cfg.camera.resolution[0]}x{cfg.camera.resolution[1]} px, {_spp_text(cfg, got)}, "
            f"diffraction {'on' if cfg.camera.diffraction else 'off'}; wall time {wall:.1f} s "
            f"({common.render_time_text(got['drawn'])})")


def analyse(cfg: cfgmod.Config, study: DofStudyConfig, cells: list[dict], results, out_dir: Path, t_start: float,
            study_dict: dict | None = None, inputs=(), variant: str | None = None) -> str:
    """The study's outputs from its cells' files, all in ``out_dir`` at once (``variant``: the Mitsuba variant the
    cells ran on, for the resolved config); the summary line."""
    settings = settings_of(cfg, study)
    got = _collect(settings, cells, results)
    with outdir.staged(out_dir, "study dof", inputs) as staging:
        (staging / "config.resolved.yaml").write_text(cfgmod.resolved_yaml(
            cfg, variant, study=study_dict or study.model_dump(mode="json")), encoding="utf-8")
        (staging / "dof_study.csv").write_text(common.csv_text(got["rows"]))
        if got["long_rows"]:
            (staging / "targets.csv").write_text(common.csv_text(got["long_rows"]))
        if cfg.scene is not None and got["edge_rows"]:
            (staging / "depth_edges.csv").write_text(common.csv_text(got["edge_rows"]))
        (staging / "plots").mkdir()
        _plots(staging / "plots", cfg, study, settings, got)
        summary = _summary(cfg, settings, cells, got, time.perf_counter() - t_start)
        (staging / "summary.txt").write_text(summary + "\n")
        html_report.write(staging, f"{draft_mark(cfg)}camsim study dof '{cfg.name}'", study=True)
    return summary


def _scene_probe(cam, lens, R, t, study, seed: int) -> dict:
    """The per-pixel truth of the view through ``lens`` (chief-ray depth, shape index) and the depth edges of the
    scene that can be measured (``depth_edges.find`` on a sharp render: the same lens at f/1000), in regions wide
    enough for the largest blur the sweep's f-numbers give them."""
    maps = cam.truth_maps(lens, R, t)
    sharp_lens = dataclasses.replace(lens, f_number=1000.0)
    sharp = np.asarray(cam.film(sharp_lens, R, t, seed, cam.cfg.sensor.exposure_time_s, label="sharp"),
                       np.float64).sum(axis=2)
    n_min = min(study.f_numbers)
    widest = dataclasses.replace(lens, f_number=n_min)
    half = 8
    edges = depth_edges.find(maps["depth_m"], maps["shape_index"], sharp, half)
    if edges:  # again, as wide as the largest blur of those edges needs
        c_max = max(float(widest.blur_diameter_m(e.near_m)) for e in edges) / lens.pixel_pitch_m[0]
        half = int(min(math.ceil(0.5 * c_max) + 4, 64))
        edges = depth_edges.find(maps["depth_m"], maps["shape_index"], sharp, half)
    return {"depth_m": maps["depth_m"].astype(np.float64), "edges": edges, "half_px": half}


def run(args) -> list[str]:
    """The study of ``args.config`` written to its output folder; the lines ``camsim study`` prints."""
    t_start = time.perf_counter()
    cfg, study, study_dict = load(args.config)
    cells = cells_of(cfg, study)
    summary = []

    def write(results, out, session):
        summary.append(analyse(cfg, study, cells, results, out, t_start, study_dict, [args.config],
                               session.variant))

    renders = common.run_cells(args, "dof", cfg, cells, write)
    return [summary[0], renders,
            f"results written to {common.out_folder(args, cfg)}/ (dof_study.csv, targets.csv, plots/)"]
