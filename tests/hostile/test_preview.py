"""``camsim run --preview`` on a config whose render: block is not a mapping (or has a bad quality): refused as
``camsim validate`` refuses it, with one line naming render, exit status 2, nothing written (--preview sets
render.quality: draft, and must not turn a bad block into a valid one)."""
from __future__ import annotations

import pytest

from conftest import refused, snapshot, tiny_config, write_config


@pytest.mark.parametrize("render, expected", [
    (["spp", 4], "render: must be a mapping of keys"),
    ("draft", "render: must be a mapping of keys; got 'draft'"),
    (None, "render: must be a mapping of keys; got None"),   # `render:` with nothing under it
    ([], "render: must be a mapping of keys; got []"),
    ("", "render: must be a mapping of keys; got ''"),
    (0, "render: must be a mapping of keys; got 0"),
    (False, "render: must be a mapping of keys; got False"),
    ({"quality": "fast"}, "render.quality: must be one of 'final' or 'draft'; got 'fast'"),
    ({"quality": ["draft"]}, "render.quality:"),
], ids=repr)
def test_preview_of_a_bad_render_block_is_refused(tmp_path, capsys, render, expected):
    cfg = tiny_config()
    cfg["render"] = render
    path = write_config(tmp_path / "scene.yaml", cfg)
    before = snapshot(tmp_path)
    line = refused(["run", path, "--out", tmp_path / "out", "--preview", "--quiet"], capsys, contains=expected)
    assert "scene.yaml:" in line, line
    assert snapshot(tmp_path) == before
    assert refused(["validate", path], capsys) == line  # the same line as without --preview
