"""One writer per run directory, with real processes: a second ``train`` on the same ``--out`` (with or
without ``--force``) is refused in one line while the first runs, and the run ends as a clean run of the
first one's seed; a writer killed with SIGKILL leaves no stale lock, and resume removes its temp files."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from tests.conftest import assert_one_line_error
from wallfollow.app.cli import main
from wallfollow.config_io import apply_overrides, load_config
from wallfollow.run import runs

SETS = ["stages.0.episodes=40", "stages.1.episodes=1", "stages.1.max_episode_s=10", "snapshot_every=10"]


def _train_cmd(out: Path, seed: int, *extra: str) -> list[str]:
    sets = [arg for s in SETS for arg in ("--set", s)]
    cli = [sys.executable, "-m", "wallfollow.app.cli"]
    return [*cli, "train", *sets, "--seed", str(seed), "--out", str(out), "--quiet", *extra]


def _learning_files(run: Path) -> dict[str, bytes]:
    files = [run / "config.toml", run / "episodes.csv", *sorted((run / "q").glob("*.npz"))]
    return {str(p.relative_to(run)): p.read_bytes() for p in files}


def _clean(tmp_path: Path, seed: int) -> dict[str, bytes]:
    out = tmp_path / f"clean-seed{seed}"
    runs.train_new(apply_overrides(load_config("paper"), [*SETS, f"seed={seed}"]), out)
    return _learning_files(out)


def _wait_for_lock(out: Path, child: subprocess.Popen[str]) -> None:
    """Until ``child`` holds ``out``'s lock (its pid is in the lock file)."""
    deadline = time.monotonic() + 120
    lock = out / ".wallfollow-lock"
    while not (lock.exists() and lock.read_text().startswith(f"pid {child.pid},")):
        assert child.poll() is None, child.communicate()
        assert time.monotonic() < deadline, "the first writer never took the lock"
        time.sleep(0.01)


@pytest.mark.parametrize("force", [False, True], ids=["plain", "force"])
def test_a_second_writer_is_refused_while_the_first_runs(tmp_path: Path, force: bool) -> None:
    out = tmp_path / "run"
    first = subprocess.Popen(_train_cmd(out, 1), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    _wait_for_lock(out, first)
    os.kill(first.pid, signal.SIGSTOP)  # still mid-run whatever the machine's speed
    try:
        second = subprocess.run(
            _train_cmd(out, 2, *(["--force"] if force else [])), capture_output=True, text=True, timeout=300
        )
    finally:
        os.kill(first.pid, signal.SIGCONT)
    holder = f"is being written by another wallfollow process (pid {first.pid}, train)"
    expected = holder if force else "exists"
    assert_one_line_error(second.returncode, second.stderr, f"{out}: {expected}")
    _, err = first.communicate(timeout=300)
    assert first.returncode == 0, err
    assert _learning_files(out) == _clean(tmp_path, 1)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["clean-seed1", "run"]  # no staging left


def test_two_writers_started_together_one_wins(tmp_path: Path) -> None:
    out = tmp_path / "run"
    procs = {seed: subprocess.Popen(_train_cmd(out, seed), stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                                    text=True) for seed in (1, 2)}  # fmt: skip
    done = {seed: (p.wait(timeout=300), p.communicate()[1]) for seed, p in procs.items()}
    winners = [seed for seed, (rc, _) in done.items() if rc == 0]
    assert len(winners) == 1, done
    [loser] = [seed for seed in done if seed not in winners]
    assert_one_line_error(done[loser][0], done[loser][1], str(out))
    assert _learning_files(out) == _clean(tmp_path, winners[0])


def test_after_a_sigkill_resume_takes_the_lock_and_removes_temp_files(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "run"
    first = subprocess.Popen(_train_cmd(out, 1), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    _wait_for_lock(out, first)
    first.kill()
    first.communicate(timeout=60)
    (out / "q").mkdir(exist_ok=True)
    planted = [out / "q" / ".00020.npz.tmp4242", out / ".checkpoint.npz.tmp4242", out / ".episodes.csv.tmp7"]
    for p in planted:
        p.write_bytes(b"half a write")
    aside = tmp_path / ".run.old4242"  # a --force that died between its renames
    aside.mkdir()
    (aside / ".wallfollow-run").write_text('{"kind": "run", "by": "train"}', encoding="utf-8")
    assert main(["train", "--resume", str(out), "--quiet"]) == 0
    assert not any(p.exists() for p in planted) and not aside.exists()
    assert _learning_files(out) == _clean(tmp_path, 1)
