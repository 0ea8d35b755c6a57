"""Stage models as obstacles: where blocks, nested and rotated models and model bitmaps land, in which
layer (laser, body), what the robot then sees and hits, and Stage's own worlds reported model by model."""

from __future__ import annotations

import json
import math
import tempfile
from importlib import resources
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from numpy.typing import NDArray
from PIL import Image

from tests.conftest import STAGE_WORLDS
from wallfollow.app.cli import main
from wallfollow.errors import WallfollowError
from wallfollow.sim.grid import OccupancyGrid
from wallfollow.sim.laser import LaserSpec, RangeRegions
from wallfollow.sim.maps import LoadedMap, load_map
from wallfollow.sim.world import World

FloatArray = NDArray[np.float64]
INCLUDE = Path(str(resources.files("wallfollow").joinpath("sim", "worlds", "wallfollow.inc")))
REGIONS = RangeRegions((-45.0, -15.0, 15.0, 75.0, 135.0), 0.5, 1.0)

MODELS = """
define box model ( size [ 0.4 0.4 0.5 ] )
define table model
(
  size [ 1.0 0.6 0.65 ]
  block( points 4 point[0] [ 0 0 ] point[1] [ 1 0 ] point[2] [ 1 0.6 ] point[3] [ 0 0.6 ] z [ 0.6 0.65 ] )
  block( points 4 point[0] [ 0 0 ] point[1] [ 0.05 0 ] point[2] [ 0.05 0.05 ] point[3] [ 0 0.05 ]
         z [ 0 0.6 ] )
  block( points 4 point[0] [ 0.95 0.55 ] point[1] [ 1 0.55 ] point[2] [ 1 0.6 ] point[3] [ 0.95 0.6 ]
         z [ 0 0.6 ] )
)
define cart model
(
  size [ 1.0 0.4 0.2 ]
  model( name "crate" pose [ 0.3 0 0 0 ] size [ 0.2 0.2 0.3 ] )   # stacked on the cart's top
)
box( name "box" pose [ 1.0 1.0 0 0 ] )
model( name "shelf" pose [ -1.5 1.2 0.225 0 ] size [ 0.6 0.2 0.075 ] )   # above the body, at the laser
model( name "step" pose [ -1.5 -1.2 0 0 ] size [ 0.6 0.2 0.1 ] )          # below the laser
table( name "table" pose [ 0 0 0 0 ] )
cart( name "cart" pose [ 2.0 -1.0 0 90 ] )
model( name "bar" pose [ 0 1.2 0 45 ] size [ 1.0 0.1 0.5 ] )
model( name "sign" pose [ -2.2 0 0 0 ] size [ 0.4 0.4 0.5 ] bitmap "sign.png" )
model( name "mat" pose [ 1.2 -0.2 0 0 ] size [ 0.4 0.4 0.5 ] obstacle_return 0 )
model( name "zone" pose [ 0.5 -1.5 0 0 ] size [ 0.5 0.5 0.01 ] obstacle_return 0 ranger_return -1 )
"""


def _room(tmp_path: Path, models: str = MODELS, name: str = "models.world") -> Path:
    """A 6 m x 4 m room (0.1 m walls) with the robot of the built-in worlds and ``models``."""
    walls = np.full((200, 300), 255, dtype=np.uint8)
    walls[:5, :] = walls[-5:, :] = walls[:, :5] = walls[:, -5:] = 0
    Image.fromarray(walls, mode="L").save(tmp_path / "room.png")
    sign = np.full((10, 10), 255, dtype=np.uint8)
    sign[:, 0] = sign[-1, :] = 0  # an L: the left column and the bottom row
    Image.fromarray(sign, mode="L").save(tmp_path / "sign.png")
    world = tmp_path / name
    world.write_text(
        f'include "{INCLUDE}"\n'
        'floorplan( name "room" bitmap "room.png" size [ 6 4 0.5 ] )\n'
        'pioneer3dx( name "robot" pose [ -1.5 0 0 0 ] sicklaser( pose [ 0 0 0 45 ] ) )\n' + models,
        encoding="utf-8",
    )
    return world


@pytest.fixture(scope="module")
def furnished() -> LoadedMap:
    with tempfile.TemporaryDirectory() as name:
        return load_map(_room(Path(name)))


def _at(grid: OccupancyGrid, x_m: float, y_m: float) -> bool:
    ix, iy = grid.world_to_cell(np.array([x_m]), np.array([y_m]))
    return bool(grid.contains(ix, iy)[0] and grid.occupied[iy[0], ix[0]])


# (x, y) [m] inside each model's body, and whether the laser (at 0.23 m), the sonar (at 0.2 m: the built-in
# Pioneer has no sonar ranger, so p3dx_sonar's mount on its 0.22 m body) and the body (0-0.22 m) meet it.
PLACES = {
    "box": ((1.0, 1.0), True, True, True),
    "shelf": ((-1.5, 1.2), True, False, False),  # z 0.225-0.3: the laser's height, above the body
    "step": ((-1.5, -1.2), False, False, True),  # z 0-0.1: under the laser and the sonar
    "table top": ((0.0, 0.0), False, False, False),  # z 0.6-0.65: above all
    "table leg (block 2)": ((-0.475, -0.275), True, True, True),  # the block at (0, 0) of 1 x 0.6 units
    "table leg (block 3)": ((0.475, 0.275), True, True, True),
    "cart": ((2.0, -1.3), False, True, True),  # 1.0 x 0.4 turned 90 deg about (2, -1), z 0-0.2
    "crate on the cart": ((2.0, -0.7), True, True, True),  # 0.3 m along the turned cart, z 0.2-0.5
    "bar, turned 45 deg": ((0.3, 1.5), True, True, True),
    "sign's left column": ((-2.39, 0.1), True, True, True),
    "sign's bottom row": ((-2.1, -0.19), True, True, True),
    "mat (obstacle_return 0)": ((1.2, -0.2), True, True, False),
    "zone (invisible, passable)": ((0.5, -1.5), False, False, False),
}


@pytest.mark.parametrize("place", sorted(PLACES))
def test_each_model_lands_where_stage_puts_it_in_its_layers(furnished: LoadedMap, place: str) -> None:
    (x_m, y_m), laser, sonar, body = PLACES[place]
    assert _at(furnished.grid, x_m, y_m) is laser, "laser layer"
    assert _at(furnished.sonar, x_m, y_m) is sonar, "sonar layer"
    assert _at(furnished.body, x_m, y_m) is body, "body layer"


def test_geometry_edges_and_turns(furnished: LoadedMap) -> None:
    grid, body = furnished.grid, furnished.body
    assert _at(grid, 0.81, 1.0) and not _at(grid, 0.78, 1.0)  # the box spans 0.8 .. 1.2 m
    assert not _at(grid, 0.3, 0.9) and not _at(
        grid, -0.3, 1.5
    )  # the bar runs from (-.35, .85) to (.35, 1.55)
    assert _at(grid, -0.3, 0.9)
    assert _at(body, 1.81, -1.0) and not _at(body, 2.25, -1.0)  # the cart: 0.4 m wide once turned
    assert not _at(grid, -2.1, 0.1)  # inside the L's corner: free
    assert body.origin_m == grid.origin_m and body.shape == grid.shape
    assert furnished.sonar.origin_m == grid.origin_m and furnished.sonar.shape == grid.shape


def test_report_counts_models_per_kind_and_says_why_some_are_in_no_layer(furnished: LoadedMap) -> None:
    models = furnished.models
    assert models["model"]["models"] == 7  # shelf, step, the cart's crate, bar, sign, mat, zone
    assert models["box"] == {"models": 1, "laser": 1, "sonar": 1, "collision": 1, "skipped": {}}
    assert models["table"] == {"models": 1, "laser": 1, "sonar": 1, "collision": 1, "skipped": {}}
    # The cart's top is at 0.2 m, the sonar's height (the z test holds its ends): heard, not seen.
    assert models["cart"] == {"models": 1, "laser": 0, "sonar": 1, "collision": 1, "skipped": {}}
    assert models["model"]["laser"] == 5  # shelf, crate, bar, sign, mat
    assert models["model"]["sonar"] == 4  # crate, bar, sign, mat: the shelf is above the sonar
    assert models["model"]["collision"] == 4  # step, crate, bar, sign
    assert models["model"]["skipped"] == {"invisible to lasers; obstacle_return 0": 1}
    assert furnished.warnings == ()


def test_the_body_passes_under_what_only_the_laser_sees_and_stalls_on_what_it_does_not(
    furnished: LoadedMap,
) -> None:
    ahead = LaserSpec(fov_deg=180.0, beams=181, mount_yaw_deg=0.0)  # centre beam along the heading
    world = World(furnished.grid, 2, laser=ahead, body_grid=furnished.body)
    world.set_poses(np.array([[-1.5, 0.3, math.pi / 2], [-1.5, -0.3, -math.pi / 2]]))
    ranges = world.scan()[:, 90]
    assert ranges[0] == pytest.approx(0.8, abs=0.03)  # the shelf's face at y = 1.1 m
    assert ranges[1] == pytest.approx(1.6, abs=0.03)  # past the step, to the wall at y = -1.9 m
    stalled = np.zeros(2, dtype=np.bool_)
    for _ in range(30):  # 1.5 s at 0.5 m/s
        stalled |= world.step(np.array([[0.5, 0.0], [0.5, 0.0]]))
    assert not stalled[0] and world.poses[0, 1] == pytest.approx(1.05, abs=1e-6)  # under the shelf
    assert stalled[1] and world.poses[1, 1] > -1.1 + 0.1  # stopped by the step it never saw
    assert not world.collides(world.poses).any()


def test_fast_state_path_equals_the_full_scan_with_two_layers(furnished: LoadedMap) -> None:
    rng = np.random.default_rng(5)
    grid = furnished.grid
    iy, ix = np.nonzero(~(grid.occupied | furnished.body.occupied))
    pick = rng.integers(0, iy.size, 3000)
    x, y = grid.cell_to_world(ix[pick], iy[pick])
    poses = np.stack([x, y, rng.uniform(-math.pi, math.pi, pick.size)], axis=1)
    world = World(grid, poses.shape[0], body_grid=furnished.body)
    world.set_poses(poses)
    full = REGIONS.classify_ranges(world.scan(), world.laser.bearings_deg)
    np.testing.assert_array_equal(world.classify(REGIONS), full)
    assert (np.bincount(full.ravel(), minlength=3) > 100).all()


box_models = st.lists(
    st.tuples(
        st.floats(-2.4, 2.4),
        st.floats(-1.4, 1.4),
        st.floats(0.05, 1.2),
        st.floats(0.02, 0.6),
        st.floats(-180.0, 180.0),
        st.sampled_from([0.0, 0.1, 0.2, 0.3]),  # z of the model's bottom
    ),
    min_size=1,
    max_size=6,
)


@settings(max_examples=25, deadline=None, database=None, suppress_health_check=[HealthCheck.too_slow])
@given(boxes=box_models, seed=st.integers(0, 2**31))
def test_no_tunnelling_among_models(boxes: list[tuple[float, ...]], seed: int) -> None:
    """Whatever models stand in the room and however the robot drives, its body never ends up in one."""
    text = "resolution 0.05\n" + "".join(
        f"model( pose [ {x} {y} {z} {a} ] size [ {sx} {sy} 0.3 ] )\n" for x, y, sx, sy, a, z in boxes
    )
    with tempfile.TemporaryDirectory() as name:
        loaded = load_map(_room(Path(name), text, f"fuzz{seed}.world"))
    world = World(loaded.grid, 8, body_grid=loaded.body)
    rng = np.random.default_rng(seed)
    iy, ix = np.nonzero(~loaded.body.occupied)
    for _ in range(20):  # free starting poses: redraw the robots that start in a model
        pick = rng.integers(0, iy.size, 8)
        x, y = loaded.grid.cell_to_world(ix[pick], iy[pick])
        poses = np.stack([x, y, rng.uniform(-math.pi, math.pi, 8)], axis=1)
        if not world.collides(poses).any():
            break
    else:
        return  # no room left for a robot
    world.set_poses(poses)
    for _ in range(40):
        cmd = np.stack([rng.uniform(-0.5, 0.5, 8), rng.uniform(-1.5, 1.5, 8)], axis=1)
        world.step(cmd, int(rng.integers(1, 6)))
        assert not world.collides(world.poses).any()
        assert np.isfinite(world.poses).all()


# Per model kind: (models, seen by the laser, seen by the sonar, hit by the body).
STAGE_REPORTS = {
    "simple.world": (
        {"floorplan": (1, 1, 1, 1), "pioneer2dx": (1, 0, 1, 1), "sicklaser": (1, 1, 0, 1)},
        (),
    ),
    "autolab.world": (  # no Pioneer: the laser at 0.23 m, the sonar at 0.2 m, both above the Creates
        {
            "floorplan": (1, 1, 1, 1),
            "cb": (30, 0, 0, 30),
            "charger": (15, 0, 0, 15),
            "model": (135, 0, 0, 75),
        },
        (),
    ),
    "everything.world": (
        {
            "floorplan": (1, 1, 1, 1),
            "puck": (3, 0, 0, 3),  # 0.1 m tall: below the laser at 0.33 m and the sonar at 0.195 m
            "silly": (2, 2, 2, 2),
            "create": (4, 0, 0, 4),
            "trickedoutpioneer": (7, 0, 7, 7),  # the other robots: bodies below the laser, at the sonar ...
            "sicklaser": (7, 7, 0, 7),  # ... their SICKs on top at the laser's height
        },
        ("fiducial", "gripper", "blobfinder"),  # the simulated robot's own
    ),
}


@pytest.mark.parametrize("filename", sorted(STAGE_REPORTS))
def test_stage_worlds_report_every_model_and_warn_only_of_what_cannot_be_simulated(
    filename: str, capsys: pytest.CaptureFixture[str]
) -> None:
    if not (STAGE_WORLDS / filename).is_file():
        pytest.skip("../shared/stage/worlds is not present")
    assert main(["world", str(STAGE_WORLDS / filename), "--json"]) == 0
    info = json.loads(capsys.readouterr().out)
    kinds, unsimulated = STAGE_REPORTS[filename]
    for kind, counts in kinds.items():
        entry = info["models"][kind]
        assert (entry["models"], entry["laser"], entry["sonar"], entry["collision"]) == counts, kind
    for entry in info["models"].values():  # what is in no layer has no body, or says why
        in_some = max(entry["laser"], entry["sonar"], entry["collision"])
        assert entry["models"] - in_some <= sum(entry["skipped"].values())
    assert len(info["warnings"]) == len(unsimulated), info["warnings"]
    for part in unsimulated:  # the simulated robot's fiducial finder, gripper and blobfinder
        assert sum(f"'{part}'" in w and "does not simulate" in w for w in info["warnings"]) == 1


def test_the_world_report_says_what_the_sonar_sees(capsys: pytest.CaptureFixture[str]) -> None:
    if not (STAGE_WORLDS / "everything.world").is_file():
        pytest.skip("../shared/stage/worlds is not present")
    assert main(["world", str(STAGE_WORLDS / "everything.world")]) == 0
    text = capsys.readouterr().out
    assert "seen by the laser at 0.33 m, 5.83 % by the sonar at 0.195 m, 5.89 % hit by the body" in text
    assert "  trickedoutpioneer: 7, 0 seen by the laser, 7 by the sonar, 7 hit by the body\n" in text


NUMBER = st.sampled_from(["0", "1", "-1", "0.5", "-0.3", "2.5", "90", "1e3", "1e9", "0.001", "-45"])


@st.composite
def _model_text(draw: st.DrawFn, depth: int = 0) -> str:
    """A model with random geometry: sizes, poses, turns, blocks (even degenerate), flags, children."""
    parts = [draw(st.sampled_from(["model", "position", "ranger", "fiducial", "floorplan", "zorg"])) + "("]
    if draw(st.booleans()):
        parts.append(f"size [ {' '.join(draw(st.lists(NUMBER, min_size=2, max_size=4)))} ]")
    if draw(st.booleans()):
        parts.append(f"pose [ {' '.join(draw(st.lists(NUMBER, min_size=3, max_size=4)))} ]")
    for _ in range(draw(st.integers(0, 2))):
        points = draw(st.lists(st.tuples(NUMBER, NUMBER), min_size=1, max_size=5))
        body = " ".join(f"point[{i}] [ {x} {y} ]" for i, (x, y) in enumerate(points))
        z = f"z [ {draw(NUMBER)} {draw(NUMBER)} ]" if draw(st.booleans()) else ""
        parts.append(f"block( points {len(points)} {body} {z} )")
    for flag_name in ("obstacle_return", "ranger_return", "laser_return", "boundary", "stack_children"):
        if draw(st.integers(0, 3)) == 0:
            parts.append(f"{flag_name} {draw(NUMBER)}")
    if draw(st.integers(0, 4)) == 0:
        parts.append('bitmap "sign.png"')
    if depth < 2:
        parts.extend(draw(st.lists(_model_text(depth + 1), max_size=2)))
    return " ".join(parts) + " )"


@settings(max_examples=150, deadline=None, database=None, suppress_health_check=[HealthCheck.too_slow])
@given(models=st.lists(_model_text(), min_size=1, max_size=4))
def test_random_models_rasterise_or_raise_the_project_error(models: list[str]) -> None:
    with tempfile.TemporaryDirectory() as name:
        path = _room(Path(name), "resolution 0.05\n" + "\n".join(models), "random.world")
        try:
            loaded = load_map(path)
        except WallfollowError as err:
            assert err.where, str(err)
            return
    assert loaded.grid.shape == loaded.body.shape == loaded.sonar.shape
    assert loaded.grid.occupied.any()  # the room's walls at least
    for entry in loaded.models.values():
        assert entry["models"] >= max(entry["laser"], entry["sonar"], entry["collision"])
