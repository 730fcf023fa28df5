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
the estimate (1280x960: 0.6 GiB measured, 0.8 GiB estimated; ``tests/test_assembly.py`` checks a run's peak).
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
    """Upper bound [bytes] of what a run writes: every image of every view uncompressed."""
    w, h = cfg.camera.resolution
    per_pixel = 3 + 2  # developed sRGB PNG and the 16-bit gray image calibration measures
    per_pixel += 2 * cfg.output.raw_png + 2 * cfg.output.dng + 4 * channels * cfg.output.radiance_exr
    if cfg.render.spectral_cube is not None:
        per_pixel += 4 * cfg.render.spectral_cube.bands
    for step in cfg.pipeline.steps or []:
        per_pixel += {"linear_exr": 12, "tiff16": 6}.get(step.get("step"), 0)
    return (per_pixel * w * h + (1 << 16)) * views


def check_disk(cfg, channels: int, views: int, folder: Path) -> None:
    """ConfigError when the outputs cannot fit on the file system of ``folder`` (an existing folder)."""
    need, free = disk_needed(cfg, channels, views), shutil.disk_usage(folder).free
    if need > free:
        raise cfg.error(("camera", "resolution"), f"{views} views of {cfg.camera.resolution[0]} x "
                        f"{cfg.camera.resolution[1]} px write up to {_gib(need)}; {folder} has {_gib(free)} free")
