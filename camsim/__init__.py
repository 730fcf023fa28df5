"""camsim: a physically based camera simulator (spectral rendering through a physical lens, sensor model,
calibration against the ground truth the simulation knows).

The Python API (``camsim.api``): ``camsim.load(path, overrides=None)`` -> Config, ``camsim.assembly(cfg)`` -> the
lens, sensor, views and truth a run builds, ``camsim.run(cfg, out)`` -> RunResult; ``camsim.mitsuba(variant)`` ->
the ``mitsuba`` module in camsim's variant (to build a ``scene: {mitsuba_dict: ...}``); ``camsim.ConfigError``,
``camsim.OutError``. They are imported on first use, so ``import camsim.calibrate`` stays light.
"""
from __future__ import annotations

_API = {"load": "api", "run": "api", "assembly": "api", "mitsuba": "api", "Config": "config", "ConfigError": "config",
        "OutError": "outdir"}
__all__ = sorted(_API)


def __getattr__(name: str):
    if name in _API:
        import importlib

        return getattr(importlib.import_module(f"{__name__}.{_API[name]}"), name)
    raise AttributeError(f"module 'camsim' has no attribute {name!r}")
