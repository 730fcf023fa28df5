"""What a run prints at the end: the accuracy table and where things went."""
from __future__ import annotations


def run_summary(cfg, result) -> str:
    t = result.timings_s
    lines = [f"camsim run '{cfg.name}': {len(result.views)} views, {cfg.camera.resolution[0]}x"
             f"{cfg.camera.resolution[1]} px, {cfg.render.spp} spp -> {result.out_dir}/"]
    if result.calibration is not None:
        lines += ["", result.calibration.summary()]
    lines += ["", "time: " + ", ".join(f"{k[:-2]} {v:.1f} s" for k, v in t.items())]
    return "\n".join(lines)
