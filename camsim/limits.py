"""What a run needs of the machine, estimated before it starts: memory (from the image size, the film's bands,
the spectral cube and diffraction) and disk (from the outputs of every view), so a run that cannot fit is refused
with its estimate instead of failing minutes later.

Memory, per pixel, one view at a time (views are rendered and written one after the other):

* Mitsuba's film while rendering: 16 B per band plus 16 (measured with the LLVM backend: 64 B/px for 3 bands,
  512 B/px for 30, independent of spp, which Mitsuba renders in blocks);
* camsim's copies of the channel film (two noise-budget passes and their float64 mean): 24 B per band;
* the sensor stage and the development (mosaic, noise, DN, white balance, demosaic, colour correction, the
  encoded images): 96 B;
* a spectral cube: 16 B per band plus 16 in Mitsuba and 8 B per band in camsim;
* diffraction: the FFT of the padded film in float64 and its transfer function, about 64 B per band;

plus BASE_BYTES for the interpreter, Mitsuba, Dr.Jit's LLVM backend and the libraries. Measured peaks are below
the estimate (one 1280x960 view: 0.42 GiB peak resident, VmHWM, against 0.77 GiB estimated;
``tests/camsim/test_assemble.py`` checks a run's peak).

Disk, on the file system of --out: the outputs, uncompressed, and the renders the resume journal keeps beside
them (``camsim.resume``) until they are in place.
"""
from __future__ import annotations

import os
import shutil
from pathlib import Path

BASE_BYTES = 512 << 20  # measured: about 300 MiB before the first pixel
FILM_BYTES_PER_BAND = 16 + 24
FIXED_BYTES_PER_PIXEL = 16 + 96
CUBE_BYTES_PER_BAND = 16 + 8
DIFFRACTION_BYTES_PER_BAND = 64
TRUTH_BYTES_PER_PIXEL = 7 * 4  # depth, distance, normal (3), shape index, blur circle: float32 each
ENTRY_HEADER_BYTES = 4096  # a render store entry's header line (camsim.cache)


def _gib(n: float) -> str:
    return f"{n / 2**30:.1f} GiB" if n >= 2**28 else f"{n / 2**20:.0f} MiB"


def memory_needed(cfg, channels: int) -> int:
    """Estimated peak memory [bytes] of a run of ``cfg`` whose sensor has ``channels`` channels."""
    w, h = cfg.camera.resolution
    per_pixel = FIXED_BYTES_PER_PIXEL + FILM_BYTES_PER_BAND * channels
    cube = cfg.render.spectral_cube
    if cube is not None:
        per_pixel += 16 + CUBE_BYTES_PER_BAND * cube.bands
    if cfg.camera.diffraction:
        per_pixel += DIFFRACTION_BYTES_PER_BAND * max(channels, cube.bands if cube is not None else 0)
    return BASE_BYTES + per_pixel * w * h


def available_memory() -> int:
    """Memory the system can give a new process now: MemAvailable of /proc/meminfo, else the physical total."""
    try:
        for line in Path("/proc/meminfo").read_text().splitlines():
            if line.startswith("MemAvailable:"):
                return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    return os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")


def check_memory(cfg, channels: int) -> None:
    """ConfigError (at camera.resolution) when the estimate exceeds the memory available."""
    need, have = memory_needed(cfg, channels), available_memory()
    if need > have:
        w, h = cfg.camera.resolution
        extra = (", a spectral cube" if cfg.render.spectral_cube is not None else "") + \
                (", diffraction" if cfg.camera.diffraction else "")
        raise cfg.error(("camera", "resolution"), f"a {w} x {h} px run ({channels} film bands{extra}) needs about "
                        f"{_gib(need)} of memory; this machine has {_gib(have)} available")


def disk_needed(cfg, channels: int, views: int) -> int:
    """Upper bound [bytes] of what a run writes into --out: every image of every view uncompressed (the truth maps
    too: 7 float32 per pixel)."""
    w, h = cfg.camera.resolution
    per_pixel = 3 + 2  # developed sRGB PNG and the 16-bit gray image calibration measures
    per_pixel += 2 * cfg.output.raw_png + 2 * cfg.output.dng + 4 * channels * cfg.output.radiance_exr
    per_pixel += TRUTH_BYTES_PER_PIXEL * cfg.writes_truth_maps
    if cfg.render.spectral_cube is not None:
        per_pixel += 4 * cfg.render.spectral_cube.bands
    for step in cfg.pipeline.steps or []:
        per_pixel += {"linear_exr": 12, "tiff16": 6}.get(step.get("step"), 0)
    return (per_pixel * w * h + (1 << 16)) * views


def journal_needed(cfg, channels: int, views: int) -> int:
    """Upper bound [bytes] of the renders a run keeps in its resume journal beside --out (``camsim.resume``: on
    the file system of --out, until the outputs are in place): per view its film passes of float32 channels (two
    with the noise budget, once more at the metered time when auto exposure meets motion), the spectral cube and
    the truth maps; spp: auto keeps its film, its two halves, the samples and ratio maps (``camsim.adaptive``); a
    scene, each view's luminance render (about 160 px across); each entry a header of at most ENTRY_HEADER_BYTES."""
    from .keys import time_matters

    w, h = cfg.camera.resolution
    budget = cfg.render.noise_budget  # spp: auto requires it (config.root)
    films = (3 if cfg.render.spp == "auto" else 2 if budget else 1) * \
        (2 if cfg.sensor.auto_exposure is not None and time_matters(cfg) else 1)
    per_pixel = 4 * channels * films + TRUTH_BYTES_PER_PIXEL * cfg.writes_truth_maps + 8 * (cfg.render.spp == "auto")
    entries = films + cfg.writes_truth_maps
    if cfg.render.spectral_cube is not None:
        per_pixel, entries = per_pixel + 4 * cfg.render.spectral_cube.bands, entries + 1
    per_view = per_pixel * w * h
    if cfg.scene is not None:
        f = max(1, round(w / 160))  # as capture.Camera.brightest_luminance
        per_view, entries = per_view + 4 * max(1, w // f) * max(1, h // f), entries + 1
    return (per_view + ENTRY_HEADER_BYTES * entries) * views


def check_disk(cfg, channels: int, views: int, folder: Path, journal: bool = False) -> None:
    """ConfigError when the outputs (and, with ``journal``, the renders the resume journal keeps beside them)
    cannot fit on the file system of ``folder`` (an existing folder)."""
    outputs = disk_needed(cfg, channels, views)
    kept = journal_needed(cfg, channels, views) if journal else 0
    free = shutil.disk_usage(folder).free
    if outputs + kept > free:
        w, h = cfg.camera.resolution
        also = f" and keep {_gib(kept)} of renders for --resume beside them until they are in place" if kept else ""
        raise cfg.error(("camera", "resolution"), f"{views} view{'s' if views != 1 else ''} of {w} x {h} px write up "
                        f"to {_gib(outputs)}{also}; {folder} has {_gib(free)} free")


def check_sweep_disk(source: str, cells, folder: Path) -> None:
    """ConfigError when the runs of a sweep's ``cells`` (each ``disk_bytes``) cannot fit on the file system of
    ``folder``: they are kept in the resume journal as they finish and linked into --out at the end."""
    need, free = sum(c.disk_bytes for c in cells), shutil.disk_usage(folder).free
    if need > free:
        from .config import ConfigError

        raise ConfigError(f"{source}: the {len(cells)} cells write up to {_gib(need)} (kept in the resume journal "
                          f"beside --out as they finish); {folder} has {_gib(free)} free")
