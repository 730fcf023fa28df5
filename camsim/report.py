"""A run's summary: what it prints at the end (the accuracy table and where things went, the renders made and
reused) and the line its report.html opens with, both from the same counts (views, image size, spp used)."""
from __future__ import annotations

from .log import clean


def _views(n: int) -> str:
    return f"{n} view{'s' if n != 1 else ''}"


def _spp(cfg, noise: dict):
    """The spp the renders used (spp: auto resolved), else the configured one."""
    return noise.get("spp", cfg.render.spp)


def html_summary(cfg, n_views: int, noise: dict, variant: str) -> str:
    """The run's line in report.html (``camsim.html_report``)."""
    (w, h) = cfg.camera.resolution
    return f"{_views(n_views)} of {w}x{h} px, {_spp(cfg, noise)} spp, seed {cfg.seed}, renderer {variant}"


def run_summary(cfg, result) -> str:
    t = result.timings_s
    noise = result.render_noise
    sampler = f" ({noise['sampler']} sampler)" if "sampler" in noise else ""
    lines = [f"camsim run '{cfg.name}': {_views(len(result.views))}, {cfg.camera.resolution[0]}x"
             f"{cfg.camera.resolution[1]} px, {_spp(cfg, noise)} spp{sampler} -> {clean(result.out_dir)}/"]
    if noise.get("max_ratio") is not None:
        lines.append(f"render noise: variance / photon shot-noise variance at mid-grey = "
                     f"{100 * noise['max_ratio']:.2f} % (worst view; limit 10 %)"
                     + (f"; spp auto from a {noise['pilot']['spp']}-spp pilot at {100 * noise['pilot']['ratio']:.1f} %"
                        if "pilot" in noise else ""))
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
    lines += ["", "time: " + ", ".join(parts)]
    return "\n".join(lines)


def renders_line(renders: dict, cache) -> str:
    """What a run printed about its renders: made, reused from the cache (and where), damaged entries redone."""
    made, hits = renders.get("misses", 0), renders.get("hits", 0)
    where = f" (cache {cache.root})" if cache is not None else ""
    bad = f", {renders['corrupt']} damaged cache entries rendered again" if renders.get("corrupt") else ""
    return f"renders: {made} made, {hits} reused{where}{bad}"
