"""The wheel installs camsim's stages under its own namespace (camsim.sensor, camsim.renderer, camsim.calibrate,
camsim.optics): no generic top-level names (sensor, renderer, calibrate, optics) that could clash with another
distribution in a user's environment. Built and installed into a fresh virtual environment."""
from __future__ import annotations

import subprocess
import sys
import sysconfig
import venv
import zipfile
from pathlib import Path

from conftest import ROOT


def test_wheel_installs_under_the_camsim_namespace(tmp_path):
    import shutil

    source = tmp_path / "source"  # pip builds in the tree: build a copy, so the checkout stays as it is
    shutil.copytree(ROOT, source, ignore=shutil.ignore_patterns(".git", ".venv", "build", "runs", "__pycache__",
                                                                 "*.egg-info", ".pytest_cache"))
    wheels = tmp_path / "wheels"
    build = subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "-q", "-w",
                            str(wheels), str(source)], capture_output=True, text=True, timeout=600)
    assert build.returncode == 0, build.stderr
    wheel = next(wheels.glob("camsim-*.whl"))
    names = zipfile.ZipFile(wheel).namelist()
    tops = {n.split("/")[0] for n in names if not n.startswith("camsim-")}
    assert tops == {"camsim"}, tops
    for module in ("camsim/sensor/model.py", "camsim/renderer/camera.py", "camsim/calibrate/geometric.py",
                   "camsim/optics/thin_lens.py", "camsim/config.schema.json",
                   "camsim/sensor/presets/imx250_global_shutter.yaml", "camsim/calibrate/camera.schema.json"):
        assert module in names, module

    env_dir = tmp_path / "venv"
    venv.EnvBuilder(with_pip=True).create(env_dir)
    python = env_dir / "bin" / "python"
    install = subprocess.run([str(python), "-m", "pip", "install", "--no-deps", "--no-index", "-q", str(wheel)],
                             capture_output=True, text=True, timeout=600)
    assert install.returncode == 0, install.stderr
    # The dependencies (numpy, mitsuba, ...) come from this environment's site-packages, as a path entry only:
    # its camsim is an editable install whose finder a plain path does not load.
    site = Path(subprocess.check_output(
        [str(python), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"], text=True).strip())
    (site / "deps.pth").write_text(sysconfig.get_paths()["purelib"] + "\n")
    probe = ("import importlib, json, camsim, camsim.sensor.model, camsim.calibrate.pipeline, camsim.optics.lens, "
             "camsim.renderer.scene, camsim.config\n"
             "found = {n: importlib.util.find_spec(n) is not None\n"
             "         for n in ('sensor', 'renderer', 'calibrate', 'optics')}\n"
             "print(json.dumps({'file': camsim.__file__, 'top': found, "
             "'presets': camsim.config.sensor_presets()}))")
    out = subprocess.run([str(python), "-c", probe], capture_output=True, text=True, timeout=300, cwd=tmp_path)
    assert out.returncode == 0, out.stderr
    import json

    info = json.loads(out.stdout)
    assert info["file"].startswith(str(env_dir)) and not any(info["top"].values()), info
    assert "imx250_global_shutter" in info["presets"]
    version = subprocess.run([str(env_dir / "bin" / "camsim"), "--version"], capture_output=True, text=True,
                             timeout=120, cwd=tmp_path)
    assert version.returncode == 0 and version.stdout.startswith("camsim 0."), version.stderr
