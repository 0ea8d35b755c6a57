"""Start poses only in enclosed free space, in parts large enough for a lap of the wall-following line."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from numpy.typing import NDArray
from PIL import Image

from wallfollow.errors import WallfollowError
from wallfollow.sim.maps import LoadedMap, load_map

RES_M = 0.05
PX = 20  # pixels a metre: 0.05 m each


def _rect(img: NDArray[np.uint8], x0: float, y0: float, x1: float, y1: float, wall_m: float = 0.1) -> None:
    """Walls of a rectangle [m] (map coordinates from the bitmap's lower-left corner) into ``img``."""
    h = img.shape[0]
    w = round(wall_m * PX)
    c0, c1 = round(x0 * PX), round(x1 * PX)
    r0, r1 = h - round(y1 * PX), h - round(y0 * PX)
    img[r0 : r0 + w, c0:c1] = img[r1 - w : r1, c0:c1] = 0
    img[r0:r1, c0 : c0 + w] = img[r0:r1, c1 - w : c1] = 0


def _world(tmp_path: Path, img: NDArray[np.uint8], boundary: int, robot: str = "") -> LoadedMap:
    img[0, 0] = img[-1, -1] = 0  # corner specks: the bitmap's box is the whole image
    Image.fromarray(img, mode="L").save(tmp_path / "map.png")
    h, w = img.shape
    world = tmp_path / f"w{boundary}{len(robot)}.world"
    world.write_text(
        f"resolution {RES_M}\n"
        f'floorplan( bitmap "map.png" size [ {w / PX} {h / PX} 0.5 ] boundary {boundary} )\n{robot}',
        encoding="utf-8",
    )
    return load_map(world)


def _inside(poses: NDArray[np.float64], box: tuple[float, float, float, float]) -> NDArray[np.bool_]:
    x0, y0, x1, y1 = box
    return (poses[:, 0] > x0) & (poses[:, 0] < x1) & (poses[:, 1] > y0) & (poses[:, 1] < y1)


@pytest.mark.parametrize("boundary", [0, 1])
def test_starts_lie_inside_the_building_not_by_its_outer_wall_or_the_legend(
    tmp_path: Path, boundary: int
) -> None:
    """A 6 m x 4 m building drawn in a 12 m x 8 m bitmap, a legend block in the margin."""
    img = np.full((8 * PX, 12 * PX), 255, dtype=np.uint8)
    _rect(img, 3.0, 2.0, 9.0, 6.0)
    img[-round(1.5 * PX) : -round(0.5 * PX), round(0.5 * PX) : round(2.5 * PX)] = 0  # the legend
    loaded = _world(tmp_path, img, boundary)
    starts = loaded.start_sampler().candidates
    assert starts.shape[0] > 500
    assert _inside(starts, (-3.0, -2.0, 3.0, 2.0)).all()  # the building, centred on the origin
    # Around the building, its outer wall would hold as many starts again: none is drawn there.
    wide = loaded.start_sampler()
    assert not wide.enclosed[0, :].any() and not wide.enclosed[:, 0].any()


def test_parts_too_small_for_a_lap_and_hollow_obstacles_get_no_start(tmp_path: Path) -> None:
    img = np.full((6 * PX, 10 * PX), 255, dtype=np.uint8)
    _rect(img, 0.0, 0.0, 10.0, 6.0)  # the building
    _rect(img, 0.0, 0.0, 6.0, 6.0)  # a big room, 6 m x 6 m ...
    _rect(img, 7.0, 0.0, 8.8, 1.8)  # ... a closed room 1.8 m across (no lap fits at 0.75 m)
    _rect(img, 2.0, 2.5, 4.2, 3.3)  # a hollow pillar in the big room, drawn as its outline
    loaded = _world(tmp_path, img, 0)
    starts = loaded.start_sampler().candidates
    assert not _inside(starts, (2.0, -3.0, 3.8, -1.2)).any()  # the small room (world = map - (5, 3))
    assert not _inside(starts, (-3.0, -0.5, -0.8, 0.3)).any()  # inside the pillar's outline
    assert _inside(starts, (-5.0, -3.0, 1.0, 3.0)).sum() > 500  # the big room, around the pillar too
    assert _inside(starts, (1.0, -3.0, 5.0, 3.0)).sum() > 100  # the corridor part right of the rooms


def test_an_open_arena_is_where_the_world_puts_its_robot(tmp_path: Path) -> None:
    """Stage's cave: an arena closed only by the boundary, islands in it, the robots in the arena."""
    img = np.full((8 * PX, 8 * PX), 255, dtype=np.uint8)
    img[3 * PX : 5 * PX, 3 * PX : 5 * PX] = 0  # a solid island
    with pytest.raises(WallfollowError, match="no start pose"):
        _ = _world(tmp_path, img.copy(), 1).start_sampler().candidates  # no robot: nothing is enclosed
    with_robot = _world(tmp_path, img, 1, "pioneer2dx( pose [ -3 -3 0 0 ] )\n")
    starts = with_robot.start_sampler().candidates
    assert starts.shape[0] > 500
    assert _inside(starts, (-4.0, -4.0, 4.0, 4.0)).all()


def test_starts_keep_clear_of_what_only_the_body_hits(tmp_path: Path) -> None:
    img = np.full((4 * PX, 6 * PX), 255, dtype=np.uint8)
    _rect(img, 0.0, 0.0, 6.0, 4.0)
    Image.fromarray(img, mode="L").save(tmp_path / "room.png")
    world = tmp_path / "step.world"
    world.write_text(
        f"resolution {RES_M}\n"
        'floorplan( bitmap "room.png" size [ 6 4 0.5 ] )\n'
        "pioneer3dx( pose [ 0 0 0 0 ] size [ 0.5 0.4 0.22 ] ranger( sensor( samples 181 fov 180 ) ) )\n"
        "model( pose [ 0 -1.3 0 0 ] size [ 3 0.3 0.1 ] )\n",  # a low step along the bottom wall
        encoding="utf-8",
    )
    loaded = load_map(world)
    assert loaded.body_grid is not None and not np.array_equal(loaded.body.occupied, loaded.grid.occupied)
    sampler = loaded.start_sampler()
    starts = sampler.candidates
    ix, iy = loaded.grid.world_to_cell(starts[:, 0], starts[:, 1])
    assert (sampler.clearance_m[iy, ix] >= 0.4).all()  # no start closer than 0.4 m to the step either
    assert not _inside(starts, (-1.45, -1.6, 1.45, -0.8)).any()  # none along the step
    assert _inside(starts, (-2.5, -1.6, 2.5, -0.8)).any()  # but along the wall beyond its ends
