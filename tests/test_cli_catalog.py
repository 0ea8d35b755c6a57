"""``wallfollow list``, ``config show``, shell completion, and small contracts of other
commands (``world --png`` file modes, ``bench`` progress on stderr, ``sweep NAME``)."""

from __future__ import annotations

import json
import os
import stat
import subprocess
import sys
from pathlib import Path

import pytest

from tests.conftest import assert_one_line_error
from wallfollow.app import catalog, cli_args
from wallfollow.app.cli import main
from wallfollow.config import BUILTIN_CONFIGS
from wallfollow.config_io import apply_overrides, from_toml_text, load_config
from wallfollow.sim.maps import BUILTIN_WORLDS
from wallfollow.version import __version__


def _cli(*args: str, **env: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "wallfollow.app.cli", *args],
        capture_output=True,
        text=True,
        timeout=120,
        env={**os.environ, **env},
    )


def test_list_names_every_builtin_with_what_it_is(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["list"]) == 0
    out = capsys.readouterr().out
    for name in (*BUILTIN_WORLDS, *BUILTIN_CONFIGS, "regions", "gamma_lambda", "algorithms"):
        assert f"  {name} " in out, name
    assert "narrow top hallway" in out  # office's own description
    assert main(["list", "sweeps", "--json"]) == 0
    sweeps = json.loads(capsys.readouterr().out)["sweeps"]
    assert [s["name"] for s in sweeps] == sorted(p.stem for p in catalog.builtin_sweeps_dir().glob("*.toml"))
    assert all(Path(s["path"]).is_file() and s["about"] for s in sweeps)
    assert main(["list", "worlds"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert len(lines) == 1 + len(BUILTIN_WORLDS)


def test_list_runs_shows_each_runs_version_and_evaluations(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    tiny = ["--set", "stages.0.episodes=1", "--set", "stages.1.episodes=0", "--quiet"]
    assert main(["train", "--seeds", "0,1", "--out", str(tmp_path / "many"), *tiny]) == 0
    assert main(["evaluate", str(tmp_path / "many" / "seed-1"), "--world", "small_room", "--episodes", "1",
                 "--max-s", "2"]) == 0  # fmt: skip
    (tmp_path / "many" / "seed-0" / "meta.json").write_text(
        json.dumps({"wallfollow": "0.0.9", "config": "paper", "seed": 0, "episodes": 1, "finished": "x"})
    )
    capsys.readouterr()
    assert main(["list", "runs", str(tmp_path)]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[0].split() == ["run", "config", "seed", "episodes", "status", "wallfollow", "evaluations"]
    seed0, seed1 = (line.split() for line in lines[1:])
    assert seed0[0].endswith("seed-0") and seed0[5] == "0.0.9" and seed0[-1] == "-"
    assert seed1[1:6] == ["paper", "1", "1", "finished", __version__] and seed1[-1] == "1-small_room"
    assert main(["list", "runs", str(tmp_path / "nothing")]) == 2


def test_config_show_prints_the_resolved_config(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["config", "show", "robust", "--set", "agent.gamma=0.5", "--set", "seed=7"]) == 0
    text = capsys.readouterr().out
    expected = apply_overrides(load_config("robust"), ["agent.gamma=0.5", "seed=7"])
    assert from_toml_text(text, "shown") == expected
    assert "gamma = 0.5" in text and "[[stages]]" in text
    rc = main(["config", "show", "robust", "--set", "agent.gama=1"])
    assert_one_line_error(rc, capsys.readouterr().err, "agent.gama")


def _complete(line: str, tmp_path: Path) -> list[str]:
    out = tmp_path / "completions"
    proc = _cli(_ARGCOMPLETE="1", COMP_LINE=line, COMP_POINT=str(len(line)),
                _ARGCOMPLETE_STDOUT_FILENAME=str(out))  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    return out.read_text(encoding="utf-8").split("\v")


def test_shell_completion_offers_commands_flags_and_builtin_names(tmp_path: Path) -> None:
    assert _complete("wallfollow li", tmp_path) == ["list "]
    assert "--world " in _complete("wallfollow evaluate runs/x --wo", tmp_path)
    assert _complete("wallfollow evaluate runs/x --world h", tmp_path) == ["hospital "]
    assert {"paper", "robust"} <= set(_complete("wallfollow train --config ", tmp_path))  # and files
    assert _complete("wallfollow sweep gamma", tmp_path) == ["gamma_lambda "]


def test_completed_names_are_the_packages_own() -> None:
    assert cli_args.WORLD_NAMES == BUILTIN_WORLDS
    assert cli_args.CONFIG_NAMES == BUILTIN_CONFIGS
    assert list(cli_args.SWEEP_NAMES) == [e.name for e in catalog.sweeps()]


def test_world_png_has_the_modes_open_would_give(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    old = os.umask(0o022)
    try:
        assert main(["world", "small_room", "--png", str(tmp_path / "a.png")]) == 0
        os.umask(0o027)
        assert main(["world", "small_room", "--png", str(tmp_path / "b.png")]) == 0
    finally:
        os.umask(old)
    assert stat.S_IMODE((tmp_path / "a.png").stat().st_mode) == 0o644
    assert stat.S_IMODE((tmp_path / "b.png").stat().st_mode) == 0o640


def test_sweep_takes_a_shipped_sweeps_name(capsys: pytest.CaptureFixture[str]) -> None:
    """A name that is no file but a shipped sweep's runs that sweep; anything else is one line."""
    assert catalog.builtin_sweep_path("regions") == catalog.builtin_sweeps_dir() / "regions.toml"
    assert catalog.builtin_sweep_path("no_such_sweep") is None
    rc = main(["sweep", "no_such_sweep", "--quiet"])
    assert_one_line_error(rc, capsys.readouterr().err, "no_such_sweep")
