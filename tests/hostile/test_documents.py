"""Hostile config documents: every file that is not a usable YAML config is refused with one line (file:line, what is
wrong), exit status 2, nothing written, and quickly (an alias bomb must not be expanded)."""
from __future__ import annotations

import time

import pytest
import yaml

from conftest import refused, snapshot, tiny_config

VALID = yaml.safe_dump(tiny_config(), sort_keys=False)

BOMB = "".join(f"{c}: &{c} [" + ", ".join([f"*{p}"] * 10 if p else ["x"] * 10) + "]\n"
               for p, c in zip([None, *"abcdefgh"], "abcdefghi"))

DOCUMENTS = [
    # (name, bytes, expected text in the message)
    ("duplicate top-level key", (VALID + "camera: {f_number: 4}\n").encode(), "camera: duplicate key (first at line"),
    ("duplicate nested key", b"camera:\n  f_number: 2\n  f_number: 4\n", ":3: camera.f_number: duplicate key"),
    ("duplicate key in a list item", b"targets:\n  - type: edge\n    type: emitter\n", "targets.0.type: duplicate"),
    ("utf-16 with BOM", VALID.encode("utf-16"), "UTF-16 or UTF-32 text; save it as UTF-8"),
    ("utf-16 without BOM", VALID.encode("utf-16-le"), "NUL bytes"),
    ("utf-32", VALID.encode("utf-32"), "UTF-16 or UTF-32 text"),
    ("latin-1", "name: caméra\n".encode("latin-1"), "not UTF-8 text (byte 0xe9"),
    ("png bytes", b"\x89PNG\r\n\x1a\n\x00\x00\x00\rIHDR", "NUL bytes"),
    ("random binary", bytes(range(1, 256)) * 4, "not UTF-8 text"),
    ("oversize", b"name: x\n" + b"# padding padding padding padding\n" * 40000, "a config is at most 1048576 bytes"),
    ("deep flow nesting", ("a: " + "[" * 3000 + "]" * 3000 + "\n").encode(), "nests deeper than 32 levels"),
    ("deep block nesting", "".join("  " * i + f"k{i}:\n" for i in range(40)).encode() + b"  " * 40 + b"v: 1\n",
     ":33: nests deeper than 32 levels"),
    ("alias bomb", BOMB.encode(), "expands to more than 100000 values once its aliases"),
    ("recursive alias", b"a: &a [1, *a]\n", "holds a recursive alias"),
    ("two documents", b"name: a\n---\nname: b\n", "not valid YAML (but found another document)"),
    ("python object tag", b"!!python/object/apply:os.system ['echo unsafe']\n", "could not determine a constructor"),
    ("python name tag", b"name: !!python/name:os.system\n", "could not determine a constructor"),
    ("integer of 5000 digits", b"seed: " + b"9" * 5000 + b"\n", "holds a value of 5000 characters"),
    ("tab indentation", b"camera:\n\tf_number: 2\n", ":2: not valid YAML"),
    ("unclosed bracket", b"camera: [1, 2\n", "not valid YAML"),
    ("control character", b"name: a\x07b\n", ":1: not valid YAML (the character #x0007"),
    ("undefined alias", b"camera: *nothing\n", "not valid YAML (found undefined alias"),
    ("a list", b"- 1\n- 2\n", "the config must be a YAML mapping"),
    ("a scalar", b"hello\n", "the config must be a YAML mapping"),
    ("empty file", b"", "the config must be a YAML mapping"),
    ("only comments", b"# nothing here\n", "the config must be a YAML mapping"),
    ("unhashable key", b"? [a, b]\n: 1\n", "not valid YAML (found unhashable key"),
    ("number as key", b"1: x\n" + VALID.encode(), ":1: key '1' is not text (YAML reads it as int; quote it)"),
    ("boolean as key", b"yes: x\n" + VALID.encode(), ":1: key 'yes' is not text (YAML reads it as bool"),
]


@pytest.mark.parametrize("name, data, expected", DOCUMENTS, ids=[d[0] for d in DOCUMENTS])
@pytest.mark.parametrize("command", ["validate", "run"])
def test_unusable_document_is_one_line(tmp_path, capsys, monkeypatch, command, name, data, expected):
    monkeypatch.chdir(tmp_path)
    path = tmp_path / "scene.yaml"
    path.write_bytes(data)
    before = snapshot(tmp_path)
    argv = [command, path] + (["--out", tmp_path / "out"] if command == "run" else [])
    t0 = time.perf_counter()
    line = refused(argv, capsys, expected)
    assert time.perf_counter() - t0 < 5.0, "refusing a document must not take long"
    assert line.startswith(f"camsim: error: {path}"), line
    assert snapshot(tmp_path) == before


def test_merge_keys_are_not_duplicates(tmp_path):
    """A YAML merge (<<) overridden by an explicit key is legal YAML, not a duplicate."""
    from camsim import config

    text = yaml.safe_dump(tiny_config(), sort_keys=False)
    path = tmp_path / "scene.yaml"
    path.write_text(text.replace("camera:\n", "camera:\n  <<: {f_number: 2.8, focal_length_mm: 12}\n  f_number: 5.6\n"))
    cfg = config.load(path)
    assert cfg.camera.f_number == 5.6 and cfg.camera.focal_length_mm == 12


def test_missing_config_and_folder_as_config(tmp_path, capsys):
    refused(["validate", tmp_path / "nope.yaml"], capsys, "nope.yaml: cannot be read (No such file or directory)")
    refused(["validate", tmp_path], capsys, "is a folder, not a YAML file")
