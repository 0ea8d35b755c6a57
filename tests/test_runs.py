"""``run/runs.py`` from Python, without the CLI: create runs, stop and resume them, load their policy."""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

from wallfollow.config import Config
from wallfollow.config_io import apply_overrides, load_config, to_toml
from wallfollow.errors import WallfollowError
from wallfollow.run import runs
from wallfollow.run.rundir import RunDir

TINY_SETS = ["stages.0.episodes=6", "stages.1.episodes=2", "stages.1.max_episode_s=20", "snapshot_every=3"]


def _tiny(*extra: str) -> Config:
    return apply_overrides(load_config("paper"), [*TINY_SETS, *extra])


def _stop_after(n: int) -> Callable[[], bool]:
    """A stop request that says yes when asked for the ``n``-th time."""
    calls = iter(range(1, 10**6))
    return lambda: next(calls) >= n


def _files(run: Path) -> dict[str, bytes]:
    files = {"episodes.csv": (run / "episodes.csv").read_bytes()}
    files.update({f"q/{p.name}": p.read_bytes() for p in sorted((run / "q").glob("*.npz"))})
    return files


def _meta(run: Path) -> dict[str, object]:
    loaded: dict[str, object] = json.loads((run / "meta.json").read_text(encoding="utf-8"))
    return loaded


def test_train_new_writes_a_run_whose_policy_loads(tmp_path: Path) -> None:
    out = tmp_path / "run"
    [result] = runs.train_new(_tiny(), out)
    assert not result.stopped and len(result.episodes) == 8
    meta = _meta(out)
    assert meta["by"] == "train" and meta["episodes"] == 8 and "finished" in meta
    assert "trained_with_seeds" not in meta
    cfg, q, q_path = runs.load_policy(out)
    assert q_path == RunDir(out).q_path(8) and cfg == _tiny()
    np.testing.assert_array_equal(q, result.q)


def test_resume_from_python_ends_as_an_uninterrupted_run(tmp_path: Path) -> None:
    full, out = tmp_path / "full", tmp_path / "stopped"
    runs.train_new(_tiny(), full)
    [first] = runs.train_new(_tiny(), out, stop=_stop_after(3))
    assert first.stopped and len(first.episodes) == 3 and "finished" not in _meta(out)
    [second] = runs.resume(out)
    assert not second.stopped and len(second.episodes) == 8  # the restored ones too
    assert _files(out) == _files(full)
    meta = _meta(out)
    assert "finished" in meta and isinstance(meta["resumed"], list) and len(meta["resumed"]) == 1


def test_resume_of_a_finished_run_trains_nothing_and_writes_nothing(tmp_path: Path) -> None:
    out = tmp_path / "run"
    runs.train_new(_tiny(), out)
    before = {**_files(out), "meta.json": (out / "meta.json").read_bytes()}
    assert runs.resume_jobs(out) == []
    assert runs.resume(out) == []
    assert {**_files(out), "meta.json": (out / "meta.json").read_bytes()} == before


def test_many_seeds_stopped_then_resumed_equal_each_seed_alone(tmp_path: Path) -> None:
    root = tmp_path / "many"
    results = runs.train_new(_tiny(), root, seeds=[4, 5], stop=_stop_after(3))
    assert all(r.stopped for r in results)
    assert [j.cfg.seed for j in runs.resume_jobs(root)] == [4, 5]
    assert len(runs.resume(root)) == 2
    for seed in (4, 5):
        alone = tmp_path / f"alone{seed}"
        runs.train_new(_tiny(f"seed={seed}"), alone)
        assert _files(root / f"seed-{seed}") == _files(alone)
        assert _meta(root / f"seed-{seed}")["trained_with_seeds"] == [4, 5]


def test_new_jobs_refuse_an_existing_run_unless_forced(tmp_path: Path) -> None:
    out = tmp_path / "run"
    runs.new_jobs(_tiny(), out)
    with pytest.raises(WallfollowError, match="--force"):
        runs.new_jobs(_tiny(), out)
    [job] = runs.new_jobs(_tiny(), out, force=True)
    assert job.resume is None and job.episodes_done == 0 and job.episodes_total == 8
    root = tmp_path / "many"
    runs.new_jobs(_tiny(), root, seeds=[1])
    with pytest.raises(WallfollowError, match="exists"):  # refused before seed-0/ is created
        runs.new_jobs(_tiny(), root, seeds=[0, 1])
    assert not (root / "seed-0").exists()


def test_new_jobs_default_to_runs_named_after_the_config(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.chdir(tmp_path)
    [one] = runs.new_jobs(_tiny("seed=7"))
    assert one.run.path == Path("runs") / "paper-seed7"
    many = runs.new_jobs(_tiny(), seeds=[0, 1])
    assert [j.run.path for j in many] == [Path("runs") / "paper-seeds" / f"seed-{s}" for s in (0, 1)]


def test_open_run_validates_before_anything_is_written(tmp_path: Path) -> None:
    with pytest.raises(WallfollowError, match="no such run directory"):
        runs.open_run(tmp_path / "nowhere")
    with pytest.raises(WallfollowError, match=r"config\.toml"):
        runs.open_run(tmp_path)
    out = tmp_path / "run"
    runs.train_new(_tiny(), out, stop=_stop_after(2))
    job = runs.open_run(out)
    assert job.resume is not None and job.episodes_done == 2 and not job.finished
    with pytest.raises(WallfollowError, match=r"being written by another wallfollow process \(pid \d+"):
        runs.open_run(out)  # the job holds the run's lock
    job.run.release()
    (out / "episodes.csv").write_text("stage,episode\n", encoding="utf-8")
    with pytest.raises(WallfollowError, match=r"episodes\.csv"):
        runs.open_run(out)


def test_load_policy_from_a_bare_npz_checks_the_states(tmp_path: Path) -> None:
    out = tmp_path / "run"
    runs.train_new(_tiny(), out)
    npz = RunDir(out).q_path(3)
    cfg, q, q_path = runs.load_policy(npz)
    assert cfg == load_config("paper") and q_path == npz and q.shape == (81, 3)
    three = tmp_path / "three.toml"  # an encoder of 3 regions: 27 states
    sets = ["encoder.region_bounds_deg=[-45,15,75,135]", "encoder.reward_region=3"]
    three.write_text(to_toml(apply_overrides(load_config("paper"), sets)), encoding="utf-8")
    with pytest.raises(WallfollowError, match="81 states but the config's encoder has 27"):
        runs.load_policy(npz, three)
