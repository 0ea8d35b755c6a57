"""``wallfollow world`` and the CLI's contract: JSON and PNG output; bad input is one line, exit 2."""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from numpy.typing import NDArray
from PIL import Image

from tests.conftest import assert_one_line_error
from wallfollow.app.cli import build_parser, main
from wallfollow.app.cli_args import handler
from wallfollow.app.commands import world as world_command
from wallfollow.version import __version__

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"
WORLD_KEYS = {
    "name",
    "path",
    "size_m",
    "grid_shape",
    "resolution_m",
    "bounds_m",
    "obstacle_fraction",
    "robots",
    "start_poses",
    "collisions",
    "warnings",
    "notes",
    "models",
    "laser_height_m",
    "sonar_height_m",
    "body_z_m",
    "collision_obstacle_fraction",
    "sonar_obstacle_fraction",
}


def _cli(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "wallfollow.app.cli", *args], capture_output=True, text=True, timeout=120
    )


def _floorplan_world(tmp_path: Path, bitmap: str, size: str = "1 1 0.5", name: str = "test.world") -> Path:
    world = tmp_path / name
    world.write_text(
        f'floorplan\n(\n  name "map"\n  bitmap "{bitmap}"\n  size [ {size} ]\n)\n', encoding="utf-8"
    )
    return world


def _png(tmp_path: Path, pixels: NDArray[np.uint8]) -> str:
    Image.fromarray(pixels, mode="L").save(tmp_path / "map.png")
    return "map.png"


def test_world_office_json_in_subprocess() -> None:
    proc = _cli("world", "office", "--json")
    assert proc.returncode == 0, proc.stderr
    info = json.loads(proc.stdout)
    assert WORLD_KEYS <= set(info)
    assert info["name"] == "office"
    assert info["path"].endswith("office.world")
    assert info["size_m"] == pytest.approx([20.0, 14.0])
    assert info["grid_shape"] == [700, 1000]
    assert info["resolution_m"] == pytest.approx(0.02)
    assert info["bounds_m"] == pytest.approx([-10.0, -7.0, 10.0, 7.0])
    assert 0.01 < info["obstacle_fraction"] < 0.5
    assert info["sonar_obstacle_fraction"] == info["obstacle_fraction"]  # a floorplan alone: one layer
    assert info["sonar_height_m"] == pytest.approx(0.2)  # p3dx_sonar 0.03 m under the 0.22 m top
    assert info["start_poses"] > 1000
    assert info["collisions"] is True
    assert all(isinstance(w, str) for w in info["warnings"])
    (robot,) = info["robots"]
    assert robot["model"] == "pioneer3dx"
    assert robot["pose"] == pytest.approx([-5.0, 2.45, 0.0])
    (laser,) = robot["lasers"]
    assert laser["samples"] == 181
    assert laser["fov_deg"] == pytest.approx(180.0)
    assert laser["range_max_m"] == pytest.approx(8.0)
    assert laser["pose"] == pytest.approx([0.0, 0.0, 45.0])


def test_world_text_output(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["world", "small_room"]) == 0
    out = capsys.readouterr().out
    assert "6.00 m x 4.00 m" in out
    assert "start poses" in out
    assert "pioneer3dx" in out


def test_world_png(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "office.png"
    out.write_bytes(b"old")  # a file the user named is overwritten
    assert main(["world", "office", "--png", str(out)]) == 0
    data = out.read_bytes()
    assert data.startswith(PNG_MAGIC)
    with Image.open(out) as img:
        assert img.width > 100 and img.height > 100
    assert sorted(p.name for p in tmp_path.iterdir()) == ["office.png"]  # no temporary left behind
    assert capsys.readouterr().err == ""


def test_png_into_missing_directory_is_an_error(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "no" / "such" / "dir.png"
    rc = main(["world", "small_room", "--png", str(out)])
    assert_one_line_error(rc, capsys.readouterr().err, str(out))


def test_stage4_obstacle_return_turns_collisions_off(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    pixels = np.full((50, 50), 255, dtype=np.uint8)
    pixels[0, :] = pixels[-1, :] = pixels[:, 0] = pixels[:, -1] = 0
    world = tmp_path / "stage4.world"
    world.write_text(
        f'floorplan( bitmap "{_png(tmp_path, pixels)}" size [ 4 4 0.5 ] obstacle_return 0 )\n',
        encoding="utf-8",
    )
    assert main(["world", str(world), "--json", "--stage4-obstacle-return"]) == 0
    info = json.loads(capsys.readouterr().out)
    assert info["collisions"] is False
    assert info["collision_obstacle_fraction"] == 0.0
    assert any("obstacle_return" in n for n in info["notes"])
    assert main(["world", str(world), "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["collisions"] is True  # solid by default


def test_missing_world_in_subprocess(tmp_path: Path) -> None:
    missing = tmp_path / "nope.world"
    proc = _cli("world", str(missing))
    assert_one_line_error(proc.returncode, proc.stderr, str(missing))
    assert proc.stdout == ""


def test_syntax_error_names_file_and_line(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    world = tmp_path / "broken.world"
    world.write_text('floorplan\n(\n  bitmap "map.png"\n  size [ 1 2\n', encoding="utf-8")
    rc = main(["world", str(world)])
    assert_one_line_error(rc, capsys.readouterr().err, f"{world}:4")


def test_missing_bitmap(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    world = _floorplan_world(tmp_path, "missing.png")
    rc = main(["world", str(world)])
    err = capsys.readouterr().err
    assert_one_line_error(rc, err, f"{world}:4")
    assert "missing.png" in err


def test_bitmap_not_an_image(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    (tmp_path / "map.png").write_text("not a picture\n", encoding="utf-8")
    world = _floorplan_world(tmp_path, "map.png")
    rc = main(["world", str(world)])
    err = capsys.readouterr().err
    assert_one_line_error(rc, err, str(world))
    assert "map.png" in err


def test_all_obstacle_map(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    world = _floorplan_world(tmp_path, _png(tmp_path, np.zeros((20, 20), dtype=np.uint8)))
    rc = main(["world", str(world)])
    err = capsys.readouterr().err
    assert_one_line_error(rc, err, str(world))
    assert "no free space" in err


def test_map_without_start_pose(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    pixels = np.full((50, 50), 255, dtype=np.uint8)
    pixels[0, :] = pixels[-1, :] = pixels[:, 0] = pixels[:, -1] = 0
    world = _floorplan_world(tmp_path, _png(tmp_path, pixels))
    rc = main(["world", str(world), "--json"])
    captured = capsys.readouterr()
    assert_one_line_error(rc, captured.err, str(world))
    assert "no start pose" in captured.err
    assert captured.out == ""


def test_help_lists_subcommands() -> None:
    proc = _cli("--help")
    assert proc.returncode == 0
    for name in ("world", "bench"):
        assert f"    {name} " in proc.stdout


def _subparsers() -> dict[str, argparse.ArgumentParser]:
    actions = [a for a in build_parser()._actions if isinstance(a, argparse._SubParsersAction)]
    return dict(actions[0].choices)


def test_every_command_runs_the_run_of_its_own_module() -> None:
    commands = _subparsers()
    names = {"world", "bench", "train", "evaluate", "view", "plot", "reproduce", "sweep", "list", "config"}
    assert set(commands) == names | {"replay-bag", "generate"}
    for name, parser in commands.items():
        module = parser.get_default("command_module")
        assert module == f"wallfollow.app.commands.{name.replace('-', '_')}"
        assert callable(handler(module)) and handler(module).__module__ == module


def test_help_imports_no_command_simulator_or_numba() -> None:
    """``wallfollow --help`` stays fast: the parser is built from the CLI's parser modules alone."""
    code = (
        "import sys\nfrom wallfollow.app.cli import main\nassert main(['--help']) == 0\n"
        "heavy = ('wallfollow.', 'numba', 'matplotlib', 'scipy')\n"
        "print(sorted(m for m in sys.modules if m.startswith(heavy)))"
    )
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    loaded = proc.stdout.strip().splitlines()[-1]
    expected = ["wallfollow.app", "wallfollow.app.cli", "wallfollow.app.cli_args", "wallfollow.app.commands",
                "wallfollow.app.envs", "wallfollow.app.parsers", "wallfollow.app.parsers_experiments",
                "wallfollow.errors", "wallfollow.version"]  # fmt: skip
    assert loaded == repr(expected)


def test_version(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["--version"]) == 0
    assert __version__ in capsys.readouterr().out


@pytest.mark.parametrize("argv", [["frobnicate"], ["world"], ["bench", "--rounds", "0"], ["evaluate", "x"]])
def test_usage_errors_exit_2_in_one_line(argv: list[str], capsys: pytest.CaptureFixture[str]) -> None:
    rc = main(argv)
    err = capsys.readouterr().err
    assert_one_line_error(rc, err, "usage: wallfollow")
    assert err.rstrip().endswith("--help)")


def test_no_command_prints_the_help(capsys: pytest.CaptureFixture[str]) -> None:
    assert main([]) == 2
    assert "usage: wallfollow" in capsys.readouterr().err


def test_keyboard_interrupt_exits_130(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    def interrupted(*args: object, **kwargs: object) -> None:
        raise KeyboardInterrupt

    monkeypatch.setattr(world_command, "load_map", interrupted)
    assert main(["world", "office"]) == 130
    err = capsys.readouterr().err
    assert len(err.splitlines()) == 1
    assert "interrupted" in err
