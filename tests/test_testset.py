"""The fixed test set: ten generated buildings, shipped, exactly what the generator makes for their seeds."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from wallfollow.errors import WallfollowError
from wallfollow.experiments.testset import TEST_SEEDS, map_name, map_plan, world_paths, write_test_set
from wallfollow.sim.floorplan import TEST_SEED_MIN
from wallfollow.sim.maps import load_map


def test_the_test_set_is_ten_maps_with_seeds_no_training_uses() -> None:
    assert len(TEST_SEEDS) == 10
    assert min(TEST_SEEDS) >= TEST_SEED_MIN
    assert [p.stem for p in world_paths()] == [map_name(s) for s in TEST_SEEDS]


def test_the_shipped_maps_are_what_the_generator_makes(tmp_path: Path) -> None:
    """Changing the generator changes the test set: regenerate it on purpose, never by accident."""
    fresh = write_test_set(tmp_path)
    for shipped, made in zip(world_paths(), fresh, strict=True):
        assert shipped.name == made.name
        assert shipped.read_text("utf-8") == made.read_text("utf-8")
        doors = shipped.with_suffix(".doors.json")
        assert json.loads(doors.read_text("utf-8")) == json.loads(
            made.with_suffix(".doors.json").read_text("utf-8")
        )
        assert np.array_equal(load_map(shipped).grid.occupied, load_map(made).grid.occupied)


def test_a_seed_outside_the_test_set_is_refused() -> None:
    with pytest.raises(WallfollowError, match="not a test-set seed"):
        map_plan(0)
