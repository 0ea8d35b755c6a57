"""The Stage worldfile reader: real Stage worlds, every error naming file and line, and fuzzing."""

from __future__ import annotations

import math
import random
import tempfile
from collections.abc import Iterator
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from wallfollow.errors import WallfollowError
from wallfollow.sim.worldfile import (
    LaserModelSpec,
    WorldSpec,
    load_worldfile,
    parse_worldfile,
    tokenize,
)

STAGE_WORLDS = Path(__file__).resolve().parents[1].parent / "shared" / "stage" / "worlds"
STAGE_FILES = (
    "simple.world",
    "everything.world",
    "autolab.world",
    "pioneer.inc",
    "sick.inc",
    "map.inc",
    "chatterbox.inc",
    "irobot.inc",
    "hokuyo.inc",
)
# Which files each stock world reads, so a damaged .inc is exercised through a world that includes it.
WORLD_READS = {
    "simple.world": ("simple.world", "pioneer.inc", "map.inc", "sick.inc"),
    "everything.world": ("everything.world", "pioneer.inc", "irobot.inc", "map.inc", "sick.inc"),
    "autolab.world": ("autolab.world", "chatterbox.inc", "irobot.inc", "hokuyo.inc", "map.inc"),
}
WORLD_AND_FILE = tuple((world, name) for world, names in WORLD_READS.items() for name in names)

PNG_BYTES = b"\x89PNG\r\n\x1a\n"  # existence is all the reader checks


def _stage_worlds() -> Path:
    if not (STAGE_WORLDS / "simple.world").is_file():
        pytest.skip(f"Stage worlds not found at {STAGE_WORLDS}")
    return STAGE_WORLDS


def _write(directory: Path, name: str, text: str) -> Path:
    path = directory / name
    path.write_text(text, encoding="utf-8")
    return path


def _error(path: Path) -> WallfollowError:
    with pytest.raises(WallfollowError) as info:
        load_worldfile(path)
    return info.value


# ---------------------------------------------------------------------------------------------------------
# The stock Stage worlds


def test_simple_world() -> None:
    world = load_worldfile(_stage_worlds() / "simple.world")
    assert world.resolution_m == pytest.approx(0.02)
    assert world.path == STAGE_WORLDS / "simple.world"
    (floorplan,) = world.floorplans
    assert floorplan.bitmap == STAGE_WORLDS / "bitmaps" / "cave.png"
    assert floorplan.bitmap.is_absolute()
    assert floorplan.size_m == pytest.approx((16.0, 16.0))
    assert floorplan.pose == pytest.approx((0.0, 0.0, 0.0))
    assert floorplan.boundary is True  # map.inc's floorplan define
    assert floorplan.obstacle_return is False  # map.inc's Stage 4 default, kept as written
    assert floorplan.where == f"{STAGE_WORLDS / 'simple.world'}:33"

    assert [r.name for r in world.robots] == ["r0", "r1"]
    assert [r.model for r in world.robots] == ["pioneer2dx", "pioneer2dx"]
    assert [r.type_name for r in world.robots] == ["pioneer2dx", "pioneer2dx"]
    assert world.robots[0].pose == pytest.approx((-6.946, -6.947, 45.0))
    assert world.robots[1].pose == pytest.approx((-3.946, -6.947, 45.0))
    for robot in world.robots:
        (laser,) = robot.lasers  # the 16 sonars of p2dx_sonar are not lasers
        assert laser == LaserModelSpec("sicklaser", laser.pose, 0.0, 8.0, 180.0, 180, laser.height_m)
        assert laser.pose == pytest.approx((0.0, 0.0, 0.0))
        # The sensor's rays: on the 0.22 m body, 0.1 m up the sick sensor's pose, half its 0.02 m size.
        assert laser.height_m == pytest.approx(0.33)
        assert robot.body_z_m == pytest.approx((0.0, 0.22))
        # p2dx_sonar( pose [0 0 -0.03 0] ) on the 0.22 m body, half p2dxsonar's 0.01 m up: 0.195 m.
        assert robot.sonar_height_m == pytest.approx(0.195)
    assert world.laser_height_m == pytest.approx(0.33)
    assert world.sonar_height_m == pytest.approx(0.195)
    assert world.warnings == ()  # the Pioneer's velocity bounds are wallfollow's; nothing is lost
    assert any("obstacle_return 0" in n and "'cave'" in n for n in world.notes)
    assert all(n.startswith("simple.world: ") for n in world.notes)
    # The floorplan, as a model; r1 (a robot beside the one wallfollow simulates) with its parts.
    model, *robot_parts = world.models
    assert (model.kind, model.floorplan, model.obstacle_return, model.ranger_visible) == (
        "floorplan",
        True,
        False,
        True,
    )
    assert model.bitmap is not None and model.bitmap.z_m == pytest.approx((0.0, 0.8))
    assert [m.kind for m in robot_parts] == ["pioneer2dx", "p2dx_sonar", "sicklaser"]
    body, sonar, laser_box = robot_parts
    (block,) = body.blocks
    assert block.z_m == pytest.approx((0.0, 0.22))
    xs = [x for x, _ in block.points_m]
    assert (min(xs), max(xs)) == pytest.approx(
        (-3.946 - 0.22 - 0.04 * 0.7071, -3.946 + 0.22 - 0.04 * 0.7071), abs=0.05
    )
    assert sonar.no_body and not sonar.blocks
    assert laser_box.blocks[0].z_m == pytest.approx((0.22, 0.41))  # the SICK's box on the robot's top


def test_everything_world() -> None:
    world = load_worldfile(_stage_worlds() / "everything.world")
    (floorplan,) = world.floorplans
    assert floorplan.bitmap == STAGE_WORLDS / "bitmaps" / "hospital_section.png"
    assert floorplan.size_m == pytest.approx((40.0, 18.0))
    assert floorplan.pose == pytest.approx((0.0, 0.0, 0.0))
    assert floorplan.obstacle_return is False

    assert len(world.robots) == 8
    assert {r.type_name for r in world.robots} == {"trickedoutpioneer"}
    assert {r.model for r in world.robots} == {"pioneer2dx"}
    assert world.robots[0].name == "robot1"
    assert world.robots[0].pose == pytest.approx((-10.071, 3.186, -2.333))
    for robot in world.robots:
        (laser,) = robot.lasers  # the bare `ranger( alwayson 1 )` and the sonars are not lasers
        assert laser.model == "sicklaser"
        assert laser.pose == pytest.approx((0.030, 0.0, 0.0))
        assert (laser.range_max_m, laser.fov_deg, laser.samples) == (8.0, 180.0, 180)

    warnings = world.warnings
    assert len(warnings) == len(set(warnings))
    # Only the simulated robot's own sensors and gripper cannot be simulated; the pucks, the silly bitmaps,
    # the Creates and the seven other robots are models with bodies.
    for type_name in ("fiducial", "gripper", "blobfinder"):
        matching = [w for w in warnings if f"'{type_name}'" in w]
        assert len(matching) == 1, (type_name, warnings)
        assert "(1 instance" in matching[0]
    assert len(warnings) == 3, warnings
    assert sum("obstacle_return 0" in n and "'hospital'" in n for n in world.notes) == 1
    kinds = [m.kind for m in world.models]
    assert {k: kinds.count(k) for k in set(kinds)} == {
        "floorplan": 1,
        "puck": 3,
        "silly": 2,
        "create": 4,
        "bumper": 4,  # each Create's bumper array: a sensor without a body
        "trickedoutpioneer": 7,
        "p2dx_sonar": 7,
        "ranger": 7,
        "sicklaser": 7,
        "fiducial": 7,
        "camera": 1,  # on redrobot_w_camera, the second robot
    }


def test_autolab_world_has_no_pioneers() -> None:
    world = load_worldfile(_stage_worlds() / "autolab.world")
    (floorplan,) = world.floorplans
    assert floorplan.bitmap.name == "autolab.png"
    assert floorplan.size_m == pytest.approx((20.0, 20.0))
    assert floorplan.boundary is True
    assert world.robots == ()  # the Chatterboxes are Creates: static obstacles, not simulated robots
    assert world.warnings == ()
    kinds = [m.kind for m in world.models]
    assert (kinds.count("cb"), kinds.count("charger")) == (30, 15)
    assert world.laser_height_m == pytest.approx(0.23)  # no robot: the built-in worlds' laser
    assert world.sonar_height_m == pytest.approx(0.2)  # and p3dx_sonar on the built-in Pioneer's body


SONAR_RINGS = {
    # pioneer.inc's p3dxsonar: `size [0.01 0.04]` keeps the sensor's 0.02 m height: 0.22 - 0.03 + 0.01 m.
    "p3dx": ("sensor( pose [ 0.069 0.136 0 90 ] size [ 0.01 0.04 ] view [ 0.1 5.0 30 ] )", 0.2),
    "p2dx": ("sensor( pose [ 0.075 0.130 0 90 ] size [ 0.01 0.05 0.01 ] samples 1 )", 0.195),
    "raised": ("sensor( pose [ 0 0 0.05 0 ] size [ 0.01 0.05 0.02 ] samples 1 )", 0.25),
}


@pytest.mark.parametrize("ring", sorted(SONAR_RINGS))
def test_the_sonar_height_is_its_rangers_rays_as_stage_places_them(ring: str, tmp_path: Path) -> None:
    sensor, height_m = SONAR_RINGS[ring]
    path = tmp_path / "sonar.world"
    path.write_text(
        "define pioneer3dx position ( size [ 0.511 0.4 0.22 ] )\n"
        f"pioneer3dx( ranger( pose [ 0 0 -0.03 0 ] {sensor} ) )\n",
        encoding="utf-8",
    )
    world = load_worldfile(path)
    assert world.robots[0].lasers == ()  # one sample: a sonar, not a laser
    assert world.sonar_height_m == pytest.approx(height_m)


def test_a_robot_without_a_sonar_ranger_gets_pioneer_inc_s_mount_on_its_body(tmp_path: Path) -> None:
    path = tmp_path / "tall.world"
    path.write_text(
        "define pioneer3dx position ( size [ 0.511 0.4 0.3 ] )\npioneer3dx( )\n", encoding="utf-8"
    )
    assert load_worldfile(path).sonar_height_m == pytest.approx(0.3 - 0.03 + 0.01)


def test_tokens_keep_their_lines() -> None:
    text = 'a 1 # comment ( "\n\n  b [ -2.5e1 +.5 ] "s t" point[3] (\n)'
    tokens = tokenize(text, "x.world")
    assert [(t.kind, t.text, t.line) for t in tokens] == [
        ("word", "a", 1),
        ("number", "1", 1),
        ("word", "b", 3),
        ("[", "[", 3),
        ("number", "-2.5e1", 3),
        ("number", "+.5", 3),
        ("]", "]", 3),
        ("string", "s t", 3),
        ("word", "point[3]", 3),
        ("(", "(", 3),
        (")", ")", 4),
    ]
    assert tokens[4].value == -25.0
    assert tokens[0].where == "x.world:1"


# ---------------------------------------------------------------------------------------------------------
# Errors name the file and line


@pytest.mark.parametrize(
    ("text", "line", "words"),
    [
        ('resolution 0.02\nfloorplan\n(\n  name "x"\n', 3, "never closed"),
        ("model ( pose [ 0 0 0 0 )\n", 1, "inside [ ]"),
        ("model ( )\n)\n", 2, "unexpected"),
        ('model\n(\n  name "unterminated\n)\n', 3, "unterminated string"),
        ("define foo ( pose [0 0 0 0] )\n", 1, "parent type"),
        ("define\n", 1, "parent type"),
        ("define a b c\n", 1, "( body )"),
        ("model ( define a model ( ) )\n", 1, "top level"),
        ("\n\nresolution\n", 3, "needs a value"),
        ("model ( name )\n", 1, "needs a value"),
        ("resolution 0.02 0.03\n", 1, "expected a property"),
        ("model ( size [ 1 [ 2 ] ] )\n", 1, "inside [ ]"),
        ("a 1.2.3\n", 1, "malformed number"),
        ("a 12abc\n", 1, "malformed number"),
        ("a 1e999\n", 1, "out of range"),
        ("a { 1 }\n", 1, "unexpected character"),
        ("\n\ninclude pioneer.inc\n", 3, "quoted file name"),
        ("include\n", 1, "quoted file name"),
        ('unit_length "furlong"\n', 1, "unit_length"),
        ('resolution "fine"\n', 1, "resolution"),
        ("resolution -1\n", 1, "positive"),
        ("pioneer2dx(\n pose [ 1 2 ]\n)\n", 2, "pose"),
        ('pioneer2dx( pose [ 1 "x" 0 0 ] )\n', 1, "pose"),
        ('unit_angle "radians"\npioneer2dx( pose [ 0 0 0 1e307 ] )\n', 2, "out of range"),
        ("pioneer2dx( pose [ 1e300 0 0 0 ] )\n", 1, "out of range"),
        ("pioneer2dx( name 3 )\n", 1, "quoted string"),
        ("pioneer2dx( ranger( sensor( samples 2.5 ) ) )\n", 1, "whole number"),
        ("pioneer2dx(\n ranger( sensor( samples 10 range [ 5 1 ] ) )\n)\n", 2, "0 <= min < max"),
        ("pioneer2dx( laser( fov 400 ) )\n", 1, "fov"),
        ('floorplan( bitmap "cave.png" )\n', 1, "no size"),
        ('floorplan( bitmap "cave.png" size [ 0 1 ] )\n', 1, "positive"),
        ('floorplan( bitmap "cave.png" size "big" )\n', 1, "size"),
    ],
)
def test_errors_name_file_and_line(tmp_path: Path, text: str, line: int, words: str) -> None:
    (tmp_path / "cave.png").write_bytes(PNG_BYTES)
    world = _write(tmp_path, "bad.world", text)
    err = _error(world)
    assert err.where == f"{world}:{line}", str(err)
    assert words in err.message


def test_missing_include_names_the_including_file(tmp_path: Path) -> None:
    _write(tmp_path, "main.world", 'include "mid.inc"\n')
    mid = _write(tmp_path, "mid.inc", '# comment\n\ninclude "nowhere.inc"\n')
    err = _error(tmp_path / "main.world")
    assert err.where == f"{mid}:3"
    assert "nowhere.inc" in err.message


def test_include_cycle(tmp_path: Path) -> None:
    _write(tmp_path, "a.world", 'include "b.inc"\n')
    b = _write(tmp_path, "b.inc", 'resolution 0.02\ninclude "a.world"\n')
    err = _error(tmp_path / "a.world")
    assert err.where == f"{b}:2"
    assert "cycle" in err.message
    self_include = _write(tmp_path, "self.world", 'include "self.world"\n')
    assert _error(self_include).where == f"{self_include}:1"


def test_includes_are_textual_and_relative_to_the_including_file(tmp_path: Path) -> None:
    (tmp_path / "sub").mkdir()
    _write(tmp_path / "sub", "robot.inc", 'define bot pioneer2dx ( include "laser.inc" )\n')
    _write(tmp_path / "sub", "laser.inc", "sicklaser( pose [ 0.1 0 0 0 ] )\n")  # inside a body
    world = _write(tmp_path, "w.world", 'include "sub/robot.inc"\nbot( name "a" )\n')
    (robot,) = load_worldfile(world).robots
    assert robot.type_name == "bot"
    assert [laser.pose[0] for laser in robot.lasers] == pytest.approx([0.1])


def test_unreadable_world_files(tmp_path: Path) -> None:
    missing = tmp_path / "missing.world"
    err = _error(missing)
    assert err.where == str(missing)
    assert "not found" in err.message
    assert _error(tmp_path).where == str(tmp_path)  # a directory
    binary = tmp_path / "binary.world"
    binary.write_bytes(b"# caf\xe9 in a comment is fine\nresolution 0.05\n\x00\xff\xfe\n")
    assert _error(binary).where == f"{binary}:3"
    latin1 = tmp_path / "latin1.world"
    latin1.write_bytes(b"# Authors: J\xf6rg\nresolution 0.05\n")
    assert load_worldfile(latin1).resolution_m == pytest.approx(0.05)


def test_missing_bitmap_names_the_bitmap_line(tmp_path: Path) -> None:
    world = _write(tmp_path, "w.world", 'floorplan\n(\n  size [ 10 10 1 ]\n  bitmap "nope.png"\n)\n')
    err = _error(world)
    assert err.where == f"{world}:4"
    assert "nope.png" in err.message


def test_bitmap_is_relative_to_the_file_that_names_it(tmp_path: Path) -> None:
    (tmp_path / "maps" / "img").mkdir(parents=True)
    (tmp_path / "maps" / "img" / "m.png").write_bytes(PNG_BYTES)
    _write(tmp_path / "maps", "room.inc", 'floorplan( size [ 4 3 ] bitmap "img/m.png" pose [ 1 2 0 90 ] )\n')
    world = load_worldfile(_write(tmp_path, "w.world", 'include "maps/room.inc"\n'))
    (floorplan,) = world.floorplans
    assert floorplan.bitmap == tmp_path / "maps" / "img" / "m.png"
    assert floorplan.size_m == (4.0, 3.0)
    assert floorplan.pose == (1.0, 2.0, 90.0)
    assert floorplan.boundary is False  # a bare floorplan, without map.inc's define
    assert floorplan.obstacle_return is True
    assert not any("obstacle_return" in w for w in world.warnings)


# ---------------------------------------------------------------------------------------------------------
# Semantics


def test_units_convert_to_metres_and_degrees(tmp_path: Path) -> None:
    (tmp_path / "m.png").write_bytes(PNG_BYTES)
    text = """
    resolution 2
    floorplan( bitmap "m.png" size [ 1600 800 50 ] pose [ 100 -50 0 1.5707963267948966 ] )
    pioneer2dx
    (
      pose [ 250 0 0 3.141592653589793 ]
      ranger( pose [ 10 0 0 0 ] sensor( range [ 2 400 ] fov 3.141592653589793 samples 90 ) )
    )
    unit_length "cm"    # units apply to the whole file, wherever they are written
    unit_angle "radians"
    """
    world = load_worldfile(_write(tmp_path, "u.world", text))
    assert world.resolution_m == pytest.approx(0.02)
    (floorplan,) = world.floorplans
    assert floorplan.size_m == pytest.approx((16.0, 8.0))
    assert floorplan.pose == pytest.approx((1.0, -0.5, 90.0))
    (robot,) = world.robots
    assert robot.pose == pytest.approx((2.5, 0.0, 180.0))
    (laser,) = robot.lasers
    assert laser.pose == pytest.approx((0.1, 0.0, 0.0))
    assert (laser.range_min_m, laser.range_max_m) == pytest.approx((0.02, 4.0))
    assert laser.fov_deg == pytest.approx(180.0)
    mm = load_worldfile(
        _write(tmp_path, "mm.world", 'unit_length "mm"\npioneer3dx( pose [ 1500 0 0 -90 ] )\n')
    )
    assert mm.robots[0].pose == pytest.approx((1.5, 0.0, -90.0))
    assert mm.robots[0].model == "pioneer3dx"


def test_stage2_poses_and_stage3_lasers(tmp_path: Path) -> None:
    text = """
    define sick_laser laser ( range_min 0.1 range_max 12 fov 270 samples 541 )
    map( bitmap "m.png" size [ 30 20 ] pose [ 1 2 45 ] )
    pioneer2dx( name "old" pose [ 1.5 -2.0 30 ] sick_laser( pose [ 0.1 0.2 45 ] ) )
    pioneer2dx( name "defaults" laser( ) )
    """
    (tmp_path / "m.png").write_bytes(PNG_BYTES)
    world = load_worldfile(_write(tmp_path, "s2.world", text))
    (stage2_map,) = world.floorplans
    assert (stage2_map.size_m, stage2_map.pose) == ((30.0, 20.0), (1.0, 2.0, 45.0))
    old, defaults = world.robots
    assert old.pose == (1.5, -2.0, 30.0)
    # Stage 3 lasers: a 0.2 m tall laser model on the 0.22 m Pioneer, its rays half way up.
    assert old.lasers == (LaserModelSpec("sick_laser", (0.1, 0.2, 45.0), 0.1, 12.0, 270.0, 541, 0.32),)
    assert defaults.lasers == (LaserModelSpec("laser", (0.0, 0.0, 0.0), 0.0, 8.0, 180.0, 180, 0.32),)


def test_laser_mount_composes_ranger_and_sensor_poses(tmp_path: Path) -> None:
    text = """
    define myranger ranger ( sensor( pose [ 0.1 0 0 10 ] range [ 0.05 4 ] fov 90 samples 91 ) )
    pioneer2dx
    (
      model( pose [ 0.2 0 0 0 ] myranger( pose [ 0.1 0 0 90 ] ) )   # a laser on a platform
      ranger( sensor( view [ 0.1 5 30 ] samples 1 ) sensor( samples 1 ) )   # sonars: skipped
      ranger( sensor( view [ 0.3 6 120 ] samples 20 ) )   # Stage 4 view [min max fov]
    )
    """
    world = load_worldfile(_write(tmp_path, "m.world", text))
    (robot,) = world.robots
    platform, viewed = robot.lasers
    assert platform.model == "myranger"
    assert platform.pose == pytest.approx((0.3, 0.1, 100.0))
    assert (platform.range_min_m, platform.range_max_m, platform.fov_deg, platform.samples) == (
        0.05,
        4.0,
        90.0,
        91,
    )
    assert (viewed.range_min_m, viewed.range_max_m, viewed.fov_deg, viewed.samples) == (0.3, 6.0, 120.0, 20)
    assert world.warnings == ()


def test_inheritance_overrides_and_snapshots(tmp_path: Path) -> None:
    text = """
    define base pioneer2dx ( name "base" pose [ 1 1 0 0 ] sicklaser( ) )
    define child base ( name "child" )
    define base position ( )       # redefining base later does not change child
    child( pose [ 2 3 0 -90 ] )
    child( name "inst" sicklaser( pose [ 0 0.1 0 180 ] ) )
    base( name "not a pioneer" )
    """
    world = load_worldfile(_write(tmp_path, "i.world", text))
    first, second = world.robots
    assert (first.name, first.type_name, first.model, first.pose) == (
        "child",
        "child",
        "pioneer2dx",
        (2, 3, -90),
    )
    # without sick.inc, `sicklaser` is an undefined type: read as a Stage 3 laser with Stage's defaults
    assert first.lasers == (LaserModelSpec("sicklaser", (0.0, 0.0, 0.0), 0.0, 8.0, 180.0, 180, 0.32),)
    assert second.name == "inst" and second.pose == (1.0, 1.0, 0.0)
    assert [laser.pose for laser in second.lasers] == [(0.0, 0.0, 0.0), (0.0, 0.1, 180.0)]
    # The second robot stands where it is, a static obstacle; `base` is now a bare position model, a robot
    # wallfollow does not simulate: a static obstacle too. The second robot's `sicklaser`s, defined nowhere
    # (Stage itself refuses them), have no geometry.
    assert [(m.kind, m.name, len(m.blocks)) for m in world.models] == [
        ("child", "inst", 1),
        ("base", "not a pioneer", 1),
    ]
    (warning,) = world.warnings
    assert "'sicklaser' (2 instances; not defined before use and not a Stage built-in)" in warning


def test_stock_defines_through_inheritance(tmp_path: Path) -> None:
    worlds = _stage_worlds()
    text = f"""
    include "{worlds / "pioneer.inc"}"
    include "{worlds / "sick.inc"}"
    include "{worlds / "hokuyo.inc"}"
    define mybot pioneer3dx ( hokuyolaser( pose [ 0.1 0 0 0 ] ) )
    mybot( name "h" fancysicklaser( pose [ 0 0 0 180 ] ) )
    """
    (robot,) = load_worldfile(_write(tmp_path, "h.world", text)).robots
    assert robot.model == "pioneer3dx"  # its p3dx_sonar uses `view` with no samples: a sonar
    hokuyo, sick = robot.lasers
    assert (hokuyo.model, hokuyo.pose, hokuyo.range_max_m, hokuyo.fov_deg, hokuyo.samples) == (
        "hokuyolaser",
        (0.1, 0.0, 0.0),
        5.0,
        270.0,
        270,
    )
    assert (sick.model, sick.pose, sick.samples) == ("fancysicklaser", (0.0, 0.0, 180.0), 180)


def test_skipped_things_warn_once_each(tmp_path: Path) -> None:
    text = """
    window( size [ 100 100 ] )
    block( points 1 point[0] [ 0 0 ] )
    floorplan( name "empty" size [ 1 1 ] )
    zorg( ) zorg( )
    define slow pioneer2dx ( velocity_bounds [ -0.1 0.1 0 0 0 0 -10 10 ] drive "omni" )
    slow( fiducial( ) ) slow( fiducial( ) )
    interval_sim 50
    """
    world = load_worldfile(_write(tmp_path, "k.world", text))
    assert world.floorplans == ()  # a floorplan without a bitmap is a model: a box of its size
    assert [(m.kind, m.name) for m in world.models] == [
        ("floorplan", "empty"),
        ("slow", ""),
        ("fiducial", ""),
    ]
    assert len(world.robots) == 2
    warnings = world.warnings
    assert len(warnings) == len(set(warnings)) == 4, warnings
    assert all(w.startswith("k.world: ") for w in warnings)
    # The second `slow` is a static obstacle: its fiducial finder is a sensor without a body, not a warning.
    expected = ["'zorg' (2 instances; not defined", "'velocity_bounds'", "'omni'", "'fiducial' (1"]
    for fragment in expected:
        assert sum(fragment in w for w in warnings) == 1, (fragment, warnings)
    assert [n.split(": ")[1] for n in world.notes] == ["interval_sim"]  # simulated its own way


def test_parse_worldfile_keeps_syntax(tmp_path: Path) -> None:
    path = _write(
        tmp_path, "p.world", 'quit_time 3600\ncolors [ "red" 1 ]\ndefine a model ( b 1 )\na( c [ ] )\n'
    )
    parsed = parse_worldfile(path)
    assert parsed.properties["quit_time"].values == (3600.0,)
    assert parsed.properties["colors"].values == ("red", 1.0)
    assert parsed.properties["colors"].where == f"{path}:2"
    (model,) = parsed.models
    assert model.type_name == "a" and model.typedef is not None
    assert model.typedef.chain == ("a", "model")
    assert model.typedef.properties["b"].values == (1.0,)
    assert model.properties["c"].values == () and model.properties["c"].is_tuple


def test_pathological_nesting_is_an_error(tmp_path: Path) -> None:
    deep = _write(tmp_path, "deep.world", "model(" * 5000 + ")" * 5000)
    assert "nested" in _error(deep).message
    bomb = ["define t0 model ( )"] + [f"define t{i} model ( t{i - 1}() t{i - 1}() )" for i in range(1, 40)]
    assert "more than" in _error(_write(tmp_path, "bomb.world", "\n".join([*bomb, "t39()"]))).message
    chain = [f"define c{i} c{i - 1} ( )" for i in range(1, 3000)]
    assert (
        "chain" in _error(_write(tmp_path, "chain.world", "define c0 model ( )\n" + "\n".join(chain))).message
    )


# ---------------------------------------------------------------------------------------------------------
# Fuzzing: nothing but WallfollowError may escape


def _check_loads(path: Path) -> None:
    """Load `path`; either a sane WorldSpec or a WallfollowError that says where."""
    try:
        world = load_worldfile(path)
    except WallfollowError as err:
        assert err.where, str(err)
        return
    assert isinstance(world, WorldSpec)
    assert world.resolution_m > 0
    for robot in world.robots:
        assert all(math.isfinite(v) for v in robot.pose)
        for laser in robot.lasers:
            assert all(math.isfinite(v) for v in laser.pose)
            assert 0 <= laser.range_min_m < laser.range_max_m and 0 < laser.fov_deg <= 360
            assert laser.samples >= 1
    for floorplan in world.floorplans:
        assert floorplan.bitmap.is_file() and min(floorplan.size_m) > 0
        assert all(math.isfinite(v) for v in (*floorplan.pose, *floorplan.size_m))


# Fragments of worldfile text, valid and not: brackets, keywords, Stage types, properties, odd numbers.
FUZZ_TOKENS = (
    *'( ) [ ] ( ) [ ] \n \n #c\n " é \x00 \t'.split(" "),
    *'define include "b.inc" "a.world" "missing.inc" "" point[0] mybot foo'.split(),
    *"pioneer2dx pioneer3dx floorplan map sicklaser laser ranger sensor model position block window".split(),
    *'fiducial pose size bitmap "m.png" name "r0" samples range range_max range_min fov view'.split(),
    *'resolution boundary obstacle_return drive "omni" velocity_bounds unit_length "cm" "m"'.split(),
    *'unit_angle "radians" "degrees" 0 1 -1 2 2.5 +.5 -0.03 1e3 1e999 360 180 1000000 - 1.2.3 .e'.split(),
)
token_soup = st.lists(st.sampled_from(FUZZ_TOKENS), max_size=60).map(" ".join)

# Grammatical worlds: the right structure with random types, names, value types and tuple lengths.
TYPE_NAMES = (
    *"pioneer2dx pioneer3dx floorplan sicklaser laser ranger sensor model position fiducial".split(),
    *"block window t1 t2 zorg".split(),
)
PROP_NAMES = (
    *"pose size bitmap name samples range range_max range_min fov view resolution boundary".split(),
    *"obstacle_return drive unit_length unit_angle odom_error".split(),
)
NUMBERS = tuple("0 1 -1 3 0.5 -2.5 90 180 400 1e5".split())
VALUES = (*NUMBERS, *'"m.png" "cm" "radians" "x"'.split())


TOP_TYPES = ("pioneer2dx", "pioneer3dx", "floorplan", "t1", "t2")
COMMON_PROPS = ("pose", "pose", "size", "bitmap", "samples", "range", "fov")


def _random_world(seed: int, include: str) -> str:
    """A grammatical world (plain `random`, far cheaper than nested hypothesis strategies)."""
    rng = random.Random(seed)

    def value() -> str:
        r = rng.random()
        if r < 0.3:
            return rng.choice(VALUES)
        pool = NUMBERS if r < 0.85 else VALUES
        return "[ " + " ".join(rng.choice(pool) for _ in range(rng.choice((0, 1, 2, 3, 3, 4, 4, 5)))) + " ]"

    def prop() -> str:
        common = rng.random() < 0.5  # bias towards what the reader interprets, so values get checked
        return f"{rng.choice(COMMON_PROPS if common else PROP_NAMES)} {value()}"

    def model(depth: int) -> str:
        items = [
            model(depth + 1) if depth < 4 and rng.random() < 0.3 else prop() for _ in range(rng.randrange(6))
        ]
        top = depth == 1 and rng.random() < 0.6
        return f"{rng.choice(TOP_TYPES if top else TYPE_NAMES)}( {' '.join(items)} )"

    statements = []
    for _ in range(rng.randrange(9)):
        kind = rng.choice((0, 1, 1, 1, 2, 2, 3, 4))
        if kind == 0:
            statements.append(prop())
        elif kind == 1:
            statements.append(model(1))
        elif kind == 2:
            name, parent = rng.choice(("t1", "t2", "sicklaser", "floorplan")), rng.choice(TYPE_NAMES)
            statements.append(f"define {name} {parent} ( {model(2)} )")
        elif kind == 3 and (include != "a.world" or rng.random() < 0.2):
            statements.append(f'include "{include}"')
        else:
            statements.append(rng.choice(FUZZ_TOKENS))
    return "\n".join(statements)


grammatical_main = st.integers(0, 2**32).map(lambda seed: _random_world(seed, "b.inc"))
grammatical_inc = st.integers(0, 2**32).map(lambda seed: _random_world(seed, "a.world"))  # rarely: a cycle


@settings(max_examples=2200, deadline=None, database=None, suppress_health_check=[HealthCheck.too_slow])
@given(main=token_soup | grammatical_main, inc=token_soup | grammatical_inc)
def test_fuzz_token_soup(main: str, inc: str) -> None:
    with tempfile.TemporaryDirectory() as name:
        directory = Path(name)
        (directory / "m.png").write_bytes(PNG_BYTES)
        _write(directory, "b.inc", inc)
        _check_loads(_write(directory, "a.world", main))


@settings(max_examples=1000, deadline=None, database=None, suppress_health_check=[HealthCheck.too_slow])
@given(data=st.binary(max_size=400) | st.binary(max_size=20).map(lambda b: b"pioneer2dx( pose [" + b))
def test_fuzz_random_bytes(data: bytes) -> None:
    with tempfile.TemporaryDirectory() as name:
        path = Path(name) / "r.world"
        path.write_bytes(data)
        _check_loads(path)


@pytest.fixture(scope="module")
def stage_mirror(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Path]:
    """A scratch copy of the stock worlds (bitmaps linked) whose files the fuzzer may damage."""
    source = _stage_worlds()
    mirror = tmp_path_factory.mktemp("stage")
    for name in STAGE_FILES:
        (mirror / name).write_bytes((source / name).read_bytes())
    (mirror / "bitmaps").symlink_to(source / "bitmaps", target_is_directory=True)
    yield mirror


def _damaged(mirror: Path, target: str, text: str, world: str) -> None:
    original = (STAGE_WORLDS / target).read_bytes()
    try:
        _write(mirror, target, text)
        _check_loads(mirror / world)
    finally:
        (mirror / target).write_bytes(original)


@settings(max_examples=1200, deadline=None, database=None, suppress_health_check=[HealthCheck.too_slow])
@given(pair=st.sampled_from(WORLD_AND_FILE), cut=st.floats(0.0, 1.0))
def test_fuzz_truncated_stage_files(stage_mirror: Path, pair: tuple[str, str], cut: float) -> None:
    world, target = pair
    text = (STAGE_WORLDS / target).read_text(encoding="utf-8")
    _damaged(stage_mirror, target, text[: int(cut * len(text))], world)


@settings(max_examples=700, deadline=None, database=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    pair=st.sampled_from(WORLD_AND_FILE),
    start=st.floats(0.0, 1.0),
    length=st.integers(0, 40),
    insert=st.lists(st.sampled_from(FUZZ_TOKENS), max_size=3).map(" ".join),
)
def test_fuzz_spliced_stage_files(
    stage_mirror: Path, pair: tuple[str, str], start: float, length: int, insert: str
) -> None:
    world, target = pair
    text = (STAGE_WORLDS / target).read_text(encoding="utf-8")
    i = int(start * len(text))
    _damaged(stage_mirror, target, text[:i] + insert + text[i + length :], world)


def test_fuzz_mirror_is_intact(stage_mirror: Path) -> None:
    """The fuzzers restore every file they damage: the mirror still loads like the original."""
    for world in WORLD_READS:
        mirrored, original = load_worldfile(stage_mirror / world), load_worldfile(STAGE_WORLDS / world)
        assert mirrored.robots == original.robots
        assert [f.size_m for f in mirrored.floorplans] == [f.size_m for f in original.floorplans]
