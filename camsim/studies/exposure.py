"""``camsim study exposure CONFIG``: a grid of f-number x exposure time x ISO over one view of the scene.

Per setting (``exposure.csv``): EV = log2(N^2/t); mean signal (expected electrons and measured DN above black);
SNR on each flat patch, measured the EMVA 1288 way from two frames (mean of their average over the temporal
noise sqrt(var(A - B) / 2)) next to the model's mu / sqrt(mu + mu_dark + sigma_read^2 + 1/(12 K^2)); the clipped
fraction; the motion blur of the motion target and of the first flat patch (image displacement over the
exposure, from the camera and target motion), and the patch's blur measured on its left edge against a render
without motion (global shutter); the defocus blur circle c = A d1 |1/z - 1/s| of the depth target and the depth of
field; patch regions and blur go through the lens's distortion (camsim.optics.projection).
Plots (``exposure.png``), a contact sheet of the developed images (``contact_sheet.png``), ``summary.txt``.

Settings whose films are the same share one render (``camsim.keys.shared_render``, from their film requests):
the film depends on the f-number (aperture, depth of field), and on the exposure time only when something moves;
ISO never. So a static scene renders once per f-number.
"""
from __future__ import annotations

import itertools
import math
import time
from typing import Annotated

import numpy as np
from pydantic import Field, model_validator

from .. import config as cfgmod
from ..measurements import patch_pixels, project_points, target_at  # the run measures patches too
from . import common

class ExposureStudy(cfgmod.Strict):
    f_numbers: list[cfgmod.FNumber] = Field(min_length=1, max_length=100,
                                                                      description="f-numbers N of the grid.")
    exposure_times_s: list[Annotated[float, Field(gt=0, le=3600)]] = Field(
        min_length=1, max_length=100, description="Exposure times of the grid, seconds.")
    isos: list[Annotated[float, Field(ge=1, le=1e6)]] = Field([100.0], min_length=1, max_length=100,
                                                              description="ISO settings of the grid.")
    flat_patches: list[Annotated[int, Field(ge=0)]] = Field([], max_length=100, description="Indices of uniform "
                                                            "emitter targets whose interior gives the SNR.")
    motion_target: Annotated[int, Field(ge=0)] | None = Field(None, description="Target whose motion blur is "
                                                             "reported (default: the first target, if any).")
    depth_target: Annotated[int, Field(ge=0)] | None = Field(None, description="Target whose defocus blur is "
                                                            "reported (default: the first target, if any).")
    margin_px: Annotated[float, Field(ge=0, le=1e4)] = Field(3.0, description="Flat patch: pixels kept clear of "
                                                                              "its (blurred) edge.")

    @model_validator(mode="after")
    def _distinct(self):
        for key in ("f_numbers", "exposure_times_s", "isos", "flat_patches"):
            if len(set(getattr(self, key))) != len(getattr(self, key)):
                raise cfgmod.Problem((key,), "has repeated values")
        return self


SETTINGS = ExposureStudy
add_arguments = common.add_engine_arguments


def check(cfg, study):
    n = len(cfg.targets)
    if n == 0 and cfg.scene is None:
        raise cfg.error(("targets",), "the exposure study needs targets or a scene: block")
    for key in ("motion_target", "depth_target"):
        if getattr(study, key) is not None and getattr(study, key) >= n:
            raise cfg.error(("study", key), f"no target {getattr(study, key)}; the scene has {n}"
                            + (f" (0..{n - 1})" if n else ""))
    for i in study.flat_patches:
        if i >= n or cfg.targets[i].type != "emitter":
            raise cfg.error(("study", "flat_patches"), f"target {i} must be an emitter (a uniform patch)")
    from_scene = cfg.scene is not None and cfg.scene.camera_from_scene
    if not from_scene and (cfg.views is None or cfg.views.poses is None or len(cfg.views.poses) != 1):
        raise cfg.error(("views",), "the exposure study needs exactly one view in views.poses"
                        + (" (or scene.camera_from_scene: true)" if cfg.scene is not None else ""))


def motion_blur_px(cfg, lens, R, t, target: dict, exposure_time_s: float) -> float:
    """Image displacement of the target's centre between shutter open and close (row of the centre)."""
    from camsim.optics.targets import target_outline_world

    from .. import keys

    centre = target_outline_world(target).mean(axis=0)[None]
    cam_motion = keys.camera_motion_of(cfg, R, t, exposure_time_s)
    uv = [project_points(lens, *cam_motion.pose_at(R, t, s), target_at(target, s, centre))[0]
          for s in (0.0, exposure_time_s)]
    return float(np.hypot(*(uv[1] - uv[0])))


def edge_shift_px(film, static, rows: slice, lo: int, hi: int) -> float:
    """Shift along x of a vertical edge between two films: the centroid of the derivative across x of the rows'
    mean profile in columns [lo, hi]. For a box-filtered render the sampled derivative of a pixel-integrated edge
    is its line spread convolved with a unit triangle, whose centroid is exact; a uniform image motion of length L
    during the exposure (a box convolution) moves it by L / 2."""
    def centroid(img):
        d = np.diff(img[rows, lo:hi + 1].mean(axis=(0, 2)))
        x = np.arange(lo, hi) + 0.5
        return float((d * x).sum() / d.sum())
    return centroid(film) - centroid(static)


def flat_patch_snr(frames, sensor, rows, cols, channel_index: int):
    """(measured SNR, predicted SNR, mean signal e-) on one CFA channel of a patch, from two frames."""
    from camsim.sensor.cfa import channel_index_map

    a, b = (f.dn[rows, cols].astype(float) for f in frames)
    chan = channel_index_map(sensor.cfa_pattern, frames[0].dn.shape, sensor.channel_names)[rows, cols]
    m = chan == channel_index
    k = frames[0].gain_dn_per_e
    dark = frames[0].metadata["dark_mean_e"]
    mean_dn = 0.5 * (a[m] + b[m]).mean() - frames[0].black_level_dn - k * dark
    noise_dn = math.sqrt(0.5 * np.var(a[m] - b[m]))
    mu = float(frames[0].electrons_mean[rows, cols][m][:, channel_index].mean())
    if mu + dark >= sensor.full_well_e or k * (mu + dark) + frames[0].black_level_dn >= frames[0].white_level_dn:
        return math.nan, math.nan, mu  # clipped: no noise left to measure
    predicted = mu / math.sqrt(mu + dark + sensor.read_noise_e ** 2 + 1.0 / (12.0 * k * k))
    return mean_dn / noise_dn, predicted, mu


def settings_of(study: ExposureStudy) -> list[tuple[float, float, float]]:
    """Every (ISO, f-number, exposure time), in the table's order."""
    return list(itertools.product(study.isos, study.f_numbers, study.exposure_times_s))


def cells_of(cfg, study: ExposureStudy) -> list[dict]:
    """The engine's cells: one per f-number, every exposure time and ISO of it (its renders, and its reference
    render without motion, are its own)."""
    return [{"f_number": n} for n in study.f_numbers]


def run_cell(task: dict) -> dict:
    """Render, expose and measure the settings of one f-number (``camsim.engine``): their table rows
    (``rows.json``) and developed images (``.npy``)."""
    from dataclasses import replace

    from camsim.optics.targets import target_outline_world
    from camsim.sensor import exposure as ex

    from .. import capture, engine, keys, seeds

    cfg, study, cam = common.context(task, ExposureStudy)
    before = cam.store.stats.as_dict()
    asm = cam.asm
    base_lens, sensor, band_scale = asm.lens, asm.sensor, asm.colour.band_scale
    R, t = asm.views[0].R, asm.views[0].t
    targets = [tg.model_dump() for tg in cfg.targets]
    green = list(sensor.channel_names).index("G") if "G" in sensor.channel_names else 0
    settings = settings_of(study)
    # Renders in order of first use over the settings: the seed and the table's render_id.
    def render_key(f_number, exposure_time_s):
        return keys.shared_render(cfg, replace(base_lens, f_number=f_number), R, t, asm.colour.bands,
                                  exposure_time_s)

    render_ids = {k: i for i, k in enumerate(dict.fromkeys(render_key(n, te) for _, n, te in settings))}
    n = task["cell"]["f_number"]
    lens = replace(base_lens, f_number=n)
    films, files, rows = {}, {}, []
    render_s = 0.0
    # Measured motion blur: the first flat patch's left edge against a render without motion (one per N), with a
    # global shutter (a rolling one adds the rows' offsets to the shift).
    measure_blur = keys.time_matters(cfg) and study.flat_patches and cfg.sensor.shutter.type == "global"
    static = None
    motion_k = study.motion_target if study.motion_target is not None else (0 if targets else None)
    depth_k = study.depth_target if study.depth_target is not None else (0 if targets else None)
    # In a scene, the per-pixel chief-ray depth (renderer.truth_maps) gives each f-number's blur-circle map.
    depth_map = None if cfg.scene is None else np.asarray(cam.truth_maps(base_lens, R, t)["depth_m"], np.float64)
    coc_limit_px = cfg.camera.circle_of_confusion_um * 1e-6 / base_lens.pixel_pitch_m[0]
    for idx, (iso, n_s, t_exp) in enumerate(settings):
        if n_s != n:
            continue
        key = render_key(n, t_exp)
        reused = key in films  # settings sharing a render all have this f-number: the cell sees them in order
        if not reused:
            t0 = time.perf_counter()
            films[key] = cam.film(lens, R, t, seeds.render_seed(cfg.seed, render_ids[key]), t_exp,
                                  label=f"render_{render_ids[key]:03d}")
            render_s += time.perf_counter() - t0
        film = films[key]
        frames = [cam.expose(film, lens, t_exp, seeds.stage_rng(cfg.seed, "sensor", idx, k), iso=iso) for k in (0, 1)]
        frame = frames[0]
        files[f"image_{idx:04d}.npy"] = engine.array_bytes(asm.preview(frame))
        sens_iso = replace(sensor, iso=iso)
        charge = capture.expected_charge_e(sens_iso, lens, film, band_scale, t_exp)
        dof = lens.depth_of_field(cfg.camera.circle_of_confusion_um * 1e-6)
        row = {"f_number": n, "exposure_time_s": t_exp, "iso": iso, "ev": float(ex.exposure_value(n, t_exp)),
               "render_id": render_ids[key], "render_reused": reused,
               "mean_signal_e": float(capture.signal_rate_e_per_s(sens_iso, lens, film, band_scale).mean()
                                      * t_exp),
               "mean_signal_dn": float(frame.dn.mean() - frame.black_level_dn),
               "clipped_fraction": ex.clipped_fraction(charge, sensor.full_well_e, sens_iso.gain_dn_per_e,
                                                       sensor.black_level_dn, sensor.white_level_dn)}
        for p in study.flat_patches:
            rs, cs = patch_pixels(cfg, lens, R, t, targets[p], t_exp, study.margin_px)
            measured, predicted, mu = flat_patch_snr(frames, sens_iso, rs, cs, green)
            row.update({f"patch{p}_signal_e": mu, f"patch{p}_snr_measured": measured,
                        f"patch{p}_snr_predicted": predicted})
        p0 = study.flat_patches[0] if study.flat_patches else None
        if p0 is not None:
            row[f"patch{p0}_motion_blur_px"] = motion_blur_px(cfg, lens, R, t, targets[p0], t_exp)
            row[f"patch{p0}_motion_blur_measured_px"] = math.nan
        if measure_blur:
            if static is None:
                t0 = time.perf_counter()
                static = render_static(cam, lens, R, t,
                                       seeds.render_seed(cfg.seed, 10_000 + study.f_numbers.index(n)))
                render_s += time.perf_counter() - t0
            patch = targets[study.flat_patches[0]]
            rs, _ = patch_pixels(cfg, lens, R, t, patch, t_exp, study.margin_px)
            u0 = project_points(lens, R, t, target_outline_world(patch))[:, 0].min()
            reach = motion_blur_px(cfg, lens, R, t, patch, t_exp) + 6.0
            lo, hi = max(int(u0 - reach), 0), min(int(u0 + reach) + 1, lens.resolution[0] - 1)
            row[f"patch{p0}_motion_blur_measured_px"] = 2.0 * abs(edge_shift_px(film, static, rs, lo, hi))
        z = math.nan if depth_k is None else float((np.asarray(targets[depth_k]["position_m"]) @ R.T + t)[2])
        row.update({"motion_blur_px": math.nan if motion_k is None else
                    motion_blur_px(cfg, lens, R, t, targets[motion_k], t_exp),
                    "depth_target_z_m": z,
                    "defocus_blur_px": math.nan if depth_k is None else
                    float(lens.blur_diameter_m(z) / lens.pixel_pitch_m[0]),
                    "dof_near_m": dof["near_m"], "dof_far_m": dof["far_m"]})
        if depth_map is not None:
            hit = np.isfinite(depth_map)
            coc = np.asarray(lens.blur_diameter_m(depth_map[hit])) / lens.pixel_pitch_m[0]
            row.update({"scene_coc_median_px": float(np.median(coc)), "scene_coc_p90_px": float(np.percentile(coc, 90)),
                        "scene_sharp_fraction": float(np.mean(coc <= coc_limit_px))})
        rows.append({"setting": idx, "row": row})
    files["rows.json"] = engine.json_bytes({"rows": rows, "renders": len(films), "statics": int(static is not None),
                                            "render_s": render_s, "variant": cam.mi.variant()})
    return {"files": files, "renders": common.renders_since(cam, before), "timings": {"render_s": render_s}}


def main(args) -> int:
    from .. import html_report, keys, outdir

    t_start = time.perf_counter()
    cfg, study = common.load_study(args.config, ExposureStudy, check)
    cells = cells_of(cfg, study)
    summary = []

    def write(results, out, session):
        entries, images, renders, statics, render_s, variant = [], {}, 0, 0, 0.0, ""
        for files in results:
            record = files.json("rows.json")
            entries += record["rows"]
            renders, statics = renders + record["renders"], statics + record["statics"]
            render_s, variant = render_s + record["render_s"], record["variant"]
            for e in record["rows"]:
                images[e["setting"]] = files.array(f"image_{e['setting']:04d}.npy")
        entries.sort(key=lambda e: e["setting"])
        rows = [e["row"] for e in entries]
        sheet = [images[e["setting"]] for e in entries]
        labels = [f"f/{r['f_number']:g} {_time_label(r['exposure_time_s'])} ISO{r['iso']:g}\n"
                  f"EV {r['ev']:.1f} clip {r['clipped_fraction']:.0%}" for r in rows]
        with outdir.staged(out, "study exposure", [args.config]) as staging:
            common.write_csv(staging / "exposure.csv", rows)
            _plots(rows, study, staging / "exposure.png")
            common.contact_sheet(sheet, labels, staging / "contact_sheet.png", columns=len(study.exposure_times_s),
                                 title=f"{cfg.name}: f-number x exposure time x ISO")
            (staging / "config.resolved.yaml").write_text(cfgmod.resolved_yaml(cfg, session.variant),
                                                           encoding="utf-8")
            wall = time.perf_counter() - t_start
            moving = keys.time_matters(cfg)
            text = (f"{len(rows)} settings, {renders} renders "
                    + (f"+ {statics} without motion (measured blur) " if statics else "")
                    + f"({'exposure time matters: something moves' if moving else 'static scene'}; "
                    "renders keyed by f-number" + (" and exposure time" if moving else "")
                    + ", ISO never re-renders)\n"
                    f"wall time {wall:.1f} s (render {render_s:.1f} s) on {variant}\n")
            (staging / "summary.txt").write_text(text)
            html_report.write(staging, f"camsim study exposure '{cfg.name}'", study=True)
        summary.append(text + f"results written to {out}/")

    renders = common.run_cells(args, "exposure", cfg, cells, write)
    print(summary[0])
    print(renders)
    return 0


def render_static(cam, lens, R, t, seed: int):
    """Film of the scene at t = 0 with nothing moving (the reference for the measured motion blur)."""
    from camsim.renderer import render

    from .. import keys

    return render.render(cam.mi, cam.scene, render.make_sensor(cam.mi, lens, R, t, cam.asm.colour.bands, cam.spp,
                                                               keys.sampler_of(cam.cfg, cam.spp)), seed)


def _time_label(t: float) -> str:
    return f"1/{1 / t:.0f} s" if t < 0.5 else f"{t:g} s"


def _log_if_positive(ax) -> str:
    """'log' where the axis's lines have a positive value to show (a setting where every patch clips has none:
    SNR 0), else 'linear'."""
    ys = [np.asarray(line.get_ydata(), float) for line in ax.get_lines()]
    return "log" if any(np.any(np.isfinite(y) & (y > 0)) for y in ys) else "linear"


def _plots(rows, study, path):
    fig, axes = common.figure(2, 3)
    ax = axes.ravel()
    col = lambda k, sel=None: np.array([r[k] for r in rows if sel is None or sel(r)])  # noqa: E731
    iso0 = study.isos[0]
    for n in study.f_numbers:
        sel = lambda r, n=n: r["f_number"] == n and r["iso"] == iso0  # noqa: E731
        ax[0].plot(col("ev", sel), col("mean_signal_e", sel), "o-", label=f"f/{n:g}")
        ax[4].plot(col("exposure_time_s", sel) * 1e3, col("motion_blur_px", sel), "-", color="0.6")
        if study.flat_patches:
            p = study.flat_patches[0]
            line, = ax[4].plot(col("exposure_time_s", sel) * 1e3, col(f"patch{p}_motion_blur_px", sel), "--",
                               label=f"f/{n:g}")
            ax[4].plot(col("exposure_time_s", sel) * 1e3, col(f"patch{p}_motion_blur_measured_px", sel), "o",
                       color=line.get_color())
        if study.flat_patches:
            p = study.flat_patches[0]
            line, = ax[1].plot(col("exposure_time_s", sel) * 1e3, col(f"patch{p}_snr_predicted", sel), "-")
            ax[1].plot(col("exposure_time_s", sel) * 1e3, col(f"patch{p}_snr_measured", sel), "o",
                       color=line.get_color(), label=f"f/{n:g}")
    ax[0].set(xlabel="EV = log2(N²/t)", ylabel="mean signal (e⁻)", yscale=_log_if_positive(ax[0]),
              title=f"Mean signal (ISO {iso0:g}): equal EV, equal signal")
    ax[1].set(xlabel="exposure time (ms)", ylabel="SNR", xscale="log", yscale=_log_if_positive(ax[1]),
              title="Flat-patch SNR: measured (o), model (-)")
    ticks = [t * 1e3 for t in study.exposure_times_s]
    ax[1].set_xticks(ticks, [f"{t:g}" for t in ticks])
    from matplotlib.ticker import NullLocator

    ax[1].xaxis.set_minor_locator(NullLocator())
    for iso in study.isos:
        sel = lambda r, iso=iso: r["iso"] == iso  # noqa: E731
        ax[2].plot(col("ev", sel), col("clipped_fraction", sel) * 100, "o", label=f"ISO {iso:g}")
        ax[3].plot(col("ev", sel), col("mean_signal_dn", sel), "o", label=f"ISO {iso:g}")
    ax[2].set(xlabel="EV", ylabel="clipped pixels (%)", title="Clipping")
    ax[3].set(xlabel="EV", ylabel="mean DN above black", yscale=_log_if_positive(ax[3]),
              title="Raw level: ISO is gain")
    ax[4].set(xlabel="exposure time (ms)", ylabel="blur length (px)", title="Motion blur: target (grey), patch: geometry (--), measured (o)")
    sel = lambda r: r["iso"] == iso0 and r["exposure_time_s"] == study.exposure_times_s[0]  # noqa: E731
    if "scene_coc_median_px" in rows[0]:  # the scene's c map: its median and 90th percentile over the image
        ax[5].plot(col("f_number", sel), col("scene_coc_median_px", sel), "o-", label="scene c, median (px)")
        ax[5].plot(col("f_number", sel), col("scene_coc_p90_px", sel), "o:", label="scene c, 90th pct (px)")
    if np.isfinite(col("defocus_blur_px", sel)).any():
        ax[5].plot(col("f_number", sel), col("defocus_blur_px", sel), "o-", label="depth target c (px)")
    ax5b = ax[5].twinx()
    far = col("dof_far_m", sel)
    ax5b.plot(col("f_number", sel), col("dof_near_m", sel), "s--", color="tab:red")
    ax5b.plot(col("f_number", sel)[np.isfinite(far)], far[np.isfinite(far)], "^--", color="tab:red")
    ax5b.set_ylabel("sharp from (s) to (^) m; no ^: to infinity", color="tab:red")
    ax[5].set(xlabel="f-number", ylabel="blur circle c = A d1 |1/z - 1/s| (px)", title="Depth of field")
    for a in ax[:6]:
        a.grid(alpha=0.3)
        if a.get_legend_handles_labels()[0]:
            a.legend(fontsize=7)
    fig.tight_layout()
    common.save_figure(fig, path)
