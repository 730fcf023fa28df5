"""Shared by the render benchmarks: a shipped scene's first view ready to render (its lens, pose, the sensor's
channel bands and the Mitsuba scene), built the way ``camsim run`` builds it."""
from __future__ import annotations

from pathlib import Path

SCENES = Path(__file__).resolve().parents[1] / "scenes"


def first_view(mi, cfg):
    """(lens, R, t, bands, scene) of the first view of ``cfg`` (a validated ``camsim.config.Config``)."""
    from camsim.run import lens_of, render_setup, resolve_views, sensor_of

    lens = lens_of(cfg)
    _, R, t = resolve_views(cfg, lens)[0]
    setup = render_setup(mi, cfg, sensor_of(cfg))
    return lens, R, t, setup.bands, setup.scene
