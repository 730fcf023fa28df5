"""The Python API: what the ``camsim`` commands do, as functions over config objects.

    import camsim
    cfg = camsim.load("scenes/calibration_checkerboard.yaml", overrides={"camera.f_number": 5.6})
    parts = camsim.assembly(cfg)          # .lens (ThinLensCamera), .sensor (SensorModel), .views, .truth
    mi = camsim.mitsuba()                 # Mitsuba in the run's variant, for a scene in mi.load_dict form:
    cfg = camsim.load({"scene": {"mitsuba_dict": {"type": "scene", ...}}, "views": ...})
    result = camsim.run(cfg, "runs/f5.6")  # RunResult: .out_dir, .views, .calibration, .render_noise
    result.calibration.result.K            # the estimate (calibrate.geometric.GeometricResult)

Errors are the commands' own exceptions: ``camsim.ConfigError`` (bad config, naming the key and line),
``camsim.OutError`` (an --out folder that cannot be used). Warnings about a run go to the ``camsim`` logger;
misuse of these functions raises TypeError or warns with ``warnings.warn``.
"""
from __future__ import annotations

import warnings
from collections.abc import Mapping
from pathlib import Path

from . import config as cfgmod
from .config import Config, ConfigError
from .overrides import Blocked, set_path


def _copy_tree(value):
    """A copy of the dicts and lists of a config (the caller's mapping is never changed); other values are
    shared: a mitsuba_dict holds Mitsuba objects, which cannot be deep-copied."""
    if isinstance(value, Mapping):
        return {k: _copy_tree(v) for k, v in value.items()}
    if isinstance(value, list):
        return [_copy_tree(v) for v in value]
    return value


def load(source: str | Path | Mapping, overrides: Mapping | None = None) -> Config:
    """A validated scene config from a YAML file (or a mapping of the same keys), with ``overrides`` applied
    first as dotted keys (``{"camera.f_number": 5.6, "views.generate.count": 4}``, missing sections created).
    ConfigError names the key (and the file's line) of each problem."""
    if isinstance(source, Mapping):
        data, lines, name, base_dir = _copy_tree(dict(source)), {}, "<config>", None
    elif isinstance(source, (str, Path)):
        data, lines = cfgmod.read_document(source)
        name, base_dir = str(source), Path(source).parent
    else:
        raise TypeError(f"camsim.load: a path or a mapping, not {type(source).__name__}")
    for dotted, value in (overrides or {}).items():
        if not isinstance(data, dict):
            break  # parse() reports a document that is not a mapping
        keys = str(dotted).split(".")
        try:
            set_path(data, tuple(keys), _copy_tree(value))
        except Blocked as exc:
            raise ConfigError(f"{name}: override {dotted}: {'.'.join(keys[:exc.depth])} is not a mapping") from None
    return cfgmod.parse(data, name, lines, base_dir)


def mitsuba(variant: str = "auto"):
    """The ``mitsuba`` module with the variant a run uses selected ('auto': cuda_ad_spectral when a GPU is usable,
    else llvm_ad_spectral, with a suitable libLLVM found): build a ``scene: {mitsuba_dict: ...}`` with its types
    (``mi.ScalarTransform4f``), which belong to one variant."""
    from camsim.renderer import variant as variant_mod

    return variant_mod.select(variant)


def _config_of(cfg, caller: str) -> Config:
    if isinstance(cfg, Config):
        return cfg
    if isinstance(cfg, (str, Path, Mapping)):
        return load(cfg)
    raise TypeError(f"camsim.{caller}: a Config (camsim.load), a path or a mapping, not {type(cfg).__name__}")


def assembly(cfg: Config | str | Path | Mapping):
    """Everything a run builds before it renders (camsim.assemble.Assembly): ``lens`` (the physical thin lens,
    SI units: focal_length_m, f_number, image_distance_m, K, distortion), ``sensor`` (SensorModel: pixel pitch,
    QE, full well, gain, noise model), ``views`` (name, R, t per view), ``truth`` (the CameraModel written to
    truth/camera.json), ``warnings``. ConfigError for what cannot be built."""
    from .assemble import assemble

    return assemble(_config_of(cfg, "assembly"))


def run(cfg: Config | str | Path | Mapping, out: str | Path, *, seed: int | None = None, progress: bool = False):
    """``camsim run``: render every view, simulate the sensor, write the images, calibrate, compare with the
    truth; every output appears in ``out`` when it is done (``out`` is replaced only when it holds an earlier
    camsim output). Returns the RunResult (out_dir, views, timings_s, calibration: calibrate.pipeline.
    CalibrationRun or None, render_noise); for a config with a rig: block the RigResult (camsim.rig: out_dir,
    cameras: name -> RunResult, pairs: each camera's extrinsics to the first (rig.json), between: every other
    pair, summary)."""
    from .runner import run as run_config
    from .studies import check_study

    cfg = _config_of(cfg, "run")
    if cfg.study is not None:
        check_study(cfg)
        warnings.warn("camsim.run renders the scene of a study config once and ignores its study: block; "
                      "`camsim study NAME CONFIG` runs the study", UserWarning, stacklevel=2)
    if seed is not None:
        cfg = cfgmod.with_seed(cfg, seed)
    source = cfg.source_file
    config_path = Path(source) if source and Path(source).is_file() else None
    if cfg.rig is not None:
        from .rig import run as run_rig

        return run_rig(cfg, Path(out), progress=progress, config_path=config_path)
    return run_config(cfg, Path(out), progress=progress, config_path=config_path)
