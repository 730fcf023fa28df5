"""Shared pieces of the studies (sweeps): the study config file (a scene config plus a ``study:`` section), the
camera the sweep renders and develops with, CSV tables, figures, the contact sheet and the progress bar.

A study file is an ordinary scene config with one more top-level key, ``study``, validated by the study's own
pydantic model; errors name the file, line and key path like the scene config's.
"""
from __future__ import annotations

import csv
import io
import os
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from pydantic import ValidationError

from .. import config as cfgmod
from .. import fsutil, yamlio


def add_arguments(p) -> None:
    """The arguments of ``camsim study exposure|dolly``."""
    p.add_argument("config", type=Path, help="study config: a scene config with a 'study:' section")
    p.add_argument("--out", type=Path, help="output folder (default runs/<config name>)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")


def load_study(path: str | Path, study_model):
    """(scene Config, study settings) from a study file; ConfigError on a bad file or key."""
    path = Path(path)
    data, lines = cfgmod.read_document(path)
    if not isinstance(data, dict) or not isinstance(data.get("study"), dict):
        raise cfgmod.ConfigError(f"{path}: study: required key is missing (a study config needs a 'study:' section "
                                 "next to the scene keys)")
    cfg = cfgmod.parse(data, str(path), lines)
    section = data["study"] or {}
    try:
        study = study_model.model_validate(section)
    except ValidationError as exc:
        err = exc.errors()[0]
        loc = ("study",) + tuple(err["loc"])
        line = yamlio.line_of(lines, loc)
        where = f"{path}:{line}" if line else str(path)
        raise cfgmod.ConfigError(f"{where}: {cfgmod._format_loc(loc)}: {cfgmod._message(err)}") from None
    return cfg, study


def progress(iterable, desc: str, quiet: bool, total: int | None = None):
    from tqdm import tqdm

    return tqdm(iterable, desc=desc, total=total, disable=quiet, file=sys.stderr, unit="setting")


def write_csv(path: Path, rows: list[dict]) -> None:
    """One row per dict (keys of the first row as the header), floats with 6 significant digits."""
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=list(rows[0]), lineterminator="\n")
    writer.writeheader()
    for row in rows:
        writer.writerow({k: (f"{v:.6g}" if isinstance(v, float) else v) for k, v in row.items()})
    fsutil.write_text(path, buf.getvalue())


def save_figure(fig, path: Path, dpi: int = 120) -> None:
    """Save a matplotlib figure atomically (temporary name, then rename) and close it."""
    import matplotlib.pyplot as plt

    path = Path(path)
    tmp = path.with_name(f".{path.stem}.tmp{path.suffix}")
    fig.savefig(tmp, dpi=dpi, metadata={"Software": None} if path.suffix == ".png" else None)
    plt.close(fig)
    os.replace(tmp, path)


def figure(rows: int = 1, cols: int = 1, size=(5.0, 3.6)):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(rows, cols, figsize=(size[0] * cols, size[1] * rows), squeeze=False)
    return fig, axes


def contact_sheet(images: list[np.ndarray], labels: list[str], path: Path, columns: int, title: str = "") -> None:
    """A grid of sRGB uint8 thumbnails, each captioned (matplotlib, one PNG)."""
    rows = -(-len(images) // columns)
    h, w = images[0].shape[:2]
    fig, axes = figure(rows, columns, size=(2.4, 2.4 * h / w + 0.35))
    for ax in axes.ravel():
        ax.axis("off")
    for ax, img, label in zip(axes.ravel(), images, labels):
        ax.imshow(img, interpolation="nearest")
        ax.set_title(label, fontsize=7)
    if title:
        fig.suptitle(title, fontsize=10)
    fig.tight_layout(rect=(0, 0, 1, 0.985 if title else 1))
    save_figure(fig, path, dpi=110)


def write_gif(frames: list[np.ndarray], path: Path, frame_s: float) -> None:
    """Animated GIF (Pillow), looping; written to a temporary name, then renamed."""
    from PIL import Image

    path = Path(path)
    tmp = path.with_name(f".{path.name}.tmp")
    pil = [Image.fromarray(f) for f in frames]
    pil[0].save(tmp, format="GIF", save_all=True, append_images=pil[1:], duration=int(round(frame_s * 1e3)),
                loop=0)
    os.replace(tmp, path)


@dataclass
class StudyCamera:
    """The renderer, sensor and development of a config, for renders with changed lens or exposure settings."""

    cfg: cfgmod.Config
    mi: object
    scene: object
    sensor: object
    bands: list
    band_scale: float
    wb: np.ndarray
    ccm: np.ndarray

    @classmethod
    def create(cls, cfg: cfgmod.Config) -> "StudyCamera":
        from camsim.optics import spectra
        from camsim.renderer import variant
        from camsim.sensor import isp

        from ..run import render_setup, sensor_of

        mi = variant.select(cfg.render.variant)
        sensor = sensor_of(cfg)
        setup = render_setup(mi, cfg, sensor)
        wavelengths = setup.wavelengths
        illum = spectra.illuminant_spd(cfg.illumination.illuminant, wavelengths, 1.0)
        qe = sensor.quantum_efficiency(wavelengths)[0]
        wb = isp.illuminant_white_balance_gains(wavelengths, qe, illum, sensor.channel_names)
        ccm = isp.fit_ccm(*isp.chart_colours(wavelengths, qe, illum)[:2])
        return cls(cfg, mi, setup.scene, sensor, setup.bands, setup.band_scale, wb, ccm)

    def render(self, cfg: cfgmod.Config, lens, R, t, exposure_time_s: float, seed: int, scene_params=None):
        """Film of one exposure of ``cfg`` (its motion, shutter and sub-frames) through ``lens``."""
        from .. import capture

        return capture.render_view(self.mi, self.scene, cfg, lens, R, t, self.bands, cfg.render.spp, seed,
                                   exposure_time_s, cfg.render.sampler, scene_params)

    def render_static(self, lens, R, t, seed: int):
        """Film of the scene at t = 0 with nothing moving (the reference for measured motion blur)."""
        from camsim.renderer import render

        return render.render(self.mi, self.scene, render.make_sensor(self.mi, lens, R, t, self.bands,
                                                                     self.cfg.render.spp, self.cfg.render.sampler),
                             seed)

    def expose(self, film, lens, exposure_time_s: float, iso: float, rng):
        """RawFrame and developed sRGB uint8 for ``film`` at the exposure time and ISO."""
        from dataclasses import replace

        from camsim.sensor import isp

        sensor = replace(self.sensor, iso=iso)
        frame = sensor.expose(film, self.band_scale, lens.f_number, lens.focal_length_m, lens.image_distance_m,
                              exposure_time_s, rng)
        camera_rgb = isp.develop(frame.dn, frame.cfa_pattern, frame.black_level_dn, frame.white_level_dn,
                                 wb_gains=self.wb, channel_names=frame.channel_names)
        return frame, isp.to_srgb8(isp.apply_ccm(camera_rgb, self.ccm))
