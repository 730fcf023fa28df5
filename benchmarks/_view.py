"""Shared by the render benchmarks: a shipped scene's first view ready to render (its lens, pose, the sensor's
channel bands and the Mitsuba scene), built the way ``camsim run`` builds it."""
from __future__ import annotations

from pathlib import Path

SCENES = Path(__file__).resolve().parents[1] / "scenes"


def first_view(mi, cfg):
    """(lens, R, t, bands, scene) of the first view of ``cfg`` (a validated ``camsim.config.Config``)."""
    from camsim import assemble, capture

    asm = assemble.assemble(cfg)
    view = asm.views[0]
    return asm.lens, view.R, view.t, asm.colour.bands, capture.build_scene(mi, asm)
