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

Per setting the CSV holds the thin-lens ground truth (depth-of-field near/far/total and hyperfocal distance for
``camera.circle_of_confusion_um``, predicted blur per target), the measurements, MTF50 at the focus plane (the
target nearest the focus distance) and the exposure change in stops relative to the first setting:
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
from typing import Annotated

import numpy as np
from pydantic import Field

from .. import assemble, html_report, outdir, seeds
from .. import config as cfgmod
from . import common, depth_edges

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


SETTINGS = DofStudyConfig
add_arguments = common.add_engine_arguments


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


def run_cell(task: dict) -> dict:
    """Render, expose and measure one cell's settings (``camsim.engine``); per setting its table rows
    (``settings.json``), the contact sheet's thumbnail and, in a scene, the c map (``.npy``)."""
    from camsim.optics import diffraction as optics_diffraction
    from camsim.optics.targets import target_outline_world
    from camsim.sensor.cfa import channel_index_map

    from .. import diffraction, engine, measurements

    cfg, study, cam = common.context(task, DofStudyConfig, _prepare)
    before = cam.store.stats.as_dict()
    asm = cam.asm
    lens0, sensor0, colour = asm.lens, asm.sensor, asm.colour
    R, t = asm.views[0].R, asm.views[0].t
    wavelengths = colour.wavelengths
    # The white-balanced mosaic mixes the channels' PSFs in proportion to their photosites (RGGB: 1/4, 1/2, 1/4).
    channels = len(sensor0.channel_names)
    share = (np.full(channels, 1.0 / channels) if sensor0.cfa_pattern is None else
             np.bincount(channel_index_map(sensor0.cfa_pattern, (2, 2), sensor0.channel_names).ravel(),
                         minlength=channels) / 4.0)
    gray_weights = optics_diffraction.channel_weights(wavelengths, colour.band_weights, diffraction.scene_spectrum(
        cfg, wavelengths)) @ share[:, None]
    edges = [(k, tg) for k, tg in enumerate(cfg.targets) if tg.type == "edge"]
    outlines = {k: target_outline_world(tg.model_dump()) for k, tg in edges}
    depths = {k: float((np.asarray(tg.position_m) @ R.T + t)[2]) for k, tg in edges}
    pitch_um = lens0.pixel_pitch_m[0] * 1e6
    coc_m = cfg.camera.circle_of_confusion_um * 1e-6

    settings = settings_of(cfg, study)
    render_no = _ordinals(st.render_key for st in settings)  # seeds and the table's running render count
    probe_no = _ordinals(st.render_key[::2] for st in settings)
    lens_of = lambda st: dataclasses.replace(lens0, focal_length_m=st.focal_length_mm * 1e-3,  # noqa: E731
                                             f_number=st.f_number, focus_distance_m=st.focus_distance_m)
    ref_gain = lens_of(settings[0]).irradiance_factor
    ref_exposure_s = _exposure_s(cfg, study, ref_gain, ref_gain, settings[0].iso)
    out, files, current_key, integrals, probe, edge_measures = [], {}, None, None, None, {}
    for st in (settings[i] for i in task["cell"]["settings"]):
        lens = lens_of(st)
        if st.render_key != current_key:
            if cfg.scene is not None and probe is None:  # one (focal length, focus) per cell
                probe = _scene_probe(cam, lens, R, t, study,
                                     seeds.render_seed(cfg.seed, 100_000 + probe_no[st.render_key[::2]]))
                files["edges.json"] = engine.json_bytes([[e.rows.start, e.rows.stop, e.cols.start, e.cols.stop]
                                                         for e in probe["edges"]])
            integrals = cam.diffracted(lens, cam.film(lens, R, t, seeds.render_seed(cfg.seed, render_no[st.render_key]),
                                                      cfg.sensor.exposure_time_s,
                                                      label=f"render_{render_no[st.render_key]:03d}"))
            current_key = st.render_key
            if probe is not None:  # the film's channel sum: every channel carries the same defocus disc
                film_gray = np.asarray(integrals, np.float64).sum(axis=2)
                edge_measures = {j: depth_edges.measure(film_gray, e) for j, e in enumerate(probe["edges"])}
        lens_gain = lens.irradiance_factor  # sensor irradiance per unit radiance: the camera equation's G
        exposure_s = _exposure_s(cfg, study, lens_gain, ref_gain, st.iso)
        frame = cam.expose(integrals, lens, exposure_s, seeds.stage_rng(cfg.seed, "sensor", st.index), iso=st.iso,
                           keep_electrons_mean=False)
        srgb = asm.preview(frame)
        # The targets are grey: the white-balanced raw mosaic is a full-resolution gray image without the
        # demosaicing low-pass (which would otherwise dominate the in-focus MTF).
        gray = measurements.raw_gray(frame, colour.wb_gains)
        files[f"thumb_{st.index:04d}.npy"] = engine.array_bytes(srgb[::2, ::2])

        predicted = {k: float(lens.blur_diameter_m(depths[k])) / lens.pixel_pitch_m[0] for k, _ in edges}
        airy_px = (optics_diffraction.airy_first_zero_m(700e-9, lens.working_f_number) / lens.pixel_pitch_m[0]
                   if cfg.camera.diffraction else 0.0)
        margin = 0.5 * max(predicted.values(), default=0.0) + airy_px + 3.0
        measured = {k: measurements.edge_metrics(gray, measurements.edge_region(lens, R, t, outlines[k], margin),
                                                  pitch_um) for k, _ in edges}
        dof = lens.depth_of_field(coc_m)
        focus_k = min(depths, key=lambda k: abs(depths[k] - st.focus_distance_m), default=None)
        fm = (measured[focus_k] or {}) if focus_k is not None else {}
        stops_lens = round(math.log2(lens_gain / ref_gain), 9)  # 1e-9: no -8.9e-16 in the table
        stops = round(stops_lens + math.log2(exposure_s / ref_exposure_s), 9)
        row = {"setting": st.index, "focal_length_mm": st.focal_length_mm, "f_number": st.f_number,
               "focus_distance_m": st.focus_distance_m, "iso": st.iso, "exposure_time_s": exposure_s,
               "image_distance_mm": lens.image_distance_m * 1e3, "working_f_number": lens.working_f_number,
               "coc_um": cfg.camera.circle_of_confusion_um, "dof_near_m": dof["near_m"], "dof_far_m": dof["far_m"],
               "dof_total_m": dof["total_m"], "hyperfocal_m": dof["hyperfocal_m"],
               "lens_exposure_change_stops": stops_lens, "exposure_change_stops": stops,
               "measured_exposure_change_stops": float("nan"), "focus_target_depth_m": depths.get(focus_k, float("nan")),
               "mtf50_focus_cy_px": fm.get("mtf50_cy_px", float("nan")),
               "mtf50_focus_lp_mm": fm.get("mtf50_lp_mm", float("nan")),
               "mtf_half_nyquist_focus": fm.get("mtf_half_nyquist", float("nan")),
               "rendered": render_no[st.render_key] + 1}
        # The bright side's level in the gray image, per unit conversion gain: proportional to electrons (the
        # measured exposure change is taken against the first setting that has one, in ``analyse``).
        signal = fm["high"] / frame.gain_dn_per_e if fm and fm["high"] > 0 else None
        long_rows, edge_rows = [], []
        for k, _ in edges:
            m = measured[k] or {}
            tag = f"z{depths[k]:.3g}m"
            row[f"blur_predicted_px_{tag}"] = predicted[k]
            row[f"blur_measured_px_{tag}"] = m.get("blur_px", float("nan"))
            row[f"mtf50_cy_px_{tag}"] = m.get("mtf50_cy_px", float("nan"))
            long_rows.append({"setting": st.index, "focal_length_mm": st.focal_length_mm, "f_number": st.f_number,
                              "focus_distance_m": st.focus_distance_m, "iso": st.iso, "target": k,
                              "object_distance_m": depths[k], "blur_predicted_px": predicted[k],
                              "blur_measured_px": m.get("blur_px", float("nan")),
                              "mtf50_cy_px": m.get("mtf50_cy_px", float("nan")),
                              "mtf50_predicted_cy_px": _predicted_mtf50(lens, predicted[k], cfg.camera.diffraction,
                                                                        wavelengths, gray_weights)})
        if probe is not None:
            coc_map = np.asarray(lens.blur_diameter_m(probe["depth_m"])) / lens.pixel_pitch_m[0]
            hit = np.isfinite(probe["depth_m"])
            row["sharp_fraction"] = float(np.mean(coc_map[hit] <= coc_m / lens.pixel_pitch_m[0]))
            if st.iso == (study.isos or [cfg.sensor.iso])[0]:
                files[f"coc_{st.index:04d}.npy"] = engine.array_bytes(np.where(hit, coc_map, np.nan))
            ratios = []
            for j, e in enumerate(probe["edges"]):
                m = edge_measures[j] or {}
                predicted_px = float(lens.blur_diameter_m(e.near_m)) / lens.pixel_pitch_m[0]
                measured_px = m.get("blur_px", float("nan"))
                ratios.append(measured_px / predicted_px if predicted_px >= depth_edges.MIN_RATIO_BLUR_PX
                              else float("nan"))
                edge_rows.append({"setting": st.index, "focal_length_mm": st.focal_length_mm, "f_number": st.f_number,
                                  "focus_distance_m": st.focus_distance_m, "iso": st.iso, "edge": j,
                                  "u_px": e.centre_px[0], "v_px": e.centre_px[1],
                                  "orientation": "horizontal" if e.horizontal else "vertical",
                                  "near_m": e.near_m, "far_m": e.far_m, "near_shape": e.near_shape,
                                  "far_shape": e.far_shape, "c_predicted_px": predicted_px,
                                  "c_measured_px": measured_px, "measured_over_predicted": ratios[-1],
                                  "fit_rms_of_contrast": m.get("fit_rms_of_contrast", float("nan")),
                                  "mtf50_cy_px": m.get("mtf50_cy_px", float("nan"))})
                long_rows.append({"setting": st.index, "focal_length_mm": st.focal_length_mm, "f_number": st.f_number,
                                  "focus_distance_m": st.focus_distance_m, "iso": st.iso, "target": f"edge{j}",
                                  "object_distance_m": e.near_m, "blur_predicted_px": predicted_px,
                                  "blur_measured_px": measured_px, "mtf50_cy_px": m.get("mtf50_cy_px", float("nan")),
                                  "mtf50_predicted_cy_px": _predicted_mtf50(lens, predicted_px, cfg.camera.diffraction,
                                                                            wavelengths, gray_weights)})
            row["depth_edges"] = len(probe["edges"])
            row["depth_edge_blur_ratio_median"] = float(np.nanmedian(ratios)) if np.isfinite(ratios).any() \
                else float("nan")
        out.append({"row": row, "signal": signal, "long_rows": long_rows, "edge_rows": edge_rows})
    files["settings.json"] = engine.json_bytes({"spp": cam.spp, "settings": out})
    return {"files": files, "renders": common.renders_since(cam, before)}


def analyse(cfg: cfgmod.Config, study: DofStudyConfig, cells: list[dict], results, out_dir: Path, t_start: float,
            study_dict: dict | None = None, inputs=(), variant: str | None = None) -> str:
    """The study's outputs from its cells' files, all in ``out_dir`` at once (``variant``: the Mitsuba variant the
    cells ran on, for the resolved config); the summary line."""
    from types import SimpleNamespace

    settings = settings_of(cfg, study)
    rows, long_rows, edge_rows, thumbs, coc_maps, edges = [], [], [], {}, [], []
    ref_signal, spp = None, None
    for cell, files in zip(cells, results):
        record = files.json("settings.json")
        spp = record["spp"]
        for entry in record["settings"]:
            row = entry["row"]
            if entry["signal"] is not None:
                ref_signal = entry["signal"] if ref_signal is None else ref_signal
                row["measured_exposure_change_stops"] = math.log2(entry["signal"] / ref_signal)
            rows.append(row)
            long_rows += entry["long_rows"]
            edge_rows += entry["edge_rows"]
            i = row["setting"]
            thumbs[i] = files.array(f"thumb_{i:04d}.npy")
            if files.get(f"coc_{i:04d}.npy") is not None:
                coc_maps.append((settings[i], files.array(f"coc_{i:04d}.npy")))
        if files.get("edges.json") is not None:  # the boxes drawn on the c maps: the last focus's edges
            edges = [SimpleNamespace(rows=slice(r0, r1), cols=slice(c0, c1)) for r0, r1, c0, c1 in
                     files.json("edges.json")]
    renders = len(dict.fromkeys(st.render_key for st in settings))
    sharp_renders = len(cells) if cfg.scene is not None else 0
    n_edges = sum(1 for tg in cfg.targets if tg.type == "edge")
    with outdir.staged(out_dir, "study dof", inputs) as staging:
        (staging / "config.resolved.yaml").write_text(cfgmod.resolved_yaml(
            cfg, variant, study=study_dict or study.model_dump(mode="json")), encoding="utf-8")
        (staging / "dof_study.csv").write_text(common.csv_text(rows))
        if long_rows:
            (staging / "targets.csv").write_text(common.csv_text(long_rows))
        (staging / "plots").mkdir()
        if long_rows:
            _plot_blur(staging / "plots" / "blur_vs_distance.png", long_rows, assemble.assemble(cfg).lens, study,
                       cfg)
        target_rows = [r for r in long_rows if isinstance(r["target"], int)]  # depth edges: depth_edge_blur.png
        if target_rows:
            _plot_mtf50(staging / "plots" / "mtf50_vs_f_number.png", target_rows, study, cfg)
        _contact_sheet(staging / "plots" / "contact_sheet.png", [thumbs[st.index] for st in settings], settings,
                       list(study.f_numbers))
        if cfg.scene is not None:
            if edge_rows:
                (staging / "depth_edges.csv").write_text(common.csv_text(edge_rows))
                _plot_depth_edges(staging / "plots" / "depth_edge_blur.png", edge_rows)
            _plot_coc_maps(staging / "plots" / "coc_maps.png", coc_maps, edges, cfg)
        wall = time.perf_counter() - t_start
        scene_part = ""
        if cfg.scene is not None:
            ratios = np.array([r["measured_over_predicted"] for r in edge_rows], float)
            scene_part = (f", {sharp_renders} sharp reference render{'s' if sharp_renders != 1 else ''}; "
                          f"{len(edges)} measurable depth edges"
                          + (f" (measured / c map where c >= {depth_edges.MIN_RATIO_BLUR_PX:g} px: median "
                             f"{np.nanmedian(ratios):.3f}, {np.nanmin(ratios):.3f}-{np.nanmax(ratios):.3f})"
                             if np.isfinite(ratios).any() else "" if edges else
                             " (none: no straight occlusion edge between uniform surfaces)"))
        summary = (f"camsim study dof '{cfg.name}': {len(settings)} settings, {renders} renders "
                   f"({len(settings) - renders} reused){scene_part}, {n_edges} edge targets, "
                   f"{cfg.camera.resolution[0]}x{cfg.camera.resolution[1]} px, {spp} spp, "
                   f"diffraction {'on' if cfg.camera.diffraction else 'off'}; wall time {wall:.1f} s")
        (staging / "summary.txt").write_text(summary + "\n")
        html_report.write(staging, f"camsim study dof '{cfg.name}'", study=True)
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


def _plot_depth_edges(path, edge_rows):
    fig, axes = common.figure(1, 1, size=(5.5, 4.6))
    ax = axes[0, 0]
    p = np.array([r["c_predicted_px"] for r in edge_rows], float)
    m = np.array([r["c_measured_px"] for r in edge_rows], float)
    n = np.array([r["f_number"] for r in edge_rows], float)
    top = float(np.nanmax(np.r_[p, m])) * 1.1 if np.isfinite(np.r_[p, m]).any() else 1.0
    x = np.array([0.0, top])
    ax.plot(x, x, "k-", lw=1, label="measured = c map")
    ax.fill_between(x, 0.97 * x, 1.03 * x, color="0.85", label="+-3 %")
    sc = ax.scatter(p, m, c=np.log2(n), cmap="viridis", s=28, edgecolors="k", linewidths=0.5, zorder=3)
    cb = fig.colorbar(sc, ax=ax)
    cb.set_ticks(np.log2(sorted(set(n))), labels=[f"f/{v:g}" for v in sorted(set(n))])
    ax.set(xlim=(0, top), ylim=(0, top), xlabel="c map at the near side, A d1 |1/z - 1/s| (px)",
           ylabel="measured blur circle (disc-ESF fit, px)",
           title="Blur at the scene's depth edges against the c map")
    ax.title.set_fontsize(9)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="upper left")
    fig.tight_layout()
    common.save_figure(fig, path, dpi=110)


def _plot_coc_maps(path, coc_maps, edges, cfg):
    """The c map of every (f-number, focus) at the first ISO, with the measured depth edges boxed."""
    from matplotlib.patches import Rectangle

    coc_px = cfg.camera.circle_of_confusion_um / cfg.camera.pixel_pitch_um
    f_numbers = list(dict.fromkeys(st.f_number for st, _ in coc_maps))
    keys = list(dict.fromkeys((st.focal_length_mm, st.focus_distance_m) for st, _ in coc_maps))
    h, w = coc_maps[0][1].shape
    fig, axes = common.figure(len(keys), len(f_numbers), size=(3.2, 3.2 * h / w + 0.5))
    vmax = max(float(np.nanpercentile(c, 95)) for _, c in coc_maps) or 1.0
    for st, c in coc_maps:
        ax = axes[keys.index((st.focal_length_mm, st.focus_distance_m)), f_numbers.index(st.f_number)]
        im = ax.imshow(c, cmap="magma", vmin=0, vmax=vmax, interpolation="nearest")
        ax.contour(np.nan_to_num(c, nan=np.inf) <= coc_px, levels=[0.5], colors="c", linewidths=0.6)
        for e in edges:
            ax.add_patch(Rectangle((e.cols.start - 0.5, e.rows.start - 0.5), e.cols.stop - e.cols.start,
                                   e.rows.stop - e.rows.start, fill=False, ec="lime", lw=0.8))
        ax.set_title(f"f={st.focal_length_mm:g}mm f/{st.f_number:g} s={st.focus_distance_m:g}m", fontsize=7)
        ax.axis("off")
    fig.colorbar(im, ax=axes.ravel().tolist(), shrink=0.8, label="blur circle c (px); cyan: c <= CoC")
    common.save_figure(fig, path, dpi=110)


def _panels(study, cfg):
    return [(f, s) for f in (study.focal_lengths_mm or [cfg.camera.focal_length_mm]) for s in study.focus_distances_m]


def _log_ticks(ax, values):
    from matplotlib.ticker import NullFormatter

    ax.set_xscale("log")
    ax.set_xticks(values, [f"{v:g}" for v in values])
    ax.xaxis.set_minor_formatter(NullFormatter())


def _plot_blur(path, long_rows, lens0, study, cfg):
    panels = _panels(study, cfg)
    from matplotlib import colormaps

    fig, axes = common.figure(1, len(panels), size=(6.0, 4.2))
    axes = axes[0]
    iso0 = (study.isos or [cfg.sensor.iso])[0]
    colours = colormaps["viridis"](np.linspace(0, 0.9, len(study.f_numbers)))
    z_all = [r["object_distance_m"] for r in long_rows]
    z = np.geomspace(min(z_all) * 0.8, max(z_all) * 1.25, 400)
    for ax, (f, s) in zip(axes, panels):
        for colour, n in zip(colours, study.f_numbers):
            lens = dataclasses.replace(lens0, focal_length_m=f * 1e-3, f_number=n, focus_distance_m=s)
            ax.plot(z, lens.blur_diameter_m(z) / lens.pixel_pitch_m[0], color=colour, lw=1.2, label=f"f/{n:g}")
            pts = [r for r in long_rows if r["focal_length_mm"] == f and r["focus_distance_m"] == s
                   and r["f_number"] == n and r["iso"] == iso0]
            ax.plot([r["object_distance_m"] for r in pts], [r["blur_measured_px"] for r in pts], "o", color=colour,
                    ms=5, mec="k", mew=0.5)
        coc_px = cfg.camera.circle_of_confusion_um / (lens0.pixel_pitch_m[0] * 1e6)
        ax.axhline(coc_px, color="0.4", ls=":", lw=1)
        ax.text(z[0], coc_px, " circle of confusion", va="bottom", fontsize=8, color="0.3")
        ax.axvline(s, color="0.4", ls="--", lw=1)
        _log_ticks(ax, sorted({float(f"{r['object_distance_m']:.2g}") for r in long_rows}))
        ax.set(xlabel="object distance z (m)", ylabel="blur-circle diameter (px)",
               title=f"f = {f:g} mm focused at {s:g} m: lines thin lens c = A d1 |1/z - 1/s|,\n"
                     "dots measured (disc-ESF fit; includes diffraction and the pixel)")
        ax.title.set_fontsize(9)
        ax.grid(True, which="both", alpha=0.3)
    axes[0].legend(fontsize=8, ncol=2)
    fig.tight_layout()
    common.save_figure(fig, path, dpi=110)


def _plot_mtf50(path, long_rows, study, cfg):
    panels = _panels(study, cfg)
    from matplotlib import colormaps

    fig, axes = common.figure(1, len(panels), size=(6.0, 4.2))
    axes = axes[0]
    iso0 = (study.isos or [cfg.sensor.iso])[0]
    depths = sorted({r["object_distance_m"] for r in long_rows})
    colours = colormaps["plasma"](np.linspace(0, 0.85, len(depths)))
    for ax, (f, s) in zip(axes, panels):
        for colour, z in zip(colours, depths):
            pts = sorted((r for r in long_rows if r["focal_length_mm"] == f and r["focus_distance_m"] == s
                          and r["object_distance_m"] == z and r["iso"] == iso0), key=lambda r: r["f_number"])
            n = np.array([r["f_number"] for r in pts])
            m = np.array([r["mtf50_cy_px"] for r in pts])
            ax.plot(n, [r["mtf50_predicted_cy_px"] for r in pts], "--", color=colour, lw=0.8)
            ax.plot(n, m, "o-", color=colour, ms=4, label=f"z = {z:g} m")
            if np.any(np.isfinite(m)):
                best = int(np.nanargmax(m))
                if 0 < best < len(n) - 1:
                    ax.plot(n[best], m[best], "*", color=colour, ms=14, mec="k")
        _log_ticks(ax, study.f_numbers)
        ax.set(xlabel="f-number N", ylabel="MTF50 (cycles/pixel)",
               title=f"f = {f:g} mm focused at {s:g} m: measured (dots), thin lens x diffraction x pixel (dashed);"
                     f"\n* = optimum aperture (defocus falls as 1/N, diffraction grows as N)")
        ax.title.set_fontsize(9)
        ax.grid(True, alpha=0.3)
    axes[0].legend(fontsize=8)
    fig.tight_layout()
    common.save_figure(fig, path, dpi=110)


def _contact_sheet(path, thumbs, settings, f_numbers):
    """One row per (focal length, focus distance, ISO), one column per f-number, each image titled."""
    row_keys = list(dict.fromkeys((st.focal_length_mm, st.focus_distance_m, st.iso) for st in settings))
    columns = len(f_numbers)
    h, w = thumbs[0].shape[:2]
    fig, axes = common.figure(len(row_keys), columns, size=(2.2, 2.2 * h / w + 0.45))
    for ax in axes.ravel():
        ax.axis("off")
    for img, st in zip(thumbs, settings):
        ax = axes[row_keys.index((st.focal_length_mm, st.focus_distance_m, st.iso)), f_numbers.index(st.f_number)]
        ax.imshow(img, interpolation="nearest", cmap="gray" if img.ndim == 2 else None, vmin=0, vmax=255)
        ax.set_title(st.label.replace(" ISO", "\nISO"), fontsize=7)
    fig.tight_layout()
    common.save_figure(fig, path, dpi=110)


def main(args) -> int:
    t_start = time.perf_counter()
    cfg, study, study_dict = load(args.config)
    cells = cells_of(cfg, study)
    summary = []

    def write(results, out, session):
        summary.append(analyse(cfg, study, cells, results, out, t_start, study_dict, [args.config],
                               session.variant))

    renders = common.run_cells(args, "dof", cfg, cells, write)
    print(summary[0])
    print(renders)
    print(f"results written to {common.out_folder(args, cfg)}/ (dof_study.csv, targets.csv, plots/)")
    return 0
