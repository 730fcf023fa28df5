"""A user's scene is keyed by what Mitsuba loaded (camsim.keys, renderer.user_scene): each of nine ways a file
reaches Mitsuba (a texture through a $parameter, a spectrum file, includes by any name, Mitsuba's search path, ...)
is edited in place, its size kept, and the scene's key must change; a warm cache renders an edited scene again.
"""
from __future__ import annotations

import re

import numpy as np
import pytest

from conftest import tiny_config, write_config


TEX_XML = """<scene version="3.0.0">{defaults}
  <shape type="rectangle" id="card">
    <bsdf type="diffuse"><texture type="bitmap" name="reflectance"><string name="filename" value="{tex}"/></texture>
    </bsdf></shape>{more}
  <emitter type="point"><point name="position" x="0" y="0" z="3"/></emitter>
</scene>{tail}
"""


def _texture(path, value: int = 100):
    from PIL import Image

    path.parent.mkdir(parents=True, exist_ok=True)
    Image.fromarray(np.full((4, 4, 3), value, np.uint8)).save(path)


def _edit_in_place(path):
    """Change one byte of ``path`` keeping its size: a texture's pixel (re-saved at the same size), else a digit."""
    if path.suffix == ".png":
        size = path.stat().st_size
        _texture(path, 180)
        assert path.stat().st_size == size
        return
    data = bytearray(path.read_bytes())
    at = next(i for i, b in enumerate(data) if chr(b).isdigit() and chr(b) != "9")
    data[at] += 1
    path.write_bytes(bytes(data))


def _scene_case(case: str, root):
    """(the scene file to load, the file to edit, an extra search path or None) of each way a file reaches
    Mitsuba that a reading of the XML of camsim's own once missed (issue 'No silently wrong result', 1)."""
    root.mkdir(parents=True, exist_ok=True)
    main = root / "scene.xml"
    fill = {"defaults": "", "tex": "tex.png", "more": "", "tail": ""}
    edit, search = root / "tex.png", None
    if case == "texture through a $parameter":
        fill.update(defaults='\n  <default name="t" value="tex.png"/>', tex="$t")
    elif case == "spectrum file":
        (root / "refl.spd").write_text("400 0.20\n550 0.50\n700 0.70\n")
        fill["more"] = ('\n  <shape type="sphere"><bsdf type="diffuse"><spectrum name="reflectance" '
                        'filename="refl.spd"/></bsdf></shape>')
        edit = root / "refl.spd"
    elif case == "include in a subfolder naming a texture beside the main file":
        (root / "sub").mkdir()
        (root / "sub" / "inc.xml").write_text(TEX_XML.format(defaults="", tex="tex2.png", more="", tail="")
                                              .replace('id="card"', 'id="card2"').replace(
                                                  '<emitter type="point"><point name="position" x="0" y="0" '
                                                  'z="3"/></emitter>', ""))
        fill["more"] = '\n  <include filename="sub/inc.xml"/>'
        _texture(root / "tex2.png")
        edit = root / "tex2.png"
    elif case == "include through a $parameter":
        (root / "inc.xml").write_text('<scene version="3.0.0"><shape type="sphere" id="ball"><float name="radius" '
                                      'value="0.25"/></shape></scene>')
        fill.update(defaults='\n  <default name="inc" value="inc.xml"/>', more='\n  <include filename="$inc"/>')
        edit = root / "inc.xml"
    elif case == "included file not named .xml":
        (root / "shapes.inc").write_text('<scene version="3.0.0"><shape type="sphere" id="ball"><float name="radius" '
                                         'value="0.25"/></shape></scene>')
        fill["more"] = '\n  <include filename="shapes.inc"/>'
        edit = root / "shapes.inc"
    elif case == "texture found on the search path":  # e.g. the folder camsim runs in
        search = root / "elsewhere"
        fill["tex"] = "found.png"
        edit = search / "found.png"
    elif case == "include shadowed on the search path":  # the main file's folder comes first
        search = root / "elsewhere"
        for folder, r in ((root, "0.25"), (search, "0.35")):
            folder.mkdir(exist_ok=True)
            (folder / "inc.xml").write_text('<scene version="3.0.0"><shape type="sphere" id="ball"><float '
                                            f'name="radius" value="{r}"/></shape></scene>')
        fill["more"] = '\n  <include filename="inc.xml"/>'
        edit = root / "inc.xml"
    elif case == "a second top-level element (Python's XML parser refuses it)":
        fill["tail"] = "\n<extra/>"
    elif case == "an undefined entity in an id (Python's XML parser refuses it)":
        fill["more"] = '\n  <shape type="sphere" id="ball&x;"/>'
    main.write_text(TEX_XML.format(**fill))
    if edit.suffix == ".png" or case == "texture found on the search path":
        _texture(edit)
    if case != "texture found on the search path":
        _texture(root / "tex.png")
    return main, edit, search


SCENE_CASES = ["texture through a $parameter", "spectrum file",
               "include in a subfolder naming a texture beside the main file", "include through a $parameter",
               "included file not named .xml", "texture found on the search path",
               "include shadowed on the search path", "a second top-level element (Python's XML parser refuses it)",
               "an undefined entity in an id (Python's XML parser refuses it)"]


@pytest.mark.parametrize("case", SCENE_CASES)
def test_every_file_mitsuba_reads_is_in_the_scene_key(case, tmp_path, mi):
    """Edited in place (the size kept), every file Mitsuba read changes the scene's digest; loading it again
    unedited, or touching the file, does not."""
    import os

    from camsim.renderer import user_scene

    main, edit, search = _scene_case(case, tmp_path / "s")
    previous = mi.file_resolver()
    if search is not None:
        resolver = mi.FileResolver(previous)
        resolver.append(str(search))
        mi.set_file_resolver(resolver)
    try:
        first = user_scene.load(mi, str(main), None)
        os.utime(edit)
        assert user_scene.load(mi, str(main), None).digest == first.digest
        if edit.suffix != ".spd":  # a spectrum file is read into the parsed state: its values are what count
            assert str(edit.resolve()) in first.files, first.files
        _edit_in_place(edit)
        assert user_scene.load(mi, str(main), None).digest != first.digest
    finally:
        mi.set_file_resolver(previous)


def test_an_edited_scene_renders_again_on_a_warm_cache(tmp_path, capsys):
    """The user's view: a run, a texture of its scene edited in place (same size), the same command again on the
    same cache: the views are rendered again, not served from the cache."""
    from camsim.cli import main

    scene, edit, _ = _scene_case("texture through a $parameter", tmp_path / "s")
    cfg = tiny_config(**{"render.spp": 2, "targets": [], "scene": {"file": str(scene), "emitters": {"scale": 1.0}},
                         "views": {"poses": [{"name": "v", "position_m": [0.0, 0.0, 2.0], "look_at_m": [0, 0, 0],
                                              "up": [0.0, 1.0, 0.0]}]}})
    config = write_config(tmp_path / "c.yaml", cfg)
    argv = ["run", str(config), "--quiet", "--cache", str(tmp_path / "cache")]

    def renders(out):
        assert main([*argv, "--out", str(tmp_path / out)]) == 0
        made, reused = re.search(r"renders: (\d+) made, (\d+) reused", capsys.readouterr().out).groups()
        return int(made), int(reused)

    made, _ = renders("a")
    assert made > 0 and renders("b") == (0, made)
    _edit_in_place(edit)
    assert renders("c") == (made, 0)
