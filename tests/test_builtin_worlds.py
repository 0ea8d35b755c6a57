"""Checks of the built-in worlds: bitmaps match their geometry, sizes, enclosure, doors, start poses."""

from __future__ import annotations

import importlib.util
import math
import re
import sys
from pathlib import Path
from types import ModuleType
from typing import Any, cast

import numpy as np
import numpy.typing as npt
import pytest
from PIL import Image
from scipy import ndimage

ROOT = Path(__file__).parents[1]
WORLDS_DIR = ROOT / "src" / "wallfollow" / "sim" / "worlds"
NAMES = ["small_room", "office", "hospital"]
RES_M = 0.02
ROBOT_HALF_WIDTH_M = 0.2
FOUR_CONNECTED = ndimage.generate_binary_structure(2, 1)
EIGHT_CONNECTED = np.ones((3, 3), dtype=bool)


def _load_tool() -> ModuleType:
    """Import tools/draw_worlds.py (not a package) by path."""
    spec = importlib.util.spec_from_file_location("draw_worlds", ROOT / "tools" / "draw_worlds.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # dataclasses look their module up while the class is built
    spec.loader.exec_module(module)
    return module


TOOL = _load_tool()


def _world(name: str) -> Any:
    """The tool's geometry data for one world."""
    return TOOL.WORLDS[name]


def _png(name: str) -> npt.NDArray[np.uint8]:
    """The committed bitmap as a uint8 H x W array."""
    with Image.open(WORLDS_DIR / f"{name}.png") as im:
        assert im.mode == "L"
        return np.asarray(im, dtype=np.uint8).copy()


def _world_text(name: str) -> str:
    return (WORLDS_DIR / f"{name}.world").read_text(encoding="utf-8")


def _floorplan_size_m(name: str) -> tuple[float, float]:
    """``size [W H Z]`` of the floorplan block in the .world file."""
    block = re.search(r"floorplan\s*\((.*?)\)", _world_text(name), re.DOTALL)
    assert block is not None
    size = re.search(r"size\s*\[\s*([-\d.]+)\s+([-\d.]+)", block.group(1))
    assert size is not None
    return float(size.group(1)), float(size.group(2))


def _robot_pose(name: str) -> tuple[float, float, float]:
    """``pose [x y z yaw]`` of the pioneer3dx in the .world file (world coordinates, degrees)."""
    text = _world_text(name)
    start = re.search(r"^pioneer3dx\s*\(", text, re.MULTILINE)
    assert start is not None
    pose = re.search(r"pose\s*\[\s*([-\d.]+)\s+([-\d.]+)\s+([-\d.]+)\s+([-\d.]+)\s*\]", text[start.end() :])
    assert pose is not None
    return float(pose.group(1)), float(pose.group(2)), float(pose.group(4))


def _cell(img: npt.NDArray[np.uint8], x_m: float, y_m: float) -> tuple[int, int]:
    """(row, col) of the cell holding map point (x_m, y_m); row 0 is the top."""
    return img.shape[0] - 1 - math.floor(y_m / RES_M), math.floor(x_m / RES_M)


def _map_point(img: npt.NDArray[np.uint8], x_m: float, y_m: float) -> tuple[float, float]:
    """World coordinates (map centred on the origin) to map coordinates (origin bottom-left)."""
    return x_m + img.shape[1] * RES_M / 2.0, y_m + img.shape[0] * RES_M / 2.0


def _free_run_m(img: npt.NDArray[np.uint8], row: int, col: int, along_x: bool) -> float:
    """Length of the run of free cells through (row, col) along x or y."""
    line = img[row, :] if along_x else img[:, col]
    idx = col if along_x else row
    assert line[idx] == 255
    lo = idx
    while lo > 0 and line[lo - 1] == 255:
        lo -= 1
    hi = idx
    while hi < line.size - 1 and line[hi + 1] == 255:
        hi += 1
    return (hi - lo + 1) * RES_M


@pytest.mark.parametrize("name", NAMES)
def test_png_matches_tool(name: str) -> None:
    drawn = cast(npt.NDArray[np.uint8], TOOL.draw(name))
    assert drawn.dtype == np.uint8
    # Pixels, not bytes: PNG encoders of other Pillow/zlib versions may compress the same image differently.
    np.testing.assert_array_equal(_png(name), drawn)


def test_draw_is_deterministic() -> None:
    for name in NAMES:
        assert TOOL.encode_png(TOOL.draw(name)) == TOOL.encode_png(TOOL.draw(name))


@pytest.mark.parametrize("name", NAMES)
def test_png_is_binary_and_walls_touch_edges(name: str) -> None:
    img = _png(name)
    assert set(np.unique(img).tolist()) == {0, 255}
    for edge in (img[0, :], img[-1, :], img[:, 0], img[:, -1]):
        assert (edge == 0).any()


@pytest.mark.parametrize("name", NAMES)
def test_world_size_matches_png(name: str) -> None:
    img = _png(name)
    width_m, height_m = _floorplan_size_m(name)
    assert width_m == pytest.approx(img.shape[1] * RES_M, abs=1e-9)
    assert height_m == pytest.approx(img.shape[0] * RES_M, abs=1e-9)
    assert re.search(r"^resolution\s+0\.02\s*$", _world_text(name), re.MULTILINE)
    assert f'bitmap "{name}.png"' in _world_text(name)
    assert 'include "wallfollow.inc"' in _world_text(name)


@pytest.mark.parametrize(
    ("name", "lo_w_m", "hi_w_m", "lo_h_m", "hi_h_m"),
    [("small_room", 4, 8, 4, 8), ("office", 17, 23, 11, 17), ("hospital", 37, 43, 15, 21)],
)
def test_world_dimensions(name: str, lo_w_m: float, hi_w_m: float, lo_h_m: float, hi_h_m: float) -> None:
    width_m, height_m = _floorplan_size_m(name)
    assert lo_w_m <= width_m <= hi_w_m
    assert lo_h_m <= height_m <= hi_h_m


@pytest.mark.parametrize("name", NAMES)
def test_wall_and_pillar_thickness(name: str) -> None:
    world = _world(name)
    for x0_m, y0_m, x1_m, y1_m in world.obstacles:
        assert min(x1_m - x0_m, y1_m - y0_m) >= 0.1 - 1e-9
    for x0_m, y0_m, x1_m, y1_m in world.pillars:
        assert min(x1_m - x0_m, y1_m - y0_m) >= 0.3 - 1e-9


@pytest.mark.parametrize("name", NAMES)
def test_enclosed_from_robot(name: str) -> None:
    img = _png(name)
    x_m, y_m, _ = _robot_pose(name)
    row, col = _cell(img, *_map_point(img, x_m, y_m))
    labels, _ = ndimage.label(img == 255, structure=EIGHT_CONNECTED)
    region = labels == labels[row, col]
    assert labels[row, col] != 0
    assert not (region[0, :].any() or region[-1, :].any() or region[:, 0].any() or region[:, -1].any())


@pytest.mark.parametrize("name", NAMES)
def test_free_space_is_one_region(name: str) -> None:
    """No unreachable pockets: all free cells form one 4-connected region."""
    _, count = ndimage.label(_png(name) == 255, structure=FOUR_CONNECTED)
    assert count == 1


@pytest.mark.parametrize("name", NAMES)
def test_walls_hang_together(name: str) -> None:
    """Apart from free-standing pillars, all obstacles form one piece: one left-wall-following loop
    passes every wall, door and room."""
    _, count = ndimage.label(_png(name) == 0, structure=EIGHT_CONNECTED)
    assert count == 1 + len(_world(name).pillars)


@pytest.mark.parametrize("name", ["office", "hospital"])
def test_every_door_passable_by_robot(name: str) -> None:
    """Both sides of every door lie in the region the robot's centre can reach from its start pose."""
    img = _png(name)
    clearance_m = ndimage.distance_transform_edt(img == 255) * RES_M
    labels, _ = ndimage.label(clearance_m > ROBOT_HALF_WIDTH_M + 0.02, structure=FOUR_CONNECTED)
    x_m, y_m, _ = _robot_pose(name)
    start = labels[_cell(img, *_map_point(img, x_m, y_m))]
    assert start != 0
    for door in _world(name).doors:
        for side_m in (-0.4, 0.4):
            px_m = door.x_m + (0.0 if door.along_x else side_m)
            py_m = door.y_m + (side_m if door.along_x else 0.0)
            assert labels[_cell(img, px_m, py_m)] == start, (door, side_m)


@pytest.mark.parametrize("name", ["office", "hospital"])
def test_door_widths_match_image(name: str) -> None:
    img = _png(name)
    doors = _world(name).doors
    assert doors
    for door in doors:
        row, col = _cell(img, door.x_m, door.y_m)
        assert _free_run_m(img, row, col, door.along_x) == pytest.approx(door.width_m, abs=RES_M + 1e-9)


def test_office_doors_wide() -> None:
    doors = _world("office").doors
    assert len(doors) >= 6
    assert all(d.width_m >= 1.2 - 1e-9 for d in doors)


def test_hospital_has_small_doors() -> None:
    small = [d for d in _world("hospital").doors if 0.8 <= d.width_m <= 1.0]
    assert len(small) >= 10


def test_small_room_has_no_doors() -> None:
    assert not _world("small_room").doors


def test_office_top_hallway() -> None:
    world = _world("office")
    img = _png("office")
    assert world.narrow_hallway_m is not None
    x_m, y_m = world.narrow_hallway_m
    assert y_m > 0.8 * img.shape[0] * RES_M
    row, col = _cell(img, x_m, y_m)
    assert 1.4 <= _free_run_m(img, row, col, along_x=False) <= 1.8
    assert _free_run_m(img, row, col, along_x=True) >= 4.0


@pytest.mark.parametrize("name", NAMES)
def test_robot_start_pose(name: str) -> None:
    """Free cell, 0.6-0.9 m from the nearest wall, and that wall is on the robot's left."""
    img = _png(name)
    x_m, y_m, yaw_deg = _robot_pose(name)
    assert (x_m, y_m, yaw_deg) == pytest.approx(_world(name).robot_world_pose, abs=1e-3)
    row, col = _cell(img, *_map_point(img, x_m, y_m))
    assert img[row, col] == 255
    dist_px, (near_rows, near_cols) = ndimage.distance_transform_edt(img == 255, return_indices=True)
    assert 0.6 <= dist_px[row, col] * RES_M <= 0.9
    dx = float(near_cols[row, col] - col)
    dy = float(row - near_rows[row, col])
    bearing_deg = math.degrees(math.atan2(dy, dx))
    off_deg = (bearing_deg - (yaw_deg + 90.0) + 180.0) % 360.0 - 180.0
    assert abs(off_deg) <= 45.0


def test_inc_defines_models() -> None:
    text = (WORLDS_DIR / "wallfollow.inc").read_text(encoding="utf-8")
    for model in ("floorplan model", "sicklaser ranger", "pioneer3dx position"):
        assert f"define {model}" in text
    assert re.search(r"sensor\(\s*range \[ 0\.0 8\.0 \] fov 180 samples 181 \)", text)
    for name in NAMES:
        assert re.search(r"sicklaser\(\s*pose \[ 0 0 0 45 \] \)", _world_text(name))


@pytest.mark.parametrize("name", NAMES)
def test_doors_file_matches_tool(name: str) -> None:
    """The shipped doors file (package data used by evaluation) is the one the tool writes now."""
    shipped = (WORLDS_DIR / f"{name}.doors.json").read_text(encoding="utf-8")
    assert shipped == TOOL.doors_json(TOOL.WORLDS[name])
