"""Crash-safe runs: checkpoints, stop on SIGINT/SIGTERM, ``train --resume`` bit-identical to an
uninterrupted run even after SIGKILL, and corrupt checkpoints refused in one line."""

from __future__ import annotations

import io
import os
import signal
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

from wallfollow.app.cli import main
from wallfollow.config import Config
from wallfollow.config_io import apply_overrides, load_config
from wallfollow.run.checkpoint import CHECKPOINT_VERSION, check_episodes_file, load_checkpoint
from wallfollow.run.rundir import RunDir, load_q
from wallfollow.run.train import train

KILL_SETS = [
    "stages.0.episodes=3000", "stages.1.episodes=4", "stages.1.max_episode_s=60", "checkpoint_every_s=0.05",
]  # fmt: skip
TINY_SETS = ["stages.0.episodes=6", "stages.1.episodes=2", "stages.1.max_episode_s=20", "snapshot_every=3"]


def _set_args(sets: list[str]) -> list[str]:
    return [arg for s in sets for arg in ("--set", s)]


def _cmd(*args: str) -> list[str]:
    return [sys.executable, "-m", "wallfollow.app.cli", *args]


def _train_cmd(out: Path, sets: list[str]) -> list[str]:
    return _cmd("train", "--config", "paper", *_set_args(sets), "--quiet", "--out", str(out))


def _result_bytes(run: Path) -> dict[str, bytes]:
    files = {"episodes.csv": (run / "episodes.csv").read_bytes()}
    files.update({f"q/{p.name}": p.read_bytes() for p in sorted((run / "q").glob("*.npz"))})
    return files


def _assert_loads(run: Path) -> None:
    """What a killed run directory must satisfy: config, checkpoint, episode log and Q files all load."""
    rd = RunDir(run)
    cfg = load_config(rd.config_path)
    if rd.checkpoint_path.exists():
        ck = load_checkpoint(rd.checkpoint_path, cfg, 81)
        check_episodes_file(rd, ck)
    for _, path in rd.snapshots():
        load_q(path)


def _stop_after(n: int) -> Callable[[], bool]:
    """A stop request that says yes when asked for the ``n``-th time (after episode ``n``)."""
    calls = iter(range(1, 10**6))
    return lambda: next(calls) >= n


def _tiny(*extra: str) -> Config:
    return apply_overrides(load_config("paper"), [*TINY_SETS, *extra])


def _mtime_ns(path: Path) -> int | None:
    try:
        return path.stat().st_mtime_ns
    except FileNotFoundError:
        return None


def _wait_until_training(child: subprocess.Popen[bytes], checkpoint: Path, before: int | None) -> None:
    """Until this process has rewritten the checkpoint (it is past start-up and learning), or has ended."""
    deadline = time.monotonic() + 60
    while _mtime_ns(checkpoint) == before and child.poll() is None:
        assert time.monotonic() < deadline, "the training process never wrote a checkpoint"
        time.sleep(0.005)


def test_sigkill_ten_times_then_resume_is_bit_identical(tmp_path: Path) -> None:
    """SIGKILL at 10 seeded random moments of training, resuming after each, ends with the same
    episodes.csv and q/*.npz bytes as one uninterrupted run; after every kill the run directory loads.

    Each moment is a random delay after the process's first checkpoint, so that the kills land in
    episodes and in file writes (checkpoints every 0.05 s), not in the interpreter's start-up."""
    full = RunDir.create(tmp_path / "full")  # in this process: one interpreter start-up fewer
    train(apply_overrides(load_config("paper"), KILL_SETS), full)
    expected = _result_bytes(full.path)
    assert len(expected) >= 5

    out = tmp_path / "killed"
    delays = np.random.default_rng(2024).uniform(0.0, 0.3, size=10)
    progress: list[int] = []
    for delay in delays:
        cmd = _cmd("train", "--resume", str(out), "--quiet") if out.exists() else _train_cmd(out, KILL_SETS)
        before = _mtime_ns(out / "checkpoint.npz")
        child = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
        _wait_until_training(child, out / "checkpoint.npz", before)
        time.sleep(float(delay))
        child.send_signal(signal.SIGKILL)
        _, err = child.communicate(timeout=60)
        assert child.returncode == -signal.SIGKILL, (child.returncode, progress, err.decode())
        _assert_loads(out)
        ck = load_checkpoint(out / "checkpoint.npz", load_config(out / "config.toml"), 81)
        progress.append(ck.episodes_done)
    print("episodes done at each kill:", progress)
    assert len(set(progress)) >= 5 and progress[-1] < 3004, f"retune the budgets: {progress}"
    proc = subprocess.run(_cmd("train", "--resume", str(out), "--quiet"), capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    assert _result_bytes(out) == expected
    assert list(out.rglob(".*.tmp*")) == []  # whatever a kill left mid-write, resume removed


@pytest.mark.parametrize(("sig", "code"), [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_signal_stops_with_a_checkpoint_and_resume_hint(tmp_path: Path, sig: int, code: int) -> None:
    """SIGINT / SIGTERM stop after the current episode, write a checkpoint, print one line saying how to
    resume, and exit 130 / 143; resuming finishes the run with the uninterrupted run's bytes."""
    sets = ["stages.0.episodes=1500", "stages.1.episodes=1", "stages.1.max_episode_s=20"]
    out = tmp_path / "run"
    child = subprocess.Popen(_train_cmd(out, sets), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 60
    while not (out / "q" / "00050.npz").exists():  # well into training
        assert child.poll() is None and time.monotonic() < deadline
        time.sleep(0.02)
    child.send_signal(sig)
    _, err = child.communicate(timeout=60)
    assert child.returncode == code, err
    lines = err.splitlines()
    assert len(lines) == 1 and "Traceback" not in err
    assert f"train --resume {out}" in lines[0] and signal.Signals(sig).name in lines[0]
    ck = load_checkpoint(out / "checkpoint.npz", load_config(out / "config.toml"), 81)
    assert 50 <= ck.episodes_done < 1501
    assert main(["train", "--resume", str(out), "--quiet"]) == 0

    full = tmp_path / "full"
    assert main(["train", "--config", "paper", *_set_args(sets), "--quiet", "--out", str(full)]) == 0
    assert _result_bytes(out) == _result_bytes(full)


def test_stop_and_resume_in_process_at_every_episode(tmp_path: Path) -> None:
    """Stopping after each episode in turn and resuming gives the uninterrupted run's files every time."""
    cfg = _tiny()
    full = RunDir.create(tmp_path / "full")
    ref = train(cfg, full)
    expected = _result_bytes(full.path)
    for k in range(1, len(ref.episodes)):
        run = RunDir.create(tmp_path / f"stop{k}")
        first = train(cfg, run, stop=_stop_after(k))
        assert first.stopped and len(first.episodes) == k
        ck = load_checkpoint(run.checkpoint_path, cfg, 81)
        assert ck.episodes_done == k
        second = train(cfg, run, resume=ck)
        assert not second.stopped and len(second.episodes) == len(ref.episodes)
        assert _result_bytes(run.path) == expected, k
        np.testing.assert_array_equal(second.q, ref.q)


@pytest.mark.parametrize("stop_after", [4, 7])
def test_a_resumed_run_writes_the_same_averaged_policy(tmp_path: Path, stop_after: int) -> None:
    """policy_snapshots = 2 averages snapshots 6 and 8 into q/policy.npz; a run stopped after episode 4
    (both taken after resuming) or 7 (6 read back from disk) ends with the same bytes."""
    cfg = _tiny("policy_snapshots=2")
    full = RunDir.create(tmp_path / "full")
    ref = train(cfg, full)
    assert ref.policy_q is not None and (full.path / "q" / "policy.npz").is_file()
    np.testing.assert_array_equal(ref.policy, (ref.snapshots[6] + ref.snapshots[8]) / 2)
    run = RunDir.create(tmp_path / "stopped")
    assert train(cfg, run, stop=_stop_after(stop_after)).stopped
    assert not (run.path / "q" / "policy.npz").exists()
    train(cfg, run, resume=load_checkpoint(run.checkpoint_path, cfg, 81))
    assert _result_bytes(run.path) == _result_bytes(full.path)


def test_resume_rewrites_rows_newer_than_the_checkpoint(tmp_path: Path) -> None:
    """A kill between writing episodes.csv and checkpoint.npz leaves extra rows; resume drops and reruns
    them, ending byte-identical."""
    cfg = _tiny()
    ref = RunDir.create(tmp_path / "ref")
    train(cfg, ref)
    run = RunDir.create(tmp_path / "run")
    train(cfg, run, stop=_stop_after(4))
    ck = load_checkpoint(run.checkpoint_path, cfg, 81)
    full_rows = ref.episodes_path.read_bytes().splitlines(keepends=True)
    run.episodes_path.write_bytes(b"".join(full_rows[: 1 + 6]))  # two rows past the checkpoint
    check_episodes_file(run, ck)
    train(cfg, run, resume=ck)
    assert _result_bytes(run.path) == _result_bytes(ref.path)


def _cli_err(capsys: pytest.CaptureFixture[str], *args: str) -> tuple[int, str]:
    rc = main(list(args))
    err = capsys.readouterr().err
    lines = err.splitlines()
    assert "Traceback" not in err
    assert len(lines) == 1, err
    assert lines[0].startswith("wallfollow: error: ")
    return rc, lines[0]


@pytest.fixture
def stopped(tmp_path: Path) -> Path:
    """A run directory stopped after 4 of 8 episodes."""
    out = tmp_path / "run"
    run = RunDir.create(out, cfg=_tiny())
    train(_tiny(), run, stop=_stop_after(4))
    return out


def test_train_refuses_an_existing_run_naming_resume(
    stopped: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    rc, line = _cli_err(capsys, "train", "--out", str(stopped), *_set_args(TINY_SETS), "--quiet")
    assert rc == 2 and "--resume" in line and "--force" in line and str(stopped) in line


@pytest.mark.parametrize(
    "extra", [["--config", "robust"], ["--set", "agent.alpha=0.2"], ["--seed", "3"], ["--force"]]
)
def test_resume_refuses_config_changes(
    stopped: Path, capsys: pytest.CaptureFixture[str], extra: list[str]
) -> None:
    rc, line = _cli_err(capsys, "train", "--resume", str(stopped), *extra)
    assert rc == 2 and extra[0] in line


def test_resume_a_finished_run_says_so(stopped: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["train", "--resume", str(stopped), "--quiet"]) == 0
    before = _result_bytes(stopped)
    capsys.readouterr()
    assert main(["train", "--resume", str(stopped), "--quiet"]) == 0
    assert "already finished" in capsys.readouterr().out
    assert _result_bytes(stopped) == before


def _npz(**arrays: np.ndarray[tuple[int, ...], np.dtype[np.generic]]) -> bytes:
    buf = io.BytesIO()
    np.savez(buf, **arrays)  # type: ignore[arg-type]
    return buf.getvalue()


def _corrupt(run: Path, kind: str) -> Path:
    """Damage ``run`` one way; returns the file the error must name."""
    ck_path = run / "checkpoint.npz"
    with np.load(ck_path) as data:
        arrays = {k: data[k] for k in data.files}
    if kind == "truncated":
        ck_path.write_bytes(ck_path.read_bytes()[:500])
    elif kind == "junk":
        ck_path.write_bytes(os.urandom(300))
    elif kind == "empty":
        ck_path.write_bytes(b"")
    elif kind == "pickled":
        ck_path.write_bytes(_npz(q=np.array([{"a": 1}], dtype=object)))
    elif kind == "version":
        ck_path.write_bytes(_npz(**{**arrays, "version": np.array(CHECKPOINT_VERSION + 1)}))
    elif kind == "shape":
        ck_path.write_bytes(_npz(**{**arrays, "q": np.zeros((27, 3))}))
    elif kind == "nan":
        ck_path.write_bytes(_npz(**{**arrays, "q": np.full((81, 3), np.nan)}))
    elif kind == "counters":
        ck_path.write_bytes(_npz(**{**arrays, "episodes_done": np.array(5)}))
    elif kind == "rng":
        ck_path.write_bytes(_npz(**{**arrays, "rng_state": np.frombuffer(b"{oops", dtype=np.uint8)}))
    elif kind == "missing_key":
        del arrays["states"]
        ck_path.write_bytes(_npz(**arrays))
    elif kind == "config":
        text = (run / "config.toml").read_text(encoding="utf-8").replace("alpha = 0.1", "alpha = 0.2")
        (run / "config.toml").write_text(text, encoding="utf-8")
    elif kind == "episodes":
        (run / "episodes.csv").write_text("stage,episode\nsmall_room,1\n", encoding="utf-8")
        return run / "episodes.csv"
    elif kind == "bad_config":
        (run / "config.toml").write_text("seed = -1\n", encoding="utf-8")
        return run / "config.toml"
    return ck_path


CORRUPTIONS = [
    "truncated", "junk", "empty", "pickled", "version", "shape", "nan", "counters", "rng", "missing_key",
    "config", "episodes", "bad_config",
]  # fmt: skip


@pytest.mark.parametrize("kind", CORRUPTIONS)
def test_resume_refuses_a_damaged_run_in_one_line(
    stopped: Path, capsys: pytest.CaptureFixture[str], kind: str
) -> None:
    """Every damaged checkpoint or inconsistent run directory exits 2 with one line naming the file."""
    named = _corrupt(stopped, kind)
    rc, line = _cli_err(capsys, "train", "--resume", str(stopped), "--quiet")
    assert rc == 2 and str(named) in line


def test_resume_missing_or_not_a_run(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    rc, line = _cli_err(capsys, "train", "--resume", str(tmp_path / "nowhere"))
    assert rc == 2 and "nowhere" in line
    rc, line = _cli_err(capsys, "train", "--resume", str(tmp_path))
    assert rc == 2 and "config.toml" in line
