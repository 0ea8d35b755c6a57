"""Shared fixtures: small synthetic grids and the path to Stage's own worlds."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from wallfollow.sim.grid import OccupancyGrid

STAGE_WORLDS = Path(__file__).resolve().parents[1].parent / "shared" / "stage" / "worlds"


def random_grid(rng: np.random.Generator, nx: int = 40, ny: int = 30, fill: float = 0.08) -> OccupancyGrid:
    """A grid with random obstacle cells and random origin."""
    occ = rng.random((ny, nx)) < fill
    res = float(rng.choice([0.02, 0.05, 0.1]))
    origin = (float(rng.uniform(-2, 2)), float(rng.uniform(-2, 2)))
    return OccupancyGrid(occ, res, origin)


def box_grid(
    width_m: float = 8.0, height_m: float = 6.0, wall_m: float = 0.1, res: float = 0.02
) -> OccupancyGrid:
    """A rectangular room centred on the origin, walls ``wall_m`` thick."""
    nx, ny = round(width_m / res), round(height_m / res)
    w = round(wall_m / res)
    occ = np.zeros((ny, nx), dtype=np.bool_)
    occ[:w, :] = occ[-w:, :] = True
    occ[:, :w] = occ[:, -w:] = True
    return OccupancyGrid(occ, res, (-width_m / 2, -height_m / 2))


def assert_one_line_error(rc: int, stderr: str, names: str) -> None:
    """The CLI's contract for bad input: exit 2, one stderr line naming ``names``, no traceback."""
    assert rc == 2
    assert "Traceback" not in stderr
    lines = stderr.splitlines()
    assert len(lines) == 1, stderr
    assert lines[0].startswith("wallfollow: error: ")
    assert names in lines[0]


@pytest.fixture
def stage_worlds() -> Path:
    if not STAGE_WORLDS.is_dir():
        pytest.skip("../shared/stage/worlds is not present")
    return STAGE_WORLDS
