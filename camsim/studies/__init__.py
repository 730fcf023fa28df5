"""Parameter sweeps (``camsim study NAME``): each renders once where it can, writes a CSV table, plots and a
contact sheet. ``STUDIES`` names each study's module; each has ``SETTINGS`` (its pydantic model of the
``study:`` block) and ``check(cfg, settings)`` (what it needs of the scene)."""
from __future__ import annotations

import importlib

STUDIES = {"dof": "camsim.studies.dof", "exposure": "camsim.studies.exposure", "dolly": "camsim.studies.dolly"}


def check_study(cfg) -> str | None:
    """The name of the study whose block ``cfg`` holds, after checking the block as that study would (ConfigError);
    None without a study block. The study is the one whose required keys the block has."""
    from . import common

    if cfg.study is None:
        return None
    modules = {name: importlib.import_module(module) for name, module in STUDIES.items()}

    def score(module):
        required = [k for k, f in module.SETTINGS.model_fields.items() if f.is_required()]
        return sum(k in cfg.study for k in required) / len(required)

    name = max(modules, key=lambda n: score(modules[n]))
    if score(modules[name]) == 0:
        required = {n: ", ".join(k for k, f in m.SETTINGS.model_fields.items() if f.is_required())
                    for n, m in modules.items()}
        raise cfg.error(("study",), "matches no study; a study block holds the keys of one of: "
                        + "; ".join(f"{n} ({keys})" for n, keys in required.items()))
    settings = common.parse_study(cfg, modules[name].SETTINGS)
    modules[name].check(cfg, settings)
    return name
