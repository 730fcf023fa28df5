"""``camsim study dolly CONFIG``: the dolly zoom (perspective is set by the viewpoint, not the focal length).

The camera backs away from the subject along its view axis while the focal length grows, focused on the subject,
so the subject's image keeps its size: a plane at distance D through a thin lens focused on it images at scale
d1 / D = f / (D - f) (d1 = f D / (D - f)); keeping that equal to the first frame's m_0 = f_0 / (D_0 - f_0) gives
D = f (1 + 1/m_0). The background at distance D + g images at d1 / (D + g), which grows with f: the background
looms while the subject stays put (Hitchcock's "Vertigo" shot).

Per frame (``dolly.csv``): focal length, camera distance, image distance, field of view (horizontal, vertical,
diagonal, 2 atan(w / 2 d1)), the subject's and background's image widths measured on the noise-free render
(sub-pixel: the summed contrast of a row across the object over the object's step) and predicted; plots
(``dolly.png``: sizes and field of view against focal length), the developed frames (``frames/frame_NNN.png``)
and ``dolly.gif``.
"""
from __future__ import annotations

import time
from typing import Annotated

import numpy as np
from pydantic import Field, model_validator

from .. import config as cfgmod
from ..report import draft_mark
from . import common

class DollyStudy(cfgmod.Strict):
    focal_lengths_mm: tuple[Annotated[float, Field(ge=0.1, le=1e4)], Annotated[float, Field(ge=0.1, le=1e4)]] = \
        Field(description="First and last focal length, mm.")
    frames: Annotated[int, Field(ge=2, le=240)] = Field(12, description="Number of frames.")
    subject_target: Annotated[int, Field(ge=0)] = Field(0, description="Emitter target that keeps its size.")
    background_target: Annotated[int, Field(ge=0)] = Field(1, description="Emitter target behind the subject.")
    subject_distance_m: Annotated[float, Field(gt=0, le=1e6)] = Field(
        description="Camera-to-subject distance at the first focal length, m.")
    gif_frame_s: Annotated[float, Field(gt=0, le=60)] = Field(0.15, description="Duration of one GIF frame, s.")

    @model_validator(mode="after")
    def _ordered(self):
        if self.focal_lengths_mm[0] >= self.focal_lengths_mm[1]:
            raise cfgmod.Problem(("focal_lengths_mm",), f"must be [shortest, longest]; got "
                                 f"{list(self.focal_lengths_mm)}")
        return self


SETTINGS = DollyStudy


def dolly_distances_m(focal_lengths_m, f0_m: float, d0_m: float) -> np.ndarray:
    """Camera-to-subject distance that keeps the image scale m_0 = f_0 / (D_0 - f_0): D = f (1 + 1/m_0)."""
    m0 = f0_m / (d0_m - f0_m)
    return np.asarray(focal_lengths_m, float) * (1.0 + 1.0 / m0)


def row_width_px(row: np.ndarray, inside: float, outside: float) -> float:
    """Width of a uniform object on a row of a box-filtered render: sum of (v - outside) / (inside - outside);
    each edge pixel contributes its covered fraction, so the sum is the sub-pixel width."""
    return float(((row - outside) / (inside - outside)).sum())


def check(cfg, study):
    n = len(cfg.targets)
    for key in ("subject_target", "background_target"):
        i = getattr(study, key)
        if i >= n or cfg.targets[i].type != "emitter":
            raise cfg.error(("study", key), f"target {i} must be an emitter (uniform, for the size measurement)")
    if study.subject_target == study.background_target:
        raise cfg.error(("study", "background_target"), "must differ from subject_target")
    if cfg.views.poses is None or len(cfg.views.poses) != 1:
        raise cfg.error(("views",), "the dolly study needs exactly one view in views.poses (its direction)")
    subj, back = cfg.targets[study.subject_target], cfg.targets[study.background_target]
    if any(subj.rotation_deg) or any(back.rotation_deg):
        raise cfg.error(("targets",), "the dolly study's subject and background must face the camera "
                        "(rotation_deg [0, 0, 0])")
    if study.subject_distance_m * 1e3 <= study.focal_lengths_mm[0]:
        raise cfg.error(("study", "subject_distance_m"), "must exceed the first focal length")
    if any(cfg.camera.distortion_coefficients) or cfg.camera.chromatic_aberration is not None:
        raise cfg.error(("camera",), "the dolly study measures image widths through an ideal lens; remove "
                        "camera.distortion and camera.chromatic_aberration")


def geometry(cfg, study: DollyStudy) -> dict:
    """The dolly's path: the view axis (from the configured camera position towards the subject's centre), the
    subject-to-background gap along it, and per frame the focal length and camera distance."""
    p0 = cfg.views.poses[0]
    subj, back = cfg.targets[study.subject_target], cfg.targets[study.background_target]
    centre = np.asarray(subj.position_m, float)
    axis = centre - np.asarray(p0.position_m, float)
    axis /= np.linalg.norm(axis)
    gap = float(np.dot(np.asarray(back.position_m) - centre, axis))
    if gap <= 0:
        raise cfg.error(("targets", study.background_target), "the background must lie behind the subject")
    focal = np.linspace(*study.focal_lengths_mm, study.frames) * 1e-3
    return {"centre": centre, "axis": axis, "gap": gap, "up": p0.up, "focal": focal,
            "distances": dolly_distances_m(focal, focal[0], study.subject_distance_m)}


def run_cell(task: dict) -> dict:
    """One frame (``camsim.engine``): rendered, exposed, developed (``frame.npy``) and measured (``row.json``)."""
    from dataclasses import replace

    from camsim.optics import poses

    from .. import engine, seeds

    cfg, study, cam = common.context(task, DollyStudy)
    before, start = cam.store.stats.as_dict(), common.drawn(cam)
    g = geometry(cfg, study)
    k = task["cell"]["frame"]
    f, D = float(g["focal"][k]), float(g["distances"][k])
    lens = replace(cam.asm.lens, focal_length_m=f, focus_distance_m=D)
    R, t = poses.look_at(g["centre"] - D * g["axis"], g["centre"], g["up"])
    film = cam.film(lens, R, t, seeds.render_seed(cfg.seed, k), cfg.sensor.exposure_time_s, label=f"frame_{k:03d}")
    frame = cam.expose(film, lens, cfg.sensor.exposure_time_s, seeds.stage_rng(cfg.seed, "sensor", k))
    subj, back = cfg.targets[study.subject_target], cfg.targets[study.background_target]
    row = _measure(cfg, lens, R, t, film, subj, back, D, g["gap"]) | {"frame": k}
    return {"files": {"frame.npy": engine.array_bytes(cam.asm.preview(frame)),
                      "row.json": engine.json_bytes({"row": row, "variant": cam.mi.variant(),
                                                     "drawn": common.drawn(cam, start)})},
            "renders": common.renders_since(cam, before)}


def run(args) -> list[str]:
    """The study of ``args.config`` written to its output folder; the lines ``camsim study`` prints."""
    from camsim.sensor import io as sensor_io

    from .. import html_report, outdir

    t_start = time.perf_counter()
    cfg, study = common.load_study(args.config, DollyStudy, check)
    g = geometry(cfg, study)
    focal, distances = g["focal"], g["distances"]
    summary = []

    def write(results, out, session):
        records = [files.json("row.json") for files in results]
        rows = [r["row"] for r in records]
        frames_srgb = [files.array("frame.npy") for files in results]
        with outdir.staged(out, "study dolly", [args.config]) as staging:
            (staging / "frames").mkdir()
            for k, img in enumerate(frames_srgb):
                sensor_io.write_srgb_png(staging / "frames" / f"frame_{k:03d}.png", img)
            common.write_gif(frames_srgb, staging / "dolly.gif", study.gif_frame_s)
            ordered = [{"frame": r["frame"], **{k: v for k, v in r.items() if k != "frame"}} for r in rows]
            common.write_csv(staging / "dolly.csv", ordered)
            _plot(rows, staging / "dolly.png")
            (staging / "config.resolved.yaml").write_text(cfgmod.resolved_yaml(cfg, session.variant),
                                                           encoding="utf-8")
            s = np.array([r["subject_width_px"] for r in rows])
            b = np.array([r["background_width_px"] for r in rows])
            text = (f"{common.draft_line(cfg)}{study.frames} frames, f = {focal[0] * 1e3:g}..{focal[-1] * 1e3:g} mm, "
                    f"camera {distances[0]:.3f}..{distances[-1]:.3f} m from the subject\n"
                    f"subject width {s.min():.2f}..{s.max():.2f} px (largest deviation from frame 0: "
                    f"{np.abs(s / s[0] - 1).max() * 100:.3f} %)\n"
                    f"background width {b[0]:.2f} -> {b[-1]:.2f} px (magnification x{b[-1] / b[0]:.3f})\n"
                    f"horizontal field of view {rows[0]['fov_h_deg']:.2f} -> {rows[-1]['fov_h_deg']:.2f} deg\n"
                    f"wall time {time.perf_counter() - t_start:.1f} s "
                    f"({common.render_time_text([r.get('drawn') for r in records])}) on {records[0]['variant']}\n")
            (staging / "summary.txt").write_text(text)
            html_report.write(staging, f"{draft_mark(cfg)}camsim study dolly '{cfg.name}'", study=True)
        summary.append(text + f"results written to {out}/")

    renders = common.run_cells(args, "dolly", cfg, [{"frame": k} for k in range(study.frames)], write)
    return [summary[0], renders]


def _measure(cfg, lens, R, t, film, subj, back, D, gap) -> dict:
    """Measured and predicted image widths of subject and background on the noise-free film, divided by the
    cos^4 falloff of each pixel's chief ray (so a uniform emitter gives a flat level)."""
    from camsim.optics.projection import project

    K = lens.K
    h, w = film.shape[:2]
    v, u = np.mgrid[0:h, 0:w]
    d1 = lens.image_distance_m
    r2 = ((u - K[0, 2]) * lens.pixel_pitch_m[0]) ** 2 + ((v - K[1, 2]) * lens.pixel_pitch_m[1]) ** 2
    img = film.mean(axis=2) / (d1 * d1 / (r2 + d1 * d1)) ** 2
    scale_s, scale_b = lens.image_distance_m / D, lens.image_distance_m / (D + gap)
    sw_px = subj.size_m[0] * scale_s / lens.pixel_pitch_m[0]
    bw_px = back.size_m[0] * scale_b / lens.pixel_pitch_m[0]
    # Rows: through the subject's centre, and halfway between the subject's and the background's top edges.
    (u_s, v_s), (_, v_b) = project(K, lens.distortion, R, t, np.array([subj.position_m, back.position_m]))[0]
    top_s = v_s - 0.5 * subj.size_m[1] * scale_s / lens.pixel_pitch_m[1]
    top_b = v_b - 0.5 * back.size_m[1] * scale_b / lens.pixel_pitch_m[1]
    r_s, r_b = int(round(v_s)), int(round(0.5 * (top_s + top_b)))
    if not 1 <= top_b + 1 < r_b < top_s - 1:
        raise cfg.error(("targets",), "the background must show above the subject in every frame (make it "
                        "taller or the subject shorter)")
    band = slice(max(int(u_s - 0.6 * sw_px), 0), min(int(u_s + 0.6 * sw_px) + 1, img.shape[1]))
    bg_level = np.median(img[r_b - 1:r_b + 2, int(round(u_s)) - 2:int(round(u_s)) + 3])
    inner = img[r_s - 1:r_s + 2, int(u_s - 0.25 * sw_px):int(u_s + 0.25 * sw_px)]
    subject = row_width_px(img[r_s - 1:r_s + 2, band].mean(axis=0), float(np.median(inner)), float(bg_level))
    background = row_width_px(img[r_b - 1:r_b + 2].mean(axis=0), float(bg_level), 0.0)
    fov = lens.fov_deg()
    return {"focal_length_mm": lens.focal_length_m * 1e3, "camera_distance_m": D,
            "image_distance_mm": lens.image_distance_m * 1e3, "fov_h_deg": fov["horizontal"],
            "fov_v_deg": fov["vertical"], "fov_d_deg": fov["diagonal"],
            "subject_width_px": subject, "subject_width_predicted_px": sw_px,
            "background_width_px": background, "background_width_predicted_px": bw_px}


def _plot(rows, path):
    fig, axes = common.figure(1, 2)
    f = [r["focal_length_mm"] for r in rows]
    ax = axes[0, 0]
    ax.plot(f, [r["subject_width_px"] for r in rows], "o", color="tab:blue", label="subject (measured)")
    ax.plot(f, [r["subject_width_predicted_px"] for r in rows], "-", color="tab:blue", label="subject: d1 W / D")
    ax.plot(f, [r["background_width_px"] for r in rows], "s", color="tab:orange", label="background (measured)")
    ax.plot(f, [r["background_width_predicted_px"] for r in rows], "-", color="tab:orange",
            label="background: d1 W / (D + g)")
    ax.set(xlabel="focal length (mm)", ylabel="image width (px)", title="Dolly zoom: subject fixed, background "
                                                                        "grows")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)
    ax = axes[0, 1]
    for key, label in (("fov_h_deg", "horizontal"), ("fov_v_deg", "vertical"), ("fov_d_deg", "diagonal")):
        ax.plot(f, [r[key] for r in rows], "o-", label=label)
    ax2 = ax.twinx()
    ax2.plot(f, [r["camera_distance_m"] for r in rows], "k--", label="camera distance")
    ax2.set_ylabel("camera-to-subject distance (m), dashed")
    ax.set(xlabel="focal length (mm)", ylabel="field of view (deg)", title="Field of view per frame")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)
    fig.tight_layout()
    common.save_figure(fig, path)
