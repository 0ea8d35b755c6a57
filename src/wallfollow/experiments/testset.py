"""The fixed test set: ten generated buildings that no training run sees, shipped as Stage worlds.

The maps are the floor-plan generator's output for ``TEST_SEEDS`` (``sim/floorplan.py``), committed to
``experiments/testmaps/`` so that they stay fixed when the generator changes: a test checks that the
generator still makes exactly these maps, and changing it means regenerating them on purpose
(``wallfollow generate --test-set --out src/wallfollow/experiments/testmaps``) and saying so. Training on
generated maps must use seeds below ``TEST_SEED_MIN``.
"""

from __future__ import annotations

from importlib import resources
from pathlib import Path

import numpy as np

from wallfollow.errors import WallfollowError
from wallfollow.sim.floorplan import TEST_SEED_MIN, Floorplan, generate
from wallfollow.sim.floorplan_io import write_floorplan

TEST_SEEDS = tuple(range(TEST_SEED_MIN, TEST_SEED_MIN + 10))


def map_name(seed: int) -> str:
    """``gen-SEED``: the world's name and file stem."""
    return f"gen-{seed}"


def map_plan(seed: int) -> Floorplan:
    """The generator's plan for one test seed."""
    if seed not in TEST_SEEDS:
        raise WallfollowError(f"{seed} is not a test-set seed ({TEST_SEEDS[0]}-{TEST_SEEDS[-1]})")
    return generate(np.random.default_rng(seed))


def write_test_set(out_dir: Path) -> list[Path]:
    """Write every test map into ``out_dir``; the paths of their world files."""
    return [
        write_floorplan(map_plan(s), out_dir, map_name(s), f"test-set building, generator seed {s}")
        for s in TEST_SEEDS
    ]


def world_paths() -> list[Path]:
    """The shipped world files of the test set, in seed order."""
    root = Path(str(resources.files("wallfollow").joinpath("experiments", "testmaps")))
    paths = [root / f"{map_name(s)}.world" for s in TEST_SEEDS]
    missing = [p.name for p in paths if not p.is_file()]
    if missing:
        raise WallfollowError(f"the test set is incomplete: {', '.join(missing)} missing", str(root))
    return paths
