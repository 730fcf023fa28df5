"""A run's summary: what it prints at the end (the accuracy table and where things went, the renders made and
reused) and the line its report.html opens with, both from the same counts (views, image size, spp used)."""
from __future__ import annotations

import numpy as np

from .log import clean


def _views(n: int) -> str:
    return f"{n} view{'s' if n != 1 else ''}"


def _spp(cfg, noise: dict):
    """The spp the renders used: spp: auto's mean over the views, else the configured one."""
    per_view = noise.get("adaptive_per_view")
    if per_view:
        return f"adaptive {sum(r['spp_mean'] for r in per_view.values()) / len(per_view):.1f}"
    return noise.get("spp", cfg.render.spp)


def draft_mark(cfg) -> str:
    """The mark a draft run's summary and report open with (render.quality: draft), else nothing."""
    return "DRAFT (render.quality: draft, 4 spp, no noise budget: a first look, not a measurement) " \
        if cfg.render.quality == "draft" else ""


def html_summary(cfg, n_views: int, noise: dict, variant: str) -> str:
    """The run's line in report.html (``camsim.html_report``)."""
    (w, h) = cfg.camera.resolution
    return (f"{draft_mark(cfg)}{_views(n_views)} of {w}x{h} px, {_spp(cfg, noise)} spp, seed {cfg.seed}, "
            f"renderer {variant}")


def adaptive_lines(noise: dict) -> list[str]:
    """What spp: auto did (``camsim.adaptive``): samples per pixel, the budget met, the pixels at max_spp."""
    per_view = noise.get("adaptive_per_view")
    if not per_view:
        return []
    recs = list(per_view.values())
    pixels = sum(r["pixels"] for r in recs)
    unmet = sum(r["hit_max_unmet"] for r in recs)
    lines = [f"adaptive sampling (spp: auto, render variance <= {100 * recs[0]['alpha2']:.0f} % of each pixel's "
             f"shot-noise variance): {sum(r['samples'] for r in recs) / pixels:.1f} spp per pixel on average "
             f"({recs[0]['base_pass_spp']}-{max(r['spp_max'] for r in recs)}) + "
             f"{sum(r['pilot_samples'] for r in recs) / pixels:.1f} of pilot; budget met in "
             f"{100 * sum(r['fraction_met'] * r['pixels'] for r in recs) / pixels:.1f} % of pixels (worst view "
             f"{100 * min(r['fraction_met'] for r in recs):.1f} %)"]
    if unmet:
        caps = "/".join(str(c) for c in sorted({c for r in recs for c in r.get("cap_spp", [r["tiers_spp"][-1]])}))
        lines.append(f"{unmet} pixels ({100 * unmet / pixels:.2f} %) reached their cap ({caps} spp) "
                     f"without meeting the budget (edges: their render noise a median "
                     f"{max(r['unmet_ratio_median'] for r in recs) ** 0.5:.2g}x their shot noise); render.max_spp "
                     "(and corner_max_spp) raise the cap")
    noise_px = [r["corner_noise"] for r in recs if r.get("corner_noise")]
    if noise_px:
        render, sensor = (np.median([c[k] for c in noise_px]) for k in ("render_px", "sensor_px"))
        below = sum(c["render_px"] < c["sensor_px"] for c in noise_px)
        lines.append(f"corner noise (camsim.corner_noise): the render's {render:.4f} px RMS, the sensor's own "
                     f"{sensor:.4f} px (medians of {len(noise_px)} views); the render's below the sensor's in "
                     f"{below} of {len(noise_px)} views")
    return lines


def run_summary(cfg, result) -> str:
    t = result.timings_s
    noise = result.render_noise
    sampler = f" ({noise['sampler']} sampler)" if "sampler" in noise else ""
    lines = [f"{draft_mark(cfg)}camsim run '{cfg.name}': {_views(len(result.views))}, {cfg.camera.resolution[0]}x"
             f"{cfg.camera.resolution[1]} px, {_spp(cfg, noise)} spp{sampler} -> {clean(result.out_dir)}/"]
    if noise.get("adaptive_per_view"):
        lines += adaptive_lines(noise)
    elif noise.get("max_ratio") is not None:
        lines.append(f"render noise: variance / photon shot-noise variance at mid-grey = "
                     f"{100 * noise['max_ratio']:.2f} % (worst view; limit {100 * noise.get('alpha2', 0.1):.0f} %)")
    sc = result.scene
    if sc:
        meter = sc.get("meter")
        lum = sc.get("brightest_luminance_cd_m2", {})
        lines.append(f"scene {sc['source']} ({sc['integrator']} integrator, 1 unit = {sc['unit_m']:g} m; camsim's "
                     "camera, film, sampler and integrator replace the scene's): "
                     + (f"lights scaled x{sc['emission_scale']:.4g} so the meter reads {meter['requested_lux']:g} lux"
                        if meter else f"lights x{sc['emission_scale']:g}")
                     + (f"; brightest visible luminance {max(lum.values()):.4g} cd/m^2" if lum else ""))
    if result.calibration is not None:
        lines += ["", result.calibration_summary]
    parts = [f"{k[:-2]} {v:.1f} s" for k, v in t.items() if k not in ("sensor_s", "sensor_wait_s")]
    if "sensor_s" in t:  # worker threads, overlapping the render: only the wait after it adds to the total
        parts.insert(1, f"sensor {t['sensor_s']:.1f} s on worker threads ({t.get('sensor_wait_s', 0.0):.1f} s "
                        f"after the render)")
    parts[0] += throughput_text(t.get("render_s", 0.0), getattr(result, "render_rays", 0))
    lines += ["", "time: " + ", ".join(parts)]
    return "\n".join(lines)


def throughput_text(render_s: float, rays: int) -> str:
    """" at R Mrays/s (N M camera rays)" after a render time: the machine's throughput, so that a time read on
    one machine can be scaled to another (empty when nothing was drawn: every render came from the cache)."""
    if not rays or not render_s:
        return ""
    return f" at {rays / render_s / 1e6:.3g} Mrays/s ({rays / 1e6:.4g} M camera rays)"


def renders_line(renders: dict, cache) -> str:
    """What a run printed about its renders: made, reused from the cache (and where), damaged entries redone."""
    made, hits = renders.get("misses", 0), renders.get("hits", 0)
    where = f" (cache {cache.root})" if cache is not None else ""
    bad = f", {renders['corrupt']} damaged cache entries rendered again" if renders.get("corrupt") else ""
    return f"renders: {made} made, {hits} reused{where}{bad}"
