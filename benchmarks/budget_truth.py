"""Whether spp: auto met its noise budget, measured independently of its own report: N adaptive renders of one
view with different seeds; per pixel, the variance of the estimate across them (the allocation's own scatter
included) against alpha^2 x the pixel's photon shot-noise variance (k x film, electrons), in the channel it records.

A render's own report (``budget_ratio`` in render/VIEW_samples.exr) pools the two halves of each pixel over 5 x 5
pixels: one degree of freedom each, and with a path tracer's heavy tails far fewer in effect. N renders give N - 1
per pixel, (N - 1) w^2 pooled over w x w. Printed: the fraction of pixels within the budget per pixel and pooled,
by samples drawn, against the renders' own reports, and how much the allocation scatters between seeds.

    python benchmarks/budget_truth.py [CONFIG] [--size 64] [--renders 8] [--max-spp 8192]

CONFIG defaults to scenes/cornell_box.yaml; ``--size S`` renders the centre S x S pixels of its view (the pitch
kept: the same electrons per pixel as the full view, so the same need).
"""
from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("config", nargs="?", default=str(ROOT / "scenes" / "cornell_box.yaml"))
    ap.add_argument("--size", type=int, default=64, help="the centre S x S pixels of the view")
    ap.add_argument("--whole", action="store_true", help="the whole view at S x S instead: the pitch scaled to "
                    "the same field of view and the exposure time by the inverse pixel area (the same electrons "
                    "per pixel as the full view, so about the same need)")
    ap.add_argument("--renders", type=int, default=8)
    ap.add_argument("--max-spp", type=int, default=None, help="render.max_spp (default: the config's)")
    a = ap.parse_args()

    import cv2

    from camsim import assemble, capture
    from camsim import config as cfgmod

    cfg = cfgmod.load(a.config)
    render = {"max_spp": a.max_spp} if a.max_spp else {}
    w, h = cfg.camera.resolution
    # the centre crop: the same pitch and principal point offset, fewer pixels; or the whole view in bigger pixels
    size = (min(a.size, w), min(a.size, h))
    scale = (w / size[0]) if a.whole else 1.0
    camera = cfg.camera.model_copy(update={"resolution": size, "pixel_pitch_um": cfg.camera.pixel_pitch_um * scale})
    sensor = cfg.sensor.model_copy(update={"exposure_time_s": cfg.sensor.exposure_time_s / scale ** 2})
    cfg = cfg.model_copy(update={"camera": camera, "sensor": sensor,
                                 "render": cfg.render.model_copy(update=render)})
    if cfg.render.spp != "auto":
        raise SystemExit("budget_truth: the config must render with spp: auto")
    cam = capture.Camera.create(assemble.assemble(cfg), None)
    lens, view, t_exp = cam.asm.lens, cam.asm.views[0], cfg.sensor.exposure_time_s
    if cfg.sensor.auto_exposure is not None:
        raise SystemExit("budget_truth: auto exposure changes k with each pilot; give the config an exposure time")
    k = np.asarray(cam._electrons_per_unit(lens, t_exp)(np.zeros((1, 1, len(cam.asm.sensor.channel_names)))),
                   np.float64)
    films, reports, spps, seconds, rays = [], [], [], 0.0, 0
    for s in range(a.renders):
        t0 = time.perf_counter()
        r = cam.adaptive_film(lens, view.R, view.t, 1000 + s, t_exp, f"seed{s}")
        seconds += time.perf_counter() - t0
        rays += r.record["samples"] + r.record["pilot_samples"]
        films.append(r.film.astype(np.float64))
        reports.append(r.ratio_map)
        spps.append(r.spp_map)
    films, reports, spps = np.array(films), np.array(reports), np.array(spps)
    alpha2 = r.record["alpha2"]
    var, signal = films.var(axis=0, ddof=1) * k * k, films.mean(axis=0) * k
    ratio = np.where(signal > 0, var / np.where(signal > 0, signal, 1.0), 0.0)
    cmap = cam._channel_map(lens)
    ratio = ratio.max(axis=-1) if cmap is None else np.take_along_axis(ratio, cmap[..., None], -1)[..., 0]
    n = a.renders
    what = "the whole view at" if a.whole else "the centre"
    print(f"{a.config}: {what} {size[0]}x{size[1]} px, {n} renders, max_spp "
          f"{cfg.render.max_spp}: {spps.mean():.0f} spp per pixel on average, {seconds:.0f} s at "
          f"{rays / seconds / 1e6:.3f} Mrays/s")
    print(f"  across the renders, per pixel ({n - 1} dof): budget met in {100 * np.mean(ratio <= alpha2):.1f} %, "
          f"median ratio / alpha^2 {np.median(ratio) / alpha2:.2f}")
    for size in (3, 5, 9):
        pooled = cv2.blur(ratio.astype(np.float32), (size, size), borderType=cv2.BORDER_REFLECT)
        print(f"  pooled {size} x {size} ({(n - 1) * size * size} dof): met in {100 * np.mean(pooled <= alpha2):.1f} %, "
              f"99th percentile {np.percentile(pooled, 99) / alpha2:.2f} alpha^2")
    print(f"  the renders' own reports: met in {100 * np.mean(reports <= alpha2):.1f} % "
          f"({', '.join(f'{100 * np.mean(x <= alpha2):.1f}' for x in reports)})")
    top = spps.max()
    print(f"  pixels at the top tier ({top} spp) in at least one render: {100 * np.mean((spps == top).any(0)):.1f} %; "
          f"the allocation's scatter between seeds (std / mean of a pixel's spp): median "
          f"{np.median(spps.std(0) / np.maximum(spps.mean(0), 1)):.2f}")
    # Each pixel's need: its per-sample variance (the estimate's across the renders x their harmonic-mean spp),
    # pooled 5 x 5, over alpha^2 x its shot noise; what uniform sampling and an exact allocation would draw
    harmonic = 1.0 / np.mean(1.0 / np.maximum(spps, 1), axis=0)
    need = cv2.blur((ratio * harmonic).astype(np.float32), (5, 5), borderType=cv2.BORDER_REFLECT) / alpha2
    q50, q90, q99 = np.percentile(need, [50, 90, 99])
    exact = np.minimum(need, q99).mean()
    print(f"  need (spp, pooled 5 x 5): median {q50:.0f}, 90th percentile {q90:.0f}, 99th {q99:.0f}; uniform "
          f"{cfg.render.max_spp} meets it in {100 * np.mean(need <= cfg.render.max_spp):.1f} %; uniform {q99:.0f} in "
          f"99 %, each pixel its own need (capped there) {exact:.0f} spp ({exact / q99:.2f}x; "
          f"{exact / cfg.render.max_spp:.2f}x of uniform {cfg.render.max_spp}); the renders drew "
          f"{spps.mean():.0f} + {r.record['pilot_samples'] / r.record['pixels']:.0f} of pilot")


if __name__ == "__main__":
    main()
