"""``wallfollow generate``: floor plans written as Stage worlds that load; bad seeds are one line."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from wallfollow.app.cli import main
from wallfollow.sim.floorplan import generate
from wallfollow.sim.maps import load_map


def test_cli_generate_writes_loadable_worlds(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["generate", "--seeds", "3,5", "--out", str(tmp_path)]) == 0
    printed = capsys.readouterr().out.split()
    assert printed == [str(tmp_path / "gen-3.world"), str(tmp_path / "gen-5.world")]
    loaded = load_map(tmp_path / "gen-5.world")
    assert np.array_equal(loaded.grid.occupied, generate(np.random.default_rng(5)).solid)
    assert (tmp_path / "gen-3.png").is_file() and (tmp_path / "gen-3.doors.json").is_file()


def test_cli_generate_bad_seeds_is_one_line(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["generate", "--seeds", "x"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "--seeds" in err
