"""Hostile input to the commands besides run: calibrate (photos), calibrate colour, undistort, measure and the CLI
itself. Every case is one line on stderr, exit status 2, no traceback, nothing written."""
from __future__ import annotations

import json

import cv2
import numpy as np
import pytest

from camsim.calibrate.camera_model import CameraModel, View
from conftest import refused, snapshot

W, H = 64, 48
GOOD_K = [[50.0, 0.0, 32.0], [0.0, 50.0, 24.0], [0.0, 0.0, 1.0]]
ROTATION = np.diag([1.0, -1.0, -1.0]).tolist()


@pytest.fixture
def work(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    cv2.imwrite("a.png", np.zeros((H, W), np.uint8))
    cv2.imwrite("b.png", np.full((H, W), 40, np.uint8))
    cv2.imwrite("c.png", np.full((H, W), 80, np.uint8))
    CameraModel((W, H), GOOD_K, np.zeros(5), [View("v", ROTATION, [0, 0, 2])]).write_json("camera.json")
    return tmp_path


def camera_json(path, **changes):
    data = {"image_size": [W, H], "K": GOOD_K, "dist": [0, 0, 0, 0, 0],
            "views": [{"name": "v", "R": ROTATION, "t": [0, 0, 2]}], **changes}
    path.write_text(json.dumps(data, allow_nan=True))
    return path


BAD_CAMERAS = [
    ({"K": [[float("nan"), 0, 32], [0, 50, 24], [0, 0, 1]]}, "not a camera.json (NaN is not a number JSON allows)"),
    ({"K": [[float("inf"), 0, 32], [0, 50, 24], [0, 0, 1]]}, "(Infinity is not a number JSON allows)"),
    ({"K": [["nan", 0, 32], [0, 50, 24], [0, 0, 1]]}, "K must be 3 x 3 finite numbers"),
    ({"K": [["-inf", 0, 32], [0, 50, 24], [0, 0, 1]]}, "K must be 3 x 3 finite numbers"),
    ({"K": [[0, 0, 32], [0, 50, 24], [0, 0, 1]]}, "with fx, fy > 0 (no skew)"),
    ({"K": [[50, 0, 32], [0, -50, 24], [0, 0, 1]]}, "with fx, fy > 0 (no skew)"),
    ({"K": [[50, 3, 32], [0, 50, 24], [0, 0, 1]]}, "(no skew)"),
    ({"K": [[50, 0, 32], [0, 50, 24], [0, 0, 2]]}, "[[fx, 0, cx], [0, fy, cy], [0, 0, 1]]"),
    ({"K": [[50, 0, 32], [0, 50, 24]]}, "K must be 3 x 3 finite numbers"),
    ({"K": [[True, 0, 32], [0, 50, 24], [0, 0, 1]]}, "K must be 3 x 3 finite numbers"),
    ({"K": "eye"}, "K must be 3 x 3 finite numbers; got 'eye'"),
    ({"K": [[50, 0, 1e9], [0, 50, 24], [0, 0, 1]]}, "does not fit a 64x48 image"),
    ({"dist": ["nan", 0, 0, 0, 0]}, "dist [k1, k2, p1, p2, k3] (brown_conrady) must be 5 finite numbers"),
    ({"dist": [0, 0, 0]}, "dist [k1, k2, p1, p2, k3] (brown_conrady) must be 5 finite numbers"),
    ({"image_size": [1e9, 48]}, "image_size must be [W, H], whole numbers of pixels in 1..65535"),
    ({"image_size": [-64, 48]}, "image_size must be [W, H], whole numbers of pixels"),
    ({"image_size": [64.5, 48]}, "image_size must be [W, H], whole numbers of pixels"),
    ({"image_size": [64]}, "image_size must be 2 finite numbers"),
    ({"views": [{"name": "v", "R": [[2, 0, 0], [0, 1, 0], [0, 0, 1]], "t": [0, 0, 2]}]}, "R must be a rotation"),
    ({"views": [{"name": "v", "R": ROTATION, "t": [0, "nan", 2]}]}, "t must be 3 finite numbers"),
    ({"views": [{"name": "v", "R": ROTATION}]}, "views[0] needs 'name', 'R' and 't'"),
    ({"views": [{"name": "v", "R": ROTATION, "t": [0, 0, 2]}] * 2}, "view names repeat"),
    ({"views": "all"}, "views must be a list"),
    ({"lens_maker": "x"}, "unknown key(s) ['lens_maker']"),
]


@pytest.mark.parametrize("changes, expected", BAD_CAMERAS, ids=[e for _, e in BAD_CAMERAS])
@pytest.mark.parametrize("command", ["undistort", "measure", "score", "score --truth"])
def test_bad_camera_json(work, capsys, command, changes, expected):
    camera_json(work / "bad.json", **changes)
    before = snapshot(work)
    argv = {"undistort": ["undistort", "a.png", "--camera", "bad.json", "--out", "u", "--quiet"],
            "measure": ["measure", "--camera", "bad.json", "--pixels", "30,20", "--json", "m.json"],
            "score": ["score", "bad.json", "--truth", "camera.json", "--out", "s"],
            "score --truth": ["score", "camera.json", "--truth", "bad.json", "--out", "s"]}[command]
    refused(argv, capsys, expected)
    assert snapshot(work) == before


@pytest.mark.parametrize("content, expected", [
    (b"", "not a camera.json"),
    (b"\x89PNG\r\n\x1a\n\x00", "not a camera.json"),
    (b"[1, 2, 3]", "a camera model is a JSON object"),
    (b'{"image_size": [64, 48], "K": NaN, "dist": [0, 0, 0, 0, 0]}', "NaN is not a number JSON allows"),
    (b'{"image_size": [64, 48]}', "missing key(s) ['K', 'dist']"),
])
def test_unreadable_camera_json(work, capsys, content, expected):
    (work / "bad.json").write_bytes(content)
    refused(["measure", "--camera", "bad.json", "--pixels", "30,20"], capsys, expected)
    refused(["undistort", "a.png", "--camera", "bad.json", "--out", "u"], capsys, expected)
    assert not (work / "u").exists()


DEEP = "[" * 5000 + "]" * 5000  # Python's json recurses per level: a RecursionError without the bound


@pytest.mark.parametrize("content", [DEEP, '{"K": ' + DEEP + "}", '{"lensmodel": ' + DEEP + "}"],
                         ids=["array", "camera.json", "mrcal literal"])
def test_deeply_nested_camera_file_is_one_line(work, capsys, content):
    """Every reader of a camera file (undistort, measure, calibrate --truth, undistort --new-camera) refuses
    nesting beyond calibrate.jsonio.MAX_DEPTH before parsing."""
    (work / "deep.json").write_text(content)
    before = snapshot(work)
    for argv in (["undistort", "a.png", "--camera", "deep.json", "--out", "u"],
                 ["measure", "--camera", "deep.json", "--pixels", "30,20"],
                 ["calibrate", "a.png", "b.png", "c.png", "--truth", "deep.json"],
                 ["undistort", "a.png", "--camera", "camera.json", "--new-camera", "deep.json", "--out", "u"]):
        line = refused(argv, capsys, "deep.json: not ")
        assert line.endswith("(nests deeper than 32 levels of arrays and objects, at line 1)"), line
    assert snapshot(work) == before


def test_deep_mrcal_literal_is_a_value_error():
    """camsim's .cameramodel reader: a literal too deep for Python's parser is a ValueError, not a crash."""
    from camsim.calibrate import exports

    for text in ("[" * 200000 + "]" * 200000, "{'intrinsics': " + "(" * 5000 + ")" * 5000 + "}"):
        with pytest.raises(ValueError, match="not an mrcal .cameramodel literal"):
            exports.read_mrcal_text(text)


def test_nesting_bound_skips_strings_and_names_the_line():
    from camsim.calibrate import jsonio

    assert jsonio.loads('{"a": "' + "[" * 100 + '", "b": [[1]]}') == {"a": "[" * 100, "b": [[1]]}
    with pytest.raises(ValueError, match="nests deeper than 32 levels of arrays and objects, at line 3"):
        jsonio.loads('{\n"x":\n' + "[" * 33 + "]" * 33 + "}")


@pytest.mark.parametrize("extra, expected", [
    (["--plane", "z=nan"], "--plane must be 'x=A', 'y=A' or 'z=A' (metres), or 'PX,PY,PZ:NX,NY,NZ' (a point and the "
                           "normal), finite numbers; got 'z=nan'"),
    (["--plane", "z=inf"], "finite numbers; got 'z=inf'"),
    (["--plane", "1,2:3"], "--plane must be"),
    (["--plane", "0,0,0:0,0,0"], "plane: the normal must not be zero"),
    (["--plane", "w=1"], "--plane must be"),
    (["--plane", "0,0,1e300:0,0,1"], "--plane must be"),
    (["--pixels", "nan,20"], "--pixels: 'nan,20' is not finite"),
    (["--pixels", "inf,inf"], "--pixels: 'inf,inf' is not finite"),
    (["--pixels", "30"], "--pixels: expected 'u,v' in pixels"),
    (["--pixels", "900,20"], "--pixels: (900.0, 20.0) is outside the 64x48 image"),
    (["--view", "nope"], "view 'nope' is not in the camera model; views: v"),
])
def test_measure_bad_arguments(work, capsys, extra, expected):
    argv = ["measure", "--camera", "camera.json", "--pixels", "30,20"]
    if "--pixels" in extra:
        argv = argv[:3]
    before = snapshot(work)
    refused(argv + extra, capsys, expected)
    assert snapshot(work) == before


def test_measure_needs_a_view_name_with_several_views(work, capsys):
    camera_json(work / "two.json", views=[{"name": "a", "R": ROTATION, "t": [0, 0, 2]},
                                          {"name": "b", "R": ROTATION, "t": [0, 0, 3]}])
    refused(["measure", "--camera", "two.json", "--pixels", "30,20"], capsys, "--view is needed: the camera model "
            "has 2 views (a, b)")


@pytest.mark.parametrize("extra, expected", [
    (["--alpha", "nan"], "argument --alpha: must be a number in [0, 1]; got 'nan'"),
    (["--alpha", "-1"], "argument --alpha: must be a number in [0, 1]"),
    (["--alpha", "x"], "argument --alpha: must be a number in [0, 1]"),
    (["--interpolation", "cubic-spline"], "argument --interpolation: invalid choice"),
    (["--method", "sideways"], "argument --method: invalid choice"),
    (["--alpha", "0.5", "--new-camera", "camera.json"], "not allowed with argument --alpha"),
])
def test_undistort_bad_arguments(work, capsys, extra, expected):
    before = snapshot(work)
    refused(["undistort", "a.png", "--camera", "camera.json", "--out", "u"] + extra, capsys, expected)
    assert snapshot(work) == before


def test_undistort_is_all_or_nothing(work, capsys):
    """A later image that cannot be read leaves no earlier image behind (the outputs appear together)."""
    (work / "broken.png").write_bytes(b"\x89PNG\r\n\x1a\nnot really")
    (work / "empty.png").write_bytes(b"")
    (work / "sub").mkdir()
    cv2.imwrite(str(work / "sub" / "a.png"), np.zeros((H, W), np.uint8))
    cv2.imwrite(str(work / "small.png"), np.zeros((10, 10), np.uint8))
    before = snapshot(work)
    refused(["undistort", "a.png", "b.png", "broken.png", "--camera", "camera.json", "--out", "u", "--quiet"], capsys,
            "broken.png: cannot be decoded as an image")
    refused(["undistort", "a.png", "empty.png", "--camera", "camera.json", "--out", "u", "--quiet"], capsys,
            "empty.png: the file is empty")
    refused(["undistort", "a.png", "small.png", "--camera", "camera.json", "--out", "u", "--quiet"], capsys,
            "small.png: undistort: image is 10x10 px but the camera model's image_size is 64x48")
    refused(["undistort", "a.png", "sub/a.png", "--camera", "camera.json", "--out", "u"], capsys,
            "would both be written as a.png")
    refused(["undistort", "camera.json", "--camera", "camera.json", "--out", "u"], capsys, "unsupported file type")
    refused(["undistort", "nope.png", "--camera", "camera.json", "--out", "u"], capsys, "nope.png: no such file")
    assert snapshot(work) == before


@pytest.mark.parametrize("argv, expected", [
    (["calibrate", "nope.png"], "nope.png: no such file"),
    (["calibrate", "."], ".: not a file"),
    (["calibrate", "a.png", "a.png", "b.png"], "a.png and a.png are the same file; each view must be a different"),
    (["calibrate", "a.png", "copy.png", "b.png"], "a.png and copy.png are identical images"),
    (["calibrate", "a.png", "empty.png"], "empty.png: the file is empty"),
    (["calibrate", "a.png", "garbage.png", "b.png"], "garbage.png: cannot be decoded as an image"),
    (["calibrate", "a.png", "notes.txt", "b.png"], "notes.txt: unsupported file type '.txt'"),
    (["calibrate", "a.png", "b.png", "small.png"], "small.png: image size 10x10 differs from the first image's 64x48"),
    (["calibrate", "a.png", "b.png", "c.png"], "a board was found in 0 of 3 views; calibration needs at least 3"),
    (["calibrate", "a.png", "--square-mm", "nan"], "argument --square-mm: must be the square size in millimetres"),
    (["calibrate", "a.png", "--square-mm", "inf"], "argument --square-mm: must be the square size"),
    (["calibrate", "a.png", "--square-mm", "-25"], "argument --square-mm: must be the square size"),
    (["calibrate", "a.png", "--square-mm", "0"], "argument --square-mm: must be the square size"),
    (["calibrate", "a.png", "--board", "9by6"], "argument --board: must be COLSxROWS of inner corners"),
    (["calibrate", "a.png", "--board", "1x6"], "argument --board: must be COLSxROWS"),
    (["calibrate", "a.png", "--board", "99999x6"], "argument --board: must be COLSxROWS"),
    (["calibrate", "a.png", "--detector", "magic"], "argument --detector: invalid choice: 'magic'"),
    (["calibrate", "a.png", "b.png", "c.png", "--truth", "nope.json"], "nope.json: cannot read a camera model"),
    (["calibrate", "a.png", "b.png", "c.png", "--truth", "garbage.png"], "garbage.png: not a camera.json"),
])
def test_calibrate_photos_bad_input(work, capsys, argv, expected):
    (work / "copy.png").write_bytes((work / "a.png").read_bytes())
    (work / "empty.png").write_bytes(b"")
    (work / "garbage.png").write_bytes(b"\x89PNG\r\n\x1a\n" + bytes(range(256)))
    (work / "notes.txt").write_text("a\n")
    cv2.imwrite(str(work / "small.png"), np.zeros((10, 10), np.uint8))
    before = snapshot(work)
    refused(argv, capsys, expected)
    assert snapshot(work) == before and not (work / "calibration").exists()


def test_control_characters_in_names_are_not_printed_raw(work, capsys):
    from camsim.cli import main

    name = "evil\x1b[31m\nname.png"
    assert main(["calibrate", name]) == 2
    err = capsys.readouterr().err
    assert "\x1b" not in err and err.count("\n") == 1 and "evil\\x1b[31m\\nname.png: no such file" in err


@pytest.fixture
def colour_photo(work):
    """A linear 16-bit 'photo' that is no ColorChecker: a flat grey."""
    cv2.imwrite("grey.tif", np.full((120, 160, 3), 20000, np.uint16))
    cv2.imwrite("eight.png", np.full((120, 160, 3), 100, np.uint8))
    (work / "run").mkdir()
    (work / "run" / "truth").mkdir()
    (work / "run" / "truth" / "colorchecker.json").write_text("{not json")
    return work


@pytest.mark.parametrize("argv, expected", [
    (["calibrate", "colour", "nope"], "nope: no such file or folder"),
    (["calibrate", "colour", "."], ".: not a run of a colorchecker scene (no truth/colorchecker.json)"),
    (["calibrate", "colour", "run"], "colorchecker.json: not a colorchecker truth file"),
    (["calibrate", "colour", "grey.tif"], "a photo needs --detect (cv2.mcc) or --corners"),
    (["calibrate", "colour", "eight.png", "--corners", "10,10,150,10,150,110,10,110"], "expected a 16-bit linear"),
    (["calibrate", "colour", "grey.tif", "--corners", "nan,10,150,10,150,110,10,110"],
     "argument --corners: must be 8 finite numbers"),
    (["calibrate", "colour", "grey.tif", "--corners", "1,2,3"], "argument --corners: must be 8 finite numbers"),
    (["calibrate", "colour", "grey.tif", "--corners", "10,10,10,10,10,10,10,10"], "the chart's patches are "
                                                                                   "degenerate"),
    (["calibrate", "colour", "grey.tif", "--corners", "10,10,150,110,150,10,10,110"], "camsim: error: the chart"),
    (["calibrate", "colour", "grey.tif", "--corners=-500,10,150,10,150,110,10,110"], "the chart reaches outside"),
    (["calibrate", "colour", "grey.tif", "--corners", "10,10,150,10,150,110,10,110"],
     "no ColorChecker at the given place: the neutral row (white to black) does not get darker"),
    (["calibrate", "color", "grey.tif", "--corners", "10,10,150,10,150,110,10,110"], "no ColorChecker at the given"),
    (["calibrate", "colour", "grey.tif", "--detect"], "no ColorChecker found by cv2.mcc"),
    (["calibrate", "colour", "grey.tif", "--chart", "nosuch"], "argument --chart: invalid choice: 'nosuch'"),
    (["calibrate", "colour", "grey.tif", "--demosaic", "magic"], "argument --demosaic: invalid choice: 'magic'"),
    (["calibrate", "colour", "grey.tif", "--corners", "10,10,150,10,150,110,10,110", "--shading", "cos4"],
     "--shading cos4 needs a run's true camera matrix"),
])
def test_calibrate_colour_bad_input(colour_photo, capsys, argv, expected):
    before = snapshot(colour_photo)
    refused(argv, capsys, expected)
    assert snapshot(colour_photo) == before


@pytest.mark.parametrize("argv, expected", [
    ([], None),
    (["frobnicate"], "argument COMMAND: invalid choice: 'frobnicate'"),
    (["run"], "the following arguments are required: config, --out"),
    (["run", "x.yaml"], "the following arguments are required: --out"),
    (["study"], "the following arguments are required: SUBCOMMAND"),
    (["study", "focus"], "argument SUBCOMMAND: invalid choice: 'focus'"),
    (["calibrate"], "the following arguments are required: SUBCOMMAND"),
    (["validate"], "the following arguments are required: config"),
    (["run", "x.yaml", "--out", "o", "--frobnicate"], "unrecognized arguments: --frobnicate"),
    (["schema", "extra"], "unrecognized arguments: extra"),
])
def test_cli_misuse(tmp_path, capsys, monkeypatch, argv, expected):
    from camsim.cli import main

    monkeypatch.chdir(tmp_path)
    if expected is None:  # no command: the help, on stderr, exit 2
        assert main(argv) == 2
        assert "COMMAND" in capsys.readouterr().err
    else:
        refused(argv, capsys, expected)
    assert not list(tmp_path.iterdir())


@pytest.mark.parametrize("argv", [["--help"], ["run", "--help"], ["study", "--help"], ["study", "dof", "--help"],
                                  ["calibrate", "--help"], ["calibrate", "colour", "--help"],
                                  ["calibrate", "color", "--help"], ["calibrate", "geometric", "--help"],
                                  ["calibrate", "radiometric", "--help"], ["undistort", "--help"],
                                  ["measure", "--help"], ["validate", "--help"], ["schema", "--help"]])
def test_help_for_every_command(capsys, argv):
    from camsim.cli import main

    assert main(argv) == 0
    out = capsys.readouterr().out
    assert out.startswith("usage: camsim")


def test_top_help_lists_every_command_and_version(capsys):
    from camsim.cli import COMMANDS, main

    assert main(["--help"]) == 0
    out = capsys.readouterr().out
    for words, _, _ in COMMANDS:
        assert f"camsim {' '.join(words)} " in out, words
    assert main(["calibrate", "--help"]) == 0
    out = capsys.readouterr().out
    assert all(w in out for w in ("geometric", "colour", "radiometric"))
    assert main(["--version"]) == 0
    assert capsys.readouterr().out.startswith("camsim ")


def test_rolling_shutter_bad_input(work, capsys):
    refused(["calibrate", "rolling-shutter", work, "--frame-period-s", "0.05"], capsys,
            "not a run folder with calibration/corners.json and exposure.json")
    refused(["calibrate", "rolling-shutter", work, "--frame-period-s", "0"], capsys, "must be a positive number")
    refused(["calibrate", "rolling-shutter", work, "--frame-period-s", "nan"], capsys, "must be a positive number")
