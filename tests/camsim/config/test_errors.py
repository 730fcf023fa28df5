"""Broken configs: one clear line naming the key (and line), exit status 2, nothing written; plus validate/schema."""
from __future__ import annotations

import json

import pytest

from camsim.cli import main
from conftest import small_calibration_config, write_config

SX220 = "Canon PowerShot SX220 HS & compatibles, with CHDK's DNG"   # a lensfun lens with every correction
BROKEN = [
    # (override, expected text in the message)
    ({"camera.focus_distance_m": 0.005}, "camera.focus_distance_m: must be beyond the focal length"),
    ({"camera.f_number": 0}, "camera.f_number: must be >= 0.5; got 0"),
    ({"camera.f_number": -2.8}, "camera.f_number: must be >= 0.5; got -2.8"),
    ({"camera.pixel_pitch_um": 0}, "camera.pixel_pitch_um"),
    ({"camera.resolution": [640]}, "camera.resolution"),
    ({"camera.zoom_mm": 50}, "camera.zoom_mm: unknown key (allowed here: resolution"),
    ({"sensor.cfa": "RGBX"}, "sensor.cfa: unknown CFA 'RGBX'; allowed: ['RGGB', 'BGGR', 'GRBG', 'GBRG', 'RGBW'"),
    ({"sensor.peak_qe": 1.5}, "sensor.peak_qe: must be <= 1; got 1.5"),
    ({"sensor.black_level_dn": 5000}, "sensor.black_level_dn: must be below the white level"),
    ({"sensor.exposure_time_s": "long"}, "sensor.exposure_time_s: must be a number; got 'long'"),
    ({"illumination.illuminant": "D66"}, "illumination.illuminant: unknown illuminant 'D66'"),
    ({"targets": [{"type": "sphere"}]}, "targets[0]: type must be one of checkerboard, emitter, colorchecker, edge, charuco, aprilgrid; got 'sphere'"),
    ({"targets": [{"type": "checkerboard", "square_mm": -25}]}, "targets[0].square_mm: must be > 0; got -25"),
    ({"views": {"poses": [{"position_m": [0, 0, 0.5], "look_at_m": [0, 0, 1]}]}}, "is behind the camera"),
    ({"views": {"poses": [{"position_m": [0, 0, -0.5]}]}}, "give exactly one of look_at_m or yaw_pitch_roll_deg"),
    ({"views": {"generate": {"count": 4, "distance_m": [0.05, 0.06]}}}, "views.generate: could only generate"),
    ({"render.spp": 0}, "render.spp: must be >= 1; got 0"),
    ({"seed": -1}, "seed: must be >= 0; got -1"),
    # a real lens: the key at fault, whichever the lens's own check finds
    ({"camera.lens": {"prescription": "no_such.dat"}}, "camera.lens.prescription: prescription file 'no_such.dat' "
                                                       "not found"),
    ({"camera.lens": {"prescription": "dgauss_50mm"}, "camera.f_number": 1.4},
     "camera.f_number: 1.4 is faster than the lens 'dgauss_50mm' wide open (f/2.03)"),
    ({"camera.lens": {"prescription": "dgauss_50mm"}, "camera.focus_distance_m": 0.012},
     "camera.focus_distance_m: the lens 'dgauss_50mm' cannot focus at 0.012 m from the film"),
    ({"camera.lens": {"prescription": "dgauss_50mm"}, "camera.pixel_pitch_um": 40},
     "camera.lens: no chief ray reaches the film beyond"),
    ({"camera.lens": {"prescription": "dgauss_50mm"}, "camera.distortion": "opencv_sample"},
     "camera.distortion: the real lens (camera.lens) has its own distortion"),
    ({"camera.lens": {"prescription": "dgauss_50mm"}, "camera.pinhole": True}, "camera.pinhole: the real lens"),
    ({"camera.lens": {"prescription": "dgauss_50mm", "zoom": 2}}, "camera.lens.zoom: unknown key"),
    # a lensfun lens (skipped without lensfunpy)
    ({"camera.lens": {"lensfun": "Canon EF 50mm f/1.8 MkIII"}},
     "camera.lens.lensfun: no lens 'Canon EF 50mm f/1.8 MkIII' in lensfun's database"),
    ({"camera.lens": {"lensfun": SX220}, "camera.f_number": 2.0}, "camera.f_number: "),
    ({"camera.lens": {"lensfun": SX220},
      "camera.focal_length_mm": 500.0}, "camera.focal_length_mm: "),
    ({"camera.lens": {"lensfun": SX220}, "camera.pixel_pitch_um": [7.5, 8.0]},
     "camera.pixel_pitch_um: lensfun's models are for square pixels"),
    ({"camera.lens": {"lensfun": SX220}, "camera.distortion": "opencv_sample"}, "camera.distortion: the "),
    ({"camera.lens": {"lensfun": SX220, "prescription": "dgauss_50mm"}},
     "camera.lens.prescription: give exactly one of prescription or lensfun"),
    ({"camera.lens": {"prescription": "dgauss_50mm", "lensfun_maker": "Canon"}},
     "camera.lens.lensfun_maker: names the maker of a lensfun lens"),
    ({"camera.lens": {"lensfun": "Nikon AF DX Fisheye-Nikkor 10.5mm f/2.8G ED"}, "camera.focal_length_mm": 10.5},
     "camera.lens.lensfun: 'Nikon AF DX Fisheye-Nikkor 10.5mm f/2.8G ED' is a fisheye equisolid lens"),
]


@pytest.mark.parametrize("override,expected", BROKEN, ids=[e[1][:40] for e in BROKEN])
def test_broken_config_is_refused_cleanly(tmp_path, capsys, override, expected):
    if "lensfun" in str(override):
        pytest.importorskip("lensfunpy")
    cfg = small_calibration_config(**override)
    path = write_config(tmp_path / "scene.yaml", cfg)
    out = tmp_path / "out"
    assert main(["run", str(path), "--out", str(out), "--quiet"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "Traceback" not in err, err
    assert expected in err, err
    assert err.startswith(f"camsim: error: {path}"), err
    assert not out.exists() and sorted(p.name for p in tmp_path.iterdir()) == ["scene.yaml"]


def test_error_names_the_line(tmp_path, capsys):
    path = tmp_path / "scene.yaml"
    path.write_text("targets:\n  - type: checkerboard\nviews:\n  generate: {}\ncamera:\n  f_number: 0\n")
    assert main(["validate", str(path)]) == 2
    assert f"{path}:6: camera.f_number" in capsys.readouterr().err


@pytest.mark.parametrize("text,expected", [
    ("camera: [1, 2\n", "not valid YAML"),
    ("- 1\n- 2\n", "must be a YAML mapping"),
    ("views: {generate: {}}\n", "targets: needs at least one target"),
    ("!!python/object/apply:os.system ['echo unsafe']\n", "not valid YAML"),
])
def test_unreadable_documents(tmp_path, capsys, text, expected):
    path = tmp_path / "scene.yaml"
    path.write_text(text)
    assert main(["validate", str(path)]) == 2
    assert expected in capsys.readouterr().err


def test_missing_file(tmp_path, capsys):
    assert main(["validate", str(tmp_path / "nope.yaml")]) == 2
    assert "nope.yaml: cannot be read (No such file or directory)" in capsys.readouterr().err


def test_validate_and_schema(tmp_path, capsys):
    path = write_config(tmp_path / "scene.yaml", small_calibration_config())
    assert main(["validate", str(path)]) == 0
    assert "valid (1 target(s), 20 view(s), 640x480 px)" in capsys.readouterr().out
    assert main(["schema"]) == 0
    schema = json.loads(capsys.readouterr().out)
    camera = schema["$defs"]["CameraConfig"]["properties"]
    assert camera["focal_length_mm"]["default"] == 8.0 and "millimetres" in camera["focal_length_mm"]["description"]


def test_shipped_scenes_validate(capsys):
    from conftest import ROOT

    for scene in sorted((ROOT / "scenes").glob("*.yaml")):
        assert main(["validate", str(scene)]) == 0, capsys.readouterr().err


def test_calibrate_cli_bad_input(tmp_path, capsys):
    assert main(["calibrate", str(tmp_path / "missing.png")]) == 2
    assert "no such file" in capsys.readouterr().err
    bogus = tmp_path / "bogus.png"
    bogus.write_bytes(b"not an image")
    assert main(["calibrate", str(bogus), "--out", str(tmp_path / "cal")]) == 2
    assert "bogus.png" in capsys.readouterr().err
    assert main(["calibrate", str(bogus), "--board", "9by6"]) == 2
    assert "--board: must be COLSxROWS" in capsys.readouterr().err
