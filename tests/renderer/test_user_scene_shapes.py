"""A user's scene keeps its shapes as the file gives them: per-shape truth with the scene's own ids (Mitsuba's mesh
merging, which gave shapes that share a material one id and an invalid bounding box, is off), the scene's true
size, and a resolved config that renders what its run rendered, naming the variant that ran."""
from __future__ import annotations


import numpy as np
import pytest
import yaml

from conftest import ROOT, tiny_config, write_config

# A room 4 m wide (x, y and z in [-2, 2], open at +z) of eight shapes; five share one material, two another.
ROOM = """<scene version="3.0.0">
  <bsdf type="diffuse" id="white"/>
  <bsdf type="diffuse" id="red"><rgb name="reflectance" value="0.6, 0.1, 0.1"/></bsdf>
  <shape type="rectangle" id="floor"><ref id="white"/>
    <transform name="to_world"><scale value="2"/><rotate x="1" angle="-90"/><translate y="-2"/></transform></shape>
  <shape type="rectangle" id="ceiling"><ref id="white"/>
    <transform name="to_world"><scale value="2"/><rotate x="1" angle="90"/><translate y="2"/></transform></shape>
  <shape type="rectangle" id="back"><ref id="white"/>
    <transform name="to_world"><scale value="2"/><translate z="-2"/></transform></shape>
  <shape type="rectangle" id="left"><ref id="red"/>
    <transform name="to_world"><scale value="2"/><rotate y="1" angle="90"/><translate x="-2"/></transform></shape>
  <shape type="rectangle" id="right"><ref id="white"/>
    <transform name="to_world"><scale value="2"/><rotate y="1" angle="-90"/><translate x="2"/></transform></shape>
  <shape type="cube" id="box"><ref id="white"/>
    <transform name="to_world"><scale value="0.4"/><translate x="0.8" y="-1.6"/></transform></shape>
  <shape type="sphere" id="ball"><ref id="red"/>
    <float name="radius" value="0.4"/><point name="center" x="-0.8" y="-1.6" z="0"/></shape>
  <shape type="rectangle" id="light"><bsdf type="diffuse"/>
    <emitter type="area"><rgb name="radiance" value="10"/></emitter>
    <transform name="to_world"><scale value="0.5"/><rotate x="1" angle="90"/><translate y="1.99"/></transform></shape>
</scene>
"""
TWO_RECTANGLES = """<scene version="3.0.0">
  <bsdf type="diffuse" id="white"/>
  <shape type="rectangle"><ref id="white"/></shape>
  <shape type="rectangle"><ref id="white"/><transform name="to_world"><translate z="-1"/></transform></shape>
  <emitter type="point"><point name="position" x="0" y="0" z="3"/></emitter>
</scene>
"""


def test_truth_is_per_shape_with_the_scenes_own_ids(tmp_path, mi):
    """Looking into the room from 6 m in front of it: the truth lists the eight shapes by id, and a point on each
    (floor, ceiling, back, left and right walls, the box's and the ball's front, the light) projected by the
    pinhole equation u = f_x X/Z + c_x, v = f_y Y/Z + c_y lands on a pixel whose truth is that shape."""
    from camsim.optics import poses
    from camsim.optics.thin_lens import ThinLensCamera
    from camsim.renderer import scene as scene_builder
    from camsim.renderer import truth_maps, user_scene

    (tmp_path / "room.xml").write_text(ROOM)
    loaded = user_scene.load(mi, str(tmp_path / "room.xml"), None)
    assert user_scene.extent_m(loaded.scene, 1.0) == pytest.approx(4.0, abs=1e-6)
    scene = user_scene.composed(mi, loaded.scene, {}, 1.0, scene_builder.integrator_spec("direct"))
    lens = ThinLensCamera(0.008, 4.0, 6.0, (120e-6, 120e-6), (96, 72), pinhole=True)
    R, t = poses.look_at((0.0, 0.0, 6.0), (0.0, 0.0, 0.0), (0.0, 1.0, 0.0))
    maps = truth_maps.truth_maps(mi, scene, lens, R, t, 1.0)
    ids = ["back", "ball", "box", "ceiling", "floor", "left", "light", "right"]
    assert maps["shape_ids"] == ids
    K = lens.K
    points = {"floor": (0.0, -2.0, 1.0), "ceiling": (1.2, 2.0, 0.0), "back": (-1.0, 0.5, -2.0),
              "left": (-2.0, 0.0, 0.5), "right": (2.0, 0.5, 0.0), "box": (0.8, -1.6, 0.4),
              "ball": (-0.8, -1.6, 0.4), "light": (0.0, 1.99, 0.0)}
    for name, point in points.items():
        x, y, z = R @ np.asarray(point) + t
        u, v = K[0, 0] * x / z + K[0, 2], K[1, 1] * y / z + K[1, 2]
        index = maps["shape_index"][int(round(v)), int(round(u))]
        assert ids[int(index)] == name, (name, u, v, index)


def test_a_scene_of_two_rectangles_and_a_point_light_is_accepted(tmp_path, capsys):
    """Two unit squares ([-1, 1]^2) one behind the other and a point light: 2 m across (it was refused as 'inf m
    across' when the two merged into one mesh with an invalid box)."""
    from camsim.cli import main

    (tmp_path / "two.xml").write_text(TWO_RECTANGLES)
    cfg = tiny_config(**{"targets": [], "scene": {"file": "two.xml", "emitters": {"scale": 1.0}},
                         "views": {"poses": [{"name": "v", "position_m": [0.0, 0.0, 4.0], "look_at_m": [0, 0, 0],
                                              "up": [0.0, 1.0, 0.0]}]}})
    config = write_config(tmp_path / "two.yaml", cfg)
    assert main(["validate", str(config)]) == 0, capsys.readouterr().err
    from camsim.renderer import user_scene, variant

    loaded = user_scene.load(variant.select(), str(tmp_path / "two.xml"), None)
    assert [s.id() for s in loaded.scene.shapes()] == ["", ""]
    assert user_scene.extent_m(loaded.scene, 1.0) == pytest.approx(2.0, abs=1e-6)


SHIPPED = sorted(p.name for p in (ROOT / "scenes").glob("*.yaml"))


@pytest.mark.parametrize("name", SHIPPED)
def test_a_resolved_config_renders_what_its_run_rendered(name, tmp_path):
    """For every shipped scene: its resolved config (every default filled in, as a run saves it), read again,
    plans the same films (camsim.keys.plan_digest) as the scene itself; a scene's own lights are not joined by
    camsim's default distant light."""
    from camsim import assemble, config, keys

    cfg = config.load(ROOT / "scenes" / name)
    if cfg.rig is not None:
        pytest.skip("a rig's cameras are assembled by camsim.rig")
    resolved = tmp_path / "config.resolved.yaml"
    resolved.write_text(config.resolved_yaml(cfg, "llvm_ad_spectral"))
    again = config.load(resolved)
    assert keys.plan_digest(assemble.assemble(again)) == keys.plan_digest(assemble.assemble(cfg))
    assert keys.scene_parts(again) == keys.scene_parts(cfg)


def test_the_resolved_config_names_the_variant_that_ran(tmp_path, mi):
    from camsim.cli import main

    config = write_config(tmp_path / "c.yaml", tiny_config(**{"render.spp": 2}))
    assert main(["run", str(config), "--out", str(tmp_path / "out"), "--quiet"]) == 0
    saved = yaml.safe_load((tmp_path / "out" / "config.resolved.yaml").read_text())
    assert saved["render"]["variant"] == mi.variant() != "auto"
