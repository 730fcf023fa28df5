"""calibration.model / calibration.fix in the config and --model / --fix on the command line: bad input is one
line naming the key, exit 2."""
from pathlib import Path

import pytest

from camsim.cli import main

ROOT = Path(__file__).resolve().parents[3]


def _validate(tmp_path, capsys, calibration: str) -> tuple[int, list[str]]:
    path = tmp_path / "c.yaml"
    path.write_text((ROOT / "scenes" / "calibration_checkerboard.yaml").read_text() + f"calibration:\n{calibration}")
    code = main(["validate", str(path)])
    return code, capsys.readouterr().err.strip().splitlines()


@pytest.mark.parametrize("calibration, key, text", [
    ("  model: brown\n", "calibration.model", "must be one of 'auto', 'auto_pinhole', 'k1k2'"),
    ("  model: k1k2\n  fix: [k3]\n", "calibration.fix", "cannot fix 'k3' in model 'k1k2'"),
    ("  fix: [p1]\n", "calibration.fix", "p1 can only be fixed together with p2"),
    ("  fix: [k3, k3]\n", "calibration.fix", "twice"),
    ("  fix: [fx]\n", "calibration.fix[0]", "must be one of"),
    ("  fix: [s1, s2, s3, s4]\n", "calibration.fix", "not in any model auto chooses from"),
    ("  model: fisheye\n  fix_aspect_ratio: true\n", "calibration.fix_aspect_ratio", "fisheye"),
])
def test_bad_model_or_fix_is_one_line_naming_the_key(tmp_path, capsys, calibration, key, text):
    code, lines = _validate(tmp_path, capsys, calibration)
    assert code == 2 and len(lines) == 1 and f": {key}: " in lines[0] and text in lines[0], lines


def test_good_model_and_fix_validate(tmp_path, capsys):
    code, lines = _validate(tmp_path, capsys, "  model: k1k2p1p2k3\n  fix: [k3, cx, cy]\n")
    assert code == 0, lines


def test_cli_fix_argument_refuses_unknown_names(tmp_path, capsys):
    img = tmp_path / "a.png"
    img.write_bytes(b"x")
    assert main(["calibrate", str(img), "--fix", "k9"]) == 2
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1 and "--fix" in lines[0] and "k9" in lines[0], lines


def test_the_cli_and_the_config_offer_the_models_calibrate_knows():
    """--model's and calibration.model's lists are written out (--help stays light, without cv2; the config's is a
    Literal for its schema); they must name exactly calibrate.models.MODEL_CHOICES."""
    import typing

    from camsim.calibrate import models
    from camsim.commands import calibrate_geometric
    from camsim.config.calibration import CalibrationConfig

    assert set(calibrate_geometric.MODEL_CHOICES) == set(models.MODEL_CHOICES)
    assert set(typing.get_args(CalibrationConfig.model_fields["model"].annotation)) == set(models.MODEL_CHOICES)
