"""Limits checked before allocating: map cells, bitmap pixels, ``.npz`` array shapes (from the headers), the
seeds of one spec, learners in lockstep; each a one-line error with the number and what to do, failing in
well under 5 s and 1 GB instead of allocating. ``--resolution`` (and ``resolution_m`` in a config) loads a
large floor at a coarser cell size."""

from __future__ import annotations

import json
import subprocess
import sys
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from tests.bad_inputs import npz_declaring, png_declaring, world_file
from tests.conftest import assert_one_line_error
from wallfollow.app.cli import main
from wallfollow.config import parse_seeds
from wallfollow.config_io import apply_overrides, load_config, to_toml
from wallfollow.errors import WallfollowError
from wallfollow.run import runs
from wallfollow.run.rundir import MAX_NPZ_ARRAY_BYTES, load_q, save_npz
from wallfollow.run.train import MAX_LOCKSTEP_LEARNERS, check_lockstep
from wallfollow.sim.grid import MAX_BITMAP_PIXELS, MAX_MAP_CELLS
from wallfollow.sim.maps import load_map
from wallfollow.task.task import WallFollowTasks

MEMORY_LIMIT_BYTES = 2**30
TIME_LIMIT_S = 5.0
# Runs the CLI in a fresh interpreter and reports how long main() took and the process's peak memory.
PROBE = """
import json, resource, sys, time
from wallfollow.app.cli import main
t0 = time.perf_counter()
rc = main(sys.argv[1:])
print(json.dumps({"rc": rc, "s": time.perf_counter() - t0,
                  "rss": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024}))
"""


def _tiny_run(folder: Path) -> Path:
    out = folder / "run"
    runs.train_new(apply_overrides(load_config("paper"), ["stages.0.episodes=2", "stages.1.episodes=0"]), out)
    return out


def _setup_huge_size(tmp: Path) -> list[str]:
    return ["world", str(world_file(tmp, size="1e9 1e9 1"))]


def _setup_absurd_size(tmp: Path) -> list[str]:
    return ["world", str(world_file(tmp, size="1e20 1e20 1"))]


def _setup_tiny_resolution(tmp: Path) -> list[str]:
    return ["world", str(world_file(tmp, resolution="1e-9"))]


def _setup_tiny_resolution_flag(tmp: Path) -> list[str]:
    return ["world", str(world_file(tmp)), "--resolution", "1e-9", "--json"]


def _setup_bitmap_bomb(tmp: Path) -> list[str]:
    png_declaring(tmp / "bomb.png", 20000, 20000)
    return ["world", str(world_file(tmp, bitmap="bomb.png"))]


def _setup_bitmap_over_pillow_warning(tmp: Path) -> list[str]:
    png_declaring(tmp / "big.png", 10000, 10000)  # between Pillow's warning and its error
    return ["world", str(world_file(tmp, bitmap="big.png"))]


def _setup_q_bomb(tmp: Path) -> list[str]:
    return ["evaluate", str(npz_declaring(tmp / "q.npz", (10**6, 10**6))), "--world", "small_room"]


def _setup_checkpoint_bomb(tmp: Path) -> list[str]:
    out = _tiny_run(tmp)
    (out / "q").joinpath("00001.npz").unlink(missing_ok=True)
    npz_declaring(out / "checkpoint.npz", (2**40,), name="episodes_csv")
    return ["train", "--resume", str(out)]


BOMBS: dict[str, tuple[Callable[[Path], list[str]], str]] = {
    "floorplan size 1e9 m": (_setup_huge_size, "cells"),
    "floorplan size 1e20 m": (_setup_absurd_size, "size must be between 0 and the limit of 1e+12 m"),
    "world resolution 1e-9 m": (_setup_tiny_resolution, "cells"),
    "--resolution 1e-9": (_setup_tiny_resolution_flag, "cells"),
    "20000 x 20000 bitmap": (_setup_bitmap_bomb, "pixels"),
    "10000 x 10000 bitmap": (_setup_bitmap_over_pillow_warning, "pixels"),
    "Q file of 10^6 x 10^6": (_setup_q_bomb, "declares shape"),
    "checkpoint of 2^40 bytes": (_setup_checkpoint_bomb, "declares shape"),
}


@pytest.mark.parametrize("case", list(BOMBS))
def test_what_would_exceed_the_limits_fails_fast_and_small(case: str, tmp_path: Path) -> None:
    setup, words = BOMBS[case]
    argv = setup(tmp_path)
    before = {
        p: p.read_bytes() for p in tmp_path.rglob("*") if p.is_file() and ".wallfollow-lock" not in p.name
    }
    proc = subprocess.run([sys.executable, "-c", PROBE, *argv], capture_output=True, text=True, timeout=120)
    measured = json.loads(proc.stdout)
    assert_one_line_error(measured["rc"], proc.stderr, words)
    assert "limit" in proc.stderr
    assert measured["s"] < TIME_LIMIT_S, measured
    assert measured["rss"] < MEMORY_LIMIT_BYTES, measured
    assert {p: p.read_bytes() for p in before} == before


def test_the_cell_limit_message_says_the_number_and_a_resolution_that_fits(tmp_path: Path) -> None:
    world = world_file(tmp_path, size="1200 600 1")
    with pytest.raises(WallfollowError) as caught:
        load_map(world)
    message = str(caught.value)
    assert "1,800,000,000 cells (60,000 x 30,000 at 0.02 m)" in message
    assert f"limit of {MAX_MAP_CELLS:,}" in message and "at least 0.085 m" in message
    assert load_map(world, resolution_m=0.25).grid.shape == (2400, 4800)


def test_resolution_flag_and_config_keys(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["world", "small_room", "--resolution", "0.05", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["resolution_m"] == 0.05
    for bad in ("0.3", "nan", "-1"):
        rc = main(["world", "small_room", "--resolution", bad])
        assert rc == 2 and "resolution" in capsys.readouterr().err
    paper = load_config("paper")
    assert "resolution_m" not in to_toml(paper)  # unset keys stay out: old runs' configs hash the same
    staged = apply_overrides(paper, ["stages.1.resolution_m=0.05", "resolution_m=0.1"])
    assert "resolution_m = 0.05" in to_toml(staged)
    assert staged.world_resolution_m("office") == 0.05 and staged.world_resolution_m("hospital") == 0.1
    assert WallFollowTasks(staged, "office", 10.0).map.grid.resolution_m == 0.05
    assert staged.at_resolution(0.04).world_resolution_m("office") == 0.04
    with pytest.raises(WallfollowError, match=r"stages\.0\.resolution_m: must be in \(0, 0\.25\]"):
        apply_overrides(paper, ["stages.0.resolution_m=0"])
    out = tmp_path / "run"
    sets = ["--set", "stages.0.episodes=1", "--set", "stages.1.episodes=0"]
    assert main(["train", *sets, "--resolution", "0.04", "--out", str(out), "--quiet"]) == 0
    assert load_config(out / "config.toml").resolution_m == 0.04
    rc = main(["train", "--resume", str(out), "--resolution", "0.05"])
    assert_one_line_error(rc, capsys.readouterr().err, "drop --resolution")


def test_npz_headers_are_checked_before_the_data(tmp_path: Path) -> None:
    fits = tmp_path / "fits.npz"
    save_npz(fits, q=np.zeros((81, 3)))
    assert load_q(fits)[0].shape == (81, 3)
    rows = MAX_NPZ_ARRAY_BYTES // 24 + 1
    with pytest.raises(
        WallfollowError, match=rf"declares shape \({rows}, 3\) .* limit of {MAX_NPZ_ARRAY_BYTES:,}"
    ):
        load_q(npz_declaring(tmp_path / "big.npz", (rows, 3)))
    pickled = tmp_path / "pickled.npz"
    np.savez(pickled, q=np.array([{"a": 1}], dtype=object))
    with pytest.raises(WallfollowError, match="Python objects"):
        load_q(pickled)


def test_seed_specs_and_lockstep_runs_are_bounded(tmp_path: Path) -> None:
    with pytest.raises(WallfollowError, match=r"names 1,000,000,000,001 seeds, more than the limit"):
        parse_seeds("0-1000000000000")
    check_lockstep(MAX_LOCKSTEP_LEARNERS, 81)
    with pytest.raises(WallfollowError, match=r"10,001 learners of 81 states .* train fewer seeds at once"):
        check_lockstep(MAX_LOCKSTEP_LEARNERS + 1, 81)
    with pytest.raises(WallfollowError, match="6,561 states"):
        check_lockstep(2000, 3**8)
    with pytest.raises(WallfollowError, match="learners"):
        runs.new_jobs(load_config("paper"), tmp_path / "many", seeds=range(MAX_LOCKSTEP_LEARNERS + 1))
    assert not (tmp_path / "many").exists()


def test_bitmap_limit_is_pillows_threshold() -> None:
    assert MAX_BITMAP_PIXELS == Image.MAX_IMAGE_PIXELS
