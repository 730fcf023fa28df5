"""Shared by the render benchmarks: a shipped scene's first view ready to render (its lens, pose, the sensor's
channel bands and the Mitsuba scene), built the way ``camsim run`` builds it."""
from __future__ import annotations

from pathlib import Path

SCENES = Path(__file__).resolve().parents[1] / "scenes"


def first_view(mi, cfg):
    """(lens, R, t, bands, scene) of the first view of ``cfg`` (a validated ``camsim.config.Config``)."""
    from camsim.run import lens_of, resolve_views, sensor_of
    from renderer import scene, spectra

    lens = lens_of(cfg)
    _, R, t = resolve_views(cfg, lens)[0]
    wl = spectra.wavelength_grid()
    weights, _ = sensor_of(cfg).bands(wl)
    bands = [(wl, weights[:, c]) for c in range(weights.shape[1])]
    sc = scene.build(mi, {"illumination": cfg.illumination.model_dump(),
                          "targets": [t_.model_dump() for t_ in cfg.targets]}, wl)
    return lens, R, t, bands, sc
