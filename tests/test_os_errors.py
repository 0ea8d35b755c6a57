"""OS errors at the CLI boundary: a full disk and a read-only destination are one line naming the path and
the cause (exit 2) with no temporary file left, and ``--resume`` continues once the disk is usable again;
a closed stdout ends quietly."""

from __future__ import annotations

import os
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

from tests.conftest import assert_one_line_error
from wallfollow.app.cli import main
from wallfollow.config_io import apply_overrides, load_config
from wallfollow.run import runs

SETS = ["stages.0.episodes=60", "stages.1.episodes=1", "stages.1.max_episode_s=10", "snapshot_every=1"]


def _set_args(sets: list[str]) -> list[str]:
    return [arg for s in sets for arg in ("--set", s)]


def _learning_files(run: Path) -> dict[str, bytes]:
    """What learning wrote and a resumed run must equal: the episode log and every Q snapshot."""
    files = [run / "episodes.csv", *sorted((run / "q").glob("*.npz"))]
    return {str(p.relative_to(run)): p.read_bytes() for p in files}


def _leftovers(root: Path) -> list[str]:
    """Temporary files and staging folders anywhere under ``root``."""
    return [str(p) for p in root.rglob(".*") if ".tmp" in p.name or ".new" in p.name or ".old" in p.name]


@pytest.fixture(scope="module")
def clean_run(tmp_path_factory: pytest.TempPathFactory) -> dict[str, bytes]:
    out = tmp_path_factory.mktemp("clean") / "run"
    runs.train_new(apply_overrides(load_config("paper"), SETS), out)
    return _learning_files(out)


class _Mount:
    """A small tmpfs this test mounts (root only), resized or made read-only as the test needs."""

    def __init__(self, where: Path) -> None:
        self.where = where

    def options(self, opts: str) -> None:
        subprocess.run(["mount", "-o", f"remount,{opts}", str(self.where)], check=True)


@pytest.fixture
def tmpfs(tmp_path: Path) -> Iterator[_Mount]:
    where = tmp_path / "disk"
    where.mkdir()
    if os.geteuid() != 0:
        pytest.skip("mounting a tmpfs needs root (CI runs as root)")
    done = subprocess.run(
        ["mount", "-t", "tmpfs", "-o", "size=160k", "tmpfs", str(where)], capture_output=True
    )
    if done.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs here: {done.stderr.decode().strip()}")
    try:
        yield _Mount(where)
    finally:
        subprocess.run(["umount", "-l", str(where)], check=False)


def test_a_full_disk_is_one_line_and_resume_continues_once_there_is_space(
    tmpfs: _Mount, clean_run: dict[str, bytes], capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmpfs.where / "run"
    rc = main(["train", "--config", "paper", *_set_args(SETS), "--out", str(out), "--quiet"])
    err = capsys.readouterr().err
    assert_one_line_error(rc, err, "no space left on device")
    assert str(out) in err and "--resume" in err
    assert _leftovers(tmpfs.where) == []
    assert len(list((out / "q").glob("*.npz"))) < 60  # it did stop part way
    tmpfs.options("size=8m")
    assert main(["train", "--resume", str(out), "--quiet"]) == 0
    assert _learning_files(out) == clean_run
    assert _leftovers(tmpfs.where) == []


def test_a_read_only_destination_is_one_line_and_resume_continues_once_writable(
    tmpfs: _Mount, clean_run: dict[str, bytes], capsys: pytest.CaptureFixture[str]
) -> None:
    tmpfs.options("size=8m")
    out = tmpfs.where / "run"
    stops = iter(range(10**6))
    runs.train_new(apply_overrides(load_config("paper"), SETS), out, stop=lambda: next(stops) >= 5)
    tmpfs.options("ro")
    for argv in (
        ["train", "--config", "paper", "--out", str(tmpfs.where / "new"), "--quiet"],
        ["train", "--resume", str(out), "--quiet"],
    ):
        rc = main(argv)
        assert_one_line_error(rc, capsys.readouterr().err, "read-only file system")
    tmpfs.options("rw")
    assert not (tmpfs.where / "new").exists() and _leftovers(tmpfs.where) == []
    assert main(["train", "--resume", str(out), "--quiet"]) == 0
    assert _learning_files(out) == clean_run


def test_a_folder_without_write_permission_is_one_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    if os.geteuid() == 0:
        pytest.skip("root writes through permission bits (the tmpfs tests cover a read-only disk)")
    locked = tmp_path / "locked"
    locked.mkdir(mode=0o555)
    rc = main(["train", "--config", "paper", "--out", str(locked / "run"), "--quiet"])
    assert_one_line_error(rc, capsys.readouterr().err, "permission denied")
    assert list(locked.iterdir()) == []


def _evaluate(run: Path, **popen: Any) -> subprocess.Popen[bytes]:
    argv = [sys.executable, "-m", "wallfollow.app.cli", "evaluate", str(run), "--world", "small_room"]
    process: subprocess.Popen[bytes] = subprocess.Popen(
        [*argv, "--episodes", "2", "--max-s", "5"], stderr=subprocess.PIPE, **popen
    )
    return process


def test_a_closed_pipe_or_stdout_ends_quietly(tmp_path: Path) -> None:
    out = tmp_path / "run"
    runs.train_new(apply_overrides(load_config("paper"), ["stages.0.episodes=1", "stages.1.episodes=0"]), out)
    reader_gone = _evaluate(out, stdout=subprocess.PIPE)
    assert reader_gone.stdout is not None
    reader_gone.stdout.close()  # as `| head` does once it has what it wants
    _, err = reader_gone.communicate(timeout=120)
    assert (reader_gone.returncode, err) == (141, b"")
    closed = _evaluate(out, stdout=subprocess.DEVNULL, preexec_fn=lambda: os.close(1))
    _, err = closed.communicate(timeout=120)
    assert (closed.returncode, err) == (0, b"")
