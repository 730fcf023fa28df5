"""Per-stage random streams derived from the one config seed (numpy SeedSequence), so that changing how many
draws one stage makes never shifts another stage's numbers."""
from __future__ import annotations

import numpy as np

STAGES = {"views": 1, "render": 2, "sensor": 3, "rig": 4, "coverage": 5}


def stage_sequence(seed: int, stage: str, *keys: int) -> np.random.SeedSequence:
    return np.random.SeedSequence([seed, STAGES[stage], *keys])


def stage_rng(seed: int, stage: str, *keys: int) -> np.random.Generator:
    return np.random.default_rng(stage_sequence(seed, stage, *keys))


def render_seed(seed: int, view_index: int) -> int:
    """A 31-bit Mitsuba sampler seed for one view."""
    return int(stage_sequence(seed, "render", view_index).generate_state(1)[0] & 0x7FFFFFFF)


def trial_seed(seed: int, trial: int) -> int:
    """A config seed of its own for one Monte Carlo trial (``camsim calibrate coverage --new-poses``)."""
    return int(stage_sequence(seed, "coverage", trial).generate_state(1, np.uint64)[0] & np.uint64(2**63 - 1))


def pass_seed(view_seed: int, name: str) -> int:
    """A 31-bit Mitsuba sampler seed for the pass ``name`` of a view rendered with ``view_seed``."""
    import zlib

    return int(np.random.SeedSequence([view_seed, STAGES["render"], zlib.crc32(name.encode())])
               .generate_state(1)[0] & 0x7FFFFFFF)
