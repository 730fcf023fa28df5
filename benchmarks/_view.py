"""Shared by the render benchmarks: a shipped scene's first view ready to render (its lens, pose, the sensor's
channel bands and the Mitsuba scene), built the way ``camsim run`` builds it, and Mitsuba's built-in
``thinlens`` set up to match camsim's camera (the baseline)."""
from __future__ import annotations

import math
from pathlib import Path

SCENES = Path(__file__).resolve().parents[1] / "scenes"


def first_view(mi, cfg):
    """(lens, R, t, bands, scene) of the first view of ``cfg`` (a validated ``camsim.config.Config``)."""
    from camsim import assemble, capture

    asm = assemble.assemble(cfg)
    view = asm.views[0]
    return asm.lens, view.R, view.t, asm.colour.bands, capture.build_scene(mi, asm)


def builtin_thinlens(mi, lens, R, t, bands, spp, sampler="independent"):
    """Mitsuba's ``thinlens`` with camsim's field of view, aperture, focus, pose and film bands (a centred
    principal point: ``thinlens`` has no offset)."""
    from camsim.renderer import pose as renderer_pose
    from camsim.renderer import spectra as renderer_spectra

    w, h = lens.resolution
    film = {"type": "specfilm", "width": w, "height": h, "rfilter": {"type": "box"}}
    for c, (b_wl, b_w) in enumerate(bands):
        film[f"band_{c:03d}"] = renderer_spectra.to_mitsuba(b_wl, b_w)
    return mi.load_dict({
        "type": "thinlens", "fov_axis": "x",
        "fov": math.degrees(2 * math.atan(lens.sensor_size_m[0] / (2 * lens.image_distance_m))),
        "aperture_radius": lens.aperture_radius_m, "focus_distance": lens.focus_distance_m,
        "to_world": mi.ScalarTransform4f(renderer_pose.mitsuba_to_world(R, t)), "film": film,
        "sampler": {"type": sampler, "sample_count": spp}})
