"""``camsim study exposure CONFIG``: a grid of f-number x exposure time x ISO over one view of the scene.

Per setting (``exposure.csv``): EV = log2(N^2/t); mean signal (expected electrons and measured DN above black);
SNR on each flat patch, measured the EMVA 1288 way from two frames (mean of their average over the temporal
noise sqrt(var(A - B) / 2)) next to the model's mu / sqrt(mu + mu_dark + sigma_read^2 + 1/(12 K^2)); the clipped
fraction; the motion blur of the motion target and of the first flat patch (image displacement over the
exposure, from the camera and target motion), and the patch's blur measured on its left edge against a render
without motion (global shutter); the defocus blur circle c = A d1 |1/z - 1/s| of the depth target and the depth of
field; patch regions and blur go through the lens's distortion (camsim.optics.projection); the relative
illumination at the image's corner for the f-number (the lens's own: cos^4 for the thin lens, traced through a
real lens, whose mechanical vignetting shrinks as it stops down, lensfun's measured one).
Plots (``exposure.png``), a contact sheet of the developed images (``contact_sheet.png``), ``summary.txt``.

Settings whose films are the same share one render (``camsim.keys.shared_render``, from their film requests):
the film depends on the f-number (aperture, depth of field), and on the exposure time only when something moves;
ISO never. So a static scene renders once per f-number.
"""
from __future__ import annotations

import dataclasses
import itertools
import math
import time
from typing import Annotated

import numpy as np
from pydantic import Field, model_validator

from .. import config as cfgmod
from .. import keys, seeds
from ..report import draft_mark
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


@dataclasses.dataclass
class _Cell:
    """What the settings of one f-number share: the camera and its lens at N, the view, the targets, the renders
    made so far and the reference without motion."""

    cfg: cfgmod.Config
    study: ExposureStudy
    cam: object
    n: float
    lens: object
    targets: list
    green: int                   # the channel the flat patches' SNR is measured in
    render_ids: dict             # film key -> its render's seed and the table's render_id (order of first use)
    measure_blur: bool
    motion_k: int | None
    depth_k: int | None
    depth_map: np.ndarray | None  # in a scene, the per-pixel chief-ray depth: each f-number's blur-circle map
    coc_limit_px: float
    films: dict = dataclasses.field(default_factory=dict)
    static: np.ndarray | None = None
    corner: float | None = None

    @property
    def view(self):
        return self.cam.asm.views[0]

    @property
    def corner_illumination(self) -> float:
        """E / E(0) at the image's corner for this f-number: vignetting against the f-number (a real lens's
        mechanical vignetting shrinks as it stops down; the thin lens's cos^4 does not change)."""
        if self.corner is None:   # once per cell (a real lens traces it)
            self.corner = float(np.ravel(self.lens.relative_illumination(self.lens.corner_radius_m()))[0])
        return self.corner

    def key(self, f_number: float, exposure_time_s: float):
        """The film's key (``keys.shared_render``): the settings with the same key share one render."""
        v = self.view
        return keys.shared_render(self.cfg, dataclasses.replace(self.cam.asm.lens, f_number=f_number), v.R, v.t,
                                  self.cam.asm.colour.bands, exposure_time_s)


def _cell(cfg, study, cam, n: float) -> _Cell:
    asm = cam.asm
    base_lens, sensor, view = asm.lens, asm.sensor, asm.views[0]
    targets = [tg.model_dump() for tg in cfg.targets]
    c = _Cell(cfg, study, cam, n, dataclasses.replace(base_lens, f_number=n), targets,
              list(sensor.channel_names).index("G") if "G" in sensor.channel_names else 0, {},
              # Measured motion blur: the first flat patch's left edge against a render without motion (one per
              # N), with a global shutter (a rolling one adds the rows' offsets to the shift).
              keys.time_matters(cfg) and study.flat_patches and cfg.sensor.shutter.type == "global",
              study.motion_target if study.motion_target is not None else (0 if targets else None),
              study.depth_target if study.depth_target is not None else (0 if targets else None),
              None if cfg.scene is None else
              np.asarray(cam.truth_maps(base_lens, view.R, view.t)["depth_m"], np.float64),
              cfg.camera.circle_of_confusion_um * 1e-6 / base_lens.pixel_pitch_m[0])
    c.render_ids = {k: i for i, k in enumerate(dict.fromkeys(c.key(n_s, te) for _, n_s, te in settings_of(study)))}
    return c


def _film(c: _Cell, t_exp: float):
    """(film key, film, reused): settings sharing a render all have this f-number, so the cell sees them in order."""
    key = c.key(c.n, t_exp)
    reused = key in c.films
    if not reused:
        c.films[key] = c.cam.film(c.lens, c.view.R, c.view.t, seeds.render_seed(c.cfg.seed, c.render_ids[key]), t_exp,
                                  label=f"render_{c.render_ids[key]:03d}")
    return key, c.films[key], reused


def _patch_columns(c: _Cell, row: dict, film, frames, sens_iso, t_exp: float) -> None:
    """Each flat patch's signal and SNR (measured, predicted), and the first one's motion blur."""
    lens, v, study = c.lens, c.view, c.study
    for p in study.flat_patches:
        rs, cs = patch_pixels(c.cfg, lens, v.R, v.t, c.targets[p], t_exp, study.margin_px)
        measured, predicted, mu = flat_patch_snr(frames, sens_iso, rs, cs, c.green)
        row.update({f"patch{p}_signal_e": mu, f"patch{p}_snr_measured": measured,
                    f"patch{p}_snr_predicted": predicted})
    p0 = study.flat_patches[0] if study.flat_patches else None
    if p0 is not None:
        row[f"patch{p0}_motion_blur_px"] = motion_blur_px(c.cfg, lens, v.R, v.t, c.targets[p0], t_exp)
        row[f"patch{p0}_motion_blur_measured_px"] = math.nan
    if c.measure_blur:
        row[f"patch{p0}_motion_blur_measured_px"] = _measured_motion_blur(c, film, t_exp)


def _measured_motion_blur(c: _Cell, film, t_exp: float) -> float:
    """The first flat patch's left edge in ``film`` against the cell's render without motion (made once)."""
    from camsim.optics.targets import target_outline_world

    lens, v, study = c.lens, c.view, c.study
    if c.static is None:
        c.static = render_static(c.cam, lens, v.R, v.t,
                                 seeds.render_seed(c.cfg.seed, 10_000 + study.f_numbers.index(c.n)))
    patch = c.targets[study.flat_patches[0]]
    rs, _ = patch_pixels(c.cfg, lens, v.R, v.t, patch, t_exp, study.margin_px)
    u0 = project_points(lens, v.R, v.t, target_outline_world(patch))[:, 0].min()
    reach = motion_blur_px(c.cfg, lens, v.R, v.t, patch, t_exp) + 6.0
    lo, hi = max(int(u0 - reach), 0), min(int(u0 + reach) + 1, lens.resolution[0] - 1)
    return 2.0 * abs(edge_shift_px(film, c.static, rs, lo, hi))


def _blur_columns(c: _Cell, row: dict, t_exp: float) -> None:
    """The motion target's blur, the depth target's defocus blur, the depth of field and, in a scene, the
    blur-circle map's median, 90th percentile and sharp fraction."""
    lens, v = c.lens, c.view
    dof = lens.depth_of_field(c.cfg.camera.circle_of_confusion_um * 1e-6)
    z = math.nan if c.depth_k is None else float((np.asarray(c.targets[c.depth_k]["position_m"]) @ v.R.T + v.t)[2])
    row.update({"motion_blur_px": math.nan if c.motion_k is None else
                motion_blur_px(c.cfg, lens, v.R, v.t, c.targets[c.motion_k], t_exp),
                "depth_target_z_m": z,
                "defocus_blur_px": math.nan if c.depth_k is None else
                float(lens.blur_diameter_m(z) / lens.pixel_pitch_m[0]),
                "dof_near_m": dof["near_m"], "dof_far_m": dof["far_m"]})
    if c.depth_map is not None:
        hit = np.isfinite(c.depth_map)
        coc = np.asarray(lens.blur_diameter_m(c.depth_map[hit])) / lens.pixel_pitch_m[0]
        row.update({"scene_coc_median_px": float(np.median(coc)), "scene_coc_p90_px": float(np.percentile(coc, 90)),
                    "scene_sharp_fraction": float(np.mean(coc <= c.coc_limit_px))})


def _run_setting(c: _Cell, idx: int, iso: float, t_exp: float, files: dict) -> dict:
    """Render (or reuse), expose twice and measure one setting: its row of exposure.csv."""
    from camsim.sensor import exposure as ex

    from .. import capture, engine

    asm, lens = c.cam.asm, c.lens
    sensor, band_scale = asm.sensor, asm.colour.band_scale
    key, film, reused = _film(c, t_exp)
    frames = [c.cam.expose(film, lens, t_exp, seeds.stage_rng(c.cfg.seed, "sensor", idx, k), iso=iso)
              for k in (0, 1)]
    frame = frames[0]
    files[f"image_{idx:04d}.npy"] = engine.array_bytes(asm.preview(frame))
    sens_iso = dataclasses.replace(sensor, iso=iso)
    charge = capture.expected_charge_e(sens_iso, lens, film, band_scale, t_exp)
    row = {"f_number": c.n, "exposure_time_s": t_exp, "iso": iso, "ev": float(ex.exposure_value(c.n, t_exp)),
           "render_id": c.render_ids[key], "render_reused": reused,
           "mean_signal_e": float(capture.signal_rate_e_per_s(sens_iso, lens, film, band_scale).mean() * t_exp),
           "mean_signal_dn": float(frame.dn.mean() - frame.black_level_dn),
           "clipped_fraction": ex.clipped_fraction(charge, sensor.full_well_e, sens_iso.gain_dn_per_e,
                                                   sensor.black_level_dn, sensor.white_level_dn),
           "corner_relative_illumination": c.corner_illumination}
    _patch_columns(c, row, film, frames, sens_iso, t_exp)
    _blur_columns(c, row, t_exp)
    return row


def run_cell(task: dict) -> dict:
    """Render, expose and measure the settings of one f-number (``camsim.engine``): their table rows
    (``rows.json``) and developed images (``.npy``)."""
    from .. import engine

    cfg, study, cam = common.context(task, ExposureStudy)
    before, start = cam.store.stats.as_dict(), common.drawn(cam)
    c = _cell(cfg, study, cam, task["cell"]["f_number"])
    files = {}
    rows = [{"setting": idx, "row": _run_setting(c, idx, iso, t_exp, files)}
            for idx, (iso, n_s, t_exp) in enumerate(settings_of(study)) if n_s == c.n]
    drawn = common.drawn(cam, start)
    files["rows.json"] = engine.json_bytes({"rows": rows, "renders": len(c.films), "statics": int(c.static is not None),
                                            "drawn": drawn, "variant": cam.mi.variant()})
    return {"files": files, "renders": common.renders_since(cam, before), "timings": {"render_s": drawn["render_s"]}}


def _collect(results) -> dict:
    """The cells' files gathered: rows and images in setting order, renders (with motion and without), render
    time and the variant."""
    entries, images, got = [], {}, {"renders": 0, "statics": 0, "drawn": [], "variant": ""}
    for files in results:
        record = files.json("rows.json")
        entries += record["rows"]
        got["renders"], got["statics"] = got["renders"] + record["renders"], got["statics"] + record["statics"]
        got["variant"] = record["variant"]
        got["drawn"].append(record.get("drawn"))
        for e in record["rows"]:
            images[e["setting"]] = files.array(f"image_{e['setting']:04d}.npy")
    entries.sort(key=lambda e: e["setting"])
    got["rows"] = [e["row"] for e in entries]
    got["sheet"] = [images[e["setting"]] for e in entries]
    return got


def _summary(cfg, got: dict, wall: float) -> str:
    moving = keys.time_matters(cfg)
    statics = got["statics"]
    return (f"{len(got['rows'])} settings, {got['renders']} renders "
            + (f"+ {statics} without motion (measured blur) " if statics else "")
            + f"({'exposure time matters: something moves' if moving else 'static scene'}; "
            "renders keyed by f-number" + (" and exposure time" if moving else "")
            + ", ISO never re-renders)\n"
            f"wall time {wall:.1f} s ({common.render_time_text(got['drawn'])}) on {got['variant']}\n")


def analyse(cfg, study: ExposureStudy, results, out, t_start: float, inputs=(), variant: str | None = None) -> str:
    """The study's outputs from its cells' files, all in ``out`` at once; summary.txt's text."""
    from .. import html_report, outdir

    got = _collect(results)
    rows = got["rows"]
    labels = [f"f/{r['f_number']:g} {_time_label(r['exposure_time_s'])} ISO{r['iso']:g}\n"
              f"EV {r['ev']:.1f} clip {r['clipped_fraction']:.0%}" for r in rows]
    with outdir.staged(out, "study exposure", inputs) as staging:
        common.write_csv(staging / "exposure.csv", rows)
        _plots(rows, study, staging / "exposure.png")
        common.contact_sheet(got["sheet"], labels, staging / "contact_sheet.png", columns=len(study.exposure_times_s),
                             title=f"{cfg.name}: f-number x exposure time x ISO")
        (staging / "config.resolved.yaml").write_text(cfgmod.resolved_yaml(cfg, variant), encoding="utf-8")
        text = common.draft_line(cfg) + _summary(cfg, got, time.perf_counter() - t_start)
        (staging / "summary.txt").write_text(text)
        html_report.write(staging, f"{draft_mark(cfg)}camsim study exposure '{cfg.name}'", study=True)
    return text


def run(args) -> list[str]:
    """The study of ``args.config`` written to its output folder; the lines ``camsim study`` prints."""
    t_start = time.perf_counter()
    cfg, study = common.load_study(args.config, ExposureStudy, check)
    cells = cells_of(cfg, study)
    summary = []

    def write(results, out, session):
        text = analyse(cfg, study, results, out, t_start, [args.config], session.variant)
        summary.append(text + f"results written to {out}/")

    renders = common.run_cells(args, "exposure", cfg, cells, write)
    return [summary[0], renders]


def render_static(cam, lens, R, t, seed: int):
    """Film of the scene at t = 0 with nothing moving (the reference for the measured motion blur): render.spp
    samples, or with spp: auto the least square count (multijitter's strata) at or above the mean of the moving
    film just rendered; its rays and seconds count in the camera's throughput."""
    from camsim.renderer import render

    from .. import adaptive

    spp = cam.spp if cam.spp is not None else \
        adaptive.base_pass("multijitter", 1, math.ceil(cam.last_adaptive.record["spp_mean"]))  # spp: auto
    t0 = time.perf_counter()
    film = render.render(cam.mi, cam.scene, render.make_sensor(cam.mi, lens, R, t, cam.asm.colour.bands, spp,
                                                               keys.sampler_of(cam.cfg, spp)), seed)
    cam.count_render(t0, spp * lens.resolution[0] * lens.resolution[1])
    return film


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
    ax[4].set(xlabel="exposure time (ms)", ylabel="blur length (px)",
              title="Motion blur: target (grey), patch: geometry (--), measured (o)")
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
