"""Shared pieces of the studies (sweeps): the study config file (a scene config plus a ``study:`` section), the
command-line arguments, CSV tables, figures, the contact sheet, and the cells a study runs on the execution
engine (``camsim.engine``). The camera a study renders and develops with is the run's (``camsim.assemble`` and
``camsim.capture.Camera``).

A study file is an ordinary scene config with one more top-level key, ``study``, validated by the study's own
pydantic model and its checks against the scene; errors name the file, line and key path like the scene
config's.
"""
from __future__ import annotations

import csv
import dataclasses
import io
from pathlib import Path

import numpy as np
from pydantic import ValidationError

from .. import config as cfgmod
from ..outdir import path_argument


def add_arguments(p) -> None:
    """The arguments of every ``camsim study NAME``."""
    p.add_argument("config", type=Path, help="study config: a scene config with a 'study:' section")
    p.add_argument("--out", type=path_argument, help="output folder (default runs/<config name>; replaced only when it "
                                            "holds an earlier camsim output)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")


def lens_at(lens0, focal_length_mm: float, f_number: float, focus_distance_m: float):
    """``lens0`` (a ThinLensCamera) at another focal length (mm), f-number and focus distance (m)."""
    return dataclasses.replace(lens0, focal_length_m=focal_length_mm * 1e-3, f_number=f_number,
                               focus_distance_m=focus_distance_m)


def out_folder(args, cfg: cfgmod.Config) -> Path:
    return args.out if args.out is not None else Path("runs") / cfg.name


def parse_study(cfg: cfgmod.Config, study_model):
    """The config's ``study`` block validated by ``study_model``; ConfigError naming key and line."""
    if cfg.study is None:
        raise cfg.error(("study",), "required key is missing (a study config needs a 'study:' mapping next to the "
                        "scene keys)")
    try:
        return study_model.model_validate(cfg.study)
    except ValidationError as exc:
        raise cfgmod.ConfigError(*cfgmod.error_lines(exc, cfg.study, cfg.source_file, cfg.line_map, study_model,
                                                     ("study",))) from None


def load_study(path: str | Path, study_model, check=None):
    """(scene Config, study settings) from a study file; ``check(cfg, study)`` adds the study's own checks."""
    cfg = cfgmod.load(path)
    study = parse_study(cfg, study_model)
    if check is not None:
        check(cfg, study)
    return cfg, study


def csv_text(rows: list[dict]) -> str:
    """One row per dict (keys of the first row as the header), floats with 6 significant digits."""
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=list(rows[0]), lineterminator="\n")
    writer.writeheader()
    for row in rows:
        writer.writerow({k: (f"{v + 0.0:.6g}" if isinstance(v, float) else v) for k, v in row.items()})
    return buf.getvalue()


def write_csv(path: Path, rows: list[dict]) -> None:
    Path(path).write_text(csv_text(rows), encoding="utf-8")


def save_figure(fig, path: Path, dpi: int = 120) -> None:
    """Save a matplotlib figure (no software or date metadata: the same figure gives the same bytes) and close
    it."""
    import matplotlib.pyplot as plt

    fig.savefig(path, dpi=dpi, metadata={"Software": None} if Path(path).suffix == ".png" else None)
    plt.close(fig)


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
        ax.imshow(img, interpolation="nearest", cmap="gray" if img.ndim == 2 else None, vmin=0, vmax=255)
        ax.set_title(label, fontsize=7)
    if title:
        fig.suptitle(title, fontsize=10)
    fig.tight_layout(rect=(0, 0, 1, 0.985 if title else 1))
    save_figure(fig, path, dpi=110)


def write_gif(frames: list[np.ndarray], path: Path, frame_s: float) -> None:
    """Animated GIF (Pillow), looping."""
    from PIL import Image

    pil = [Image.fromarray(f) for f in frames]
    pil[0].save(path, format="GIF", save_all=True, append_images=pil[1:], duration=int(round(frame_s * 1e3)),
                loop=0)


# --- studies on the execution engine (camsim.engine) -------------------------------------------------------------

def add_engine_arguments(p) -> None:
    """The arguments of every ``camsim study NAME``, the execution engine's included."""
    from .. import engine

    add_arguments(p)
    engine.add_arguments(p, "settings")


def input_digest(cfg: cfgmod.Config, path: Path) -> str:
    """The part of a cell's key every cell of a study shares: ``camsim.keys.inputs_digest`` of the study's
    config (the file and what it names, its scene as Mitsuba loads it)."""
    from .. import assemble, keys

    user = assemble.load_user_scene(cfg)[0] if cfg.scene is not None else None
    return keys.inputs_digest(cfg, user, [path])


def tasks_of(name: str, path: Path, cfg: cfgmod.Config, cells: list[dict]) -> list[dict]:
    """One engine task per cell (``cells``: dicts of plain data, each a group of settings); the worker rebuilds
    the study from the same document (``context``)."""
    import hashlib
    import json

    data, _ = cfgmod.read_document(path)
    digest = input_digest(cfg, path)
    return [{"index": i, "name": f"cell_{i:04d}", "fn": f"camsim.studies.{name}:run_cell", "cell": cell,
             "key": hashlib.sha256((digest + json.dumps(cell, sort_keys=True)).encode()).hexdigest(),
             "data": data, "source": str(path), "base_dir": str(Path(path).parent), "digest": digest}
            for i, cell in enumerate(cells)]


_CONTEXT: dict = {}


def context(task: dict, study_model, prepare=None):
    """(cfg, study, camera) of a task's study, built once per process and study (a worker runs many cells of
    one study: the scene is loaded and the kernels compiled once). ``prepare(cfg, study)`` may return a
    replacement cfg (e.g. without its study block)."""
    from .. import assemble, cache, capture, distributed

    key = (task["digest"], task.get("cache"), task.get("cache_max_bytes"))
    if _CONTEXT.get("key") != key:
        _CONTEXT.clear()
        cfg = cfgmod.parse(task["data"], task["source"], {}, task["base_dir"])
        study = parse_study(cfg, study_model)
        if prepare is not None:
            cfg = prepare(cfg, study)
        camera = capture.Camera.create(assemble.assemble(cfg), cache.Stores(distributed.render_store(task)))
        _CONTEXT.update(key=key, value=(cfg, study, camera))
    return _CONTEXT["value"]


def drawn(camera, since: dict | None = None) -> dict:
    """The render seconds and camera rays ``camera`` has drawn (since an earlier ``drawn``): a cell's share of
    the study's throughput."""
    since = since or {"render_s": 0.0, "rays": 0}
    return {"render_s": camera.render_s - since["render_s"], "rays": camera.samples - since["rays"]}


def draft_line(cfg: cfgmod.Config) -> str:
    """A draft study's first line (render.quality: draft, ``camsim.report.draft_mark``), else nothing."""
    from ..report import draft_mark

    mark = draft_mark(cfg).strip()
    return mark + "\n" if mark else ""


def render_time_text(records) -> str:
    """"render T s at R Mrays/s (N M camera rays)" of the cells' ``drawn`` records (summed: cells that ran on
    workers side by side add their seconds; None: a cell resumed from a journal that an earlier camsim wrote
    without one, not counted)."""
    from ..report import throughput_text

    records = [r for r in records if r is not None]
    render_s, rays = sum(r["render_s"] for r in records), sum(r["rays"] for r in records)
    return f"render {render_s:.1f} s" + throughput_text(render_s, rays)


def renders_since(camera, before: dict) -> dict:
    """The render counts (hits, misses) of ``camera``'s store since ``before`` (its stats then)."""
    now = camera.store.stats.as_dict()
    return {k: now[k] - before.get(k, 0) for k in now}


def run_cells(args, name: str, cfg: cfgmod.Config, cells: list[dict], analyse) -> str:
    """Run a study's ``cells`` on the engine (``--out`` checked, resumable, on Dask or serially), then
    ``analyse(results, out, session)``, which writes the outputs (``outdir.staged``) from the cells' files
    (``results``: one ``engine.Folder`` per cell). The line that says where the renders came from."""
    from .. import engine, outdir

    out = outdir.check(out_folder(args, cfg), [args.config])
    tasks = tasks_of(name, args.config, cfg, cells)
    with engine.session(out, f"study {name}", args) as session:
        session.run(tasks, f"{name} study", args.quiet)
        session.show_warnings()
        analyse([session.files(t["name"]) for t in tasks], out, session)
    return (f"renders: {session.made} made, {session.reused} from the render cache"
            + (f"; {session.resumed} of {len(tasks)} cells from the interrupted study" if session.resumed else ""))
