"""One trial trains its seeds in lockstep and evaluates them exactly as one seed evaluated by hand; the
runner gives the same results in this process and on a pool, and brings a worker's error back whole."""

from __future__ import annotations

import dataclasses
import json
import sys
from pathlib import Path

import pytest

from wallfollow.agent.policy import GreedyPolicy
from wallfollow.config import StageConfig
from wallfollow.config_io import apply_overrides, load_config
from wallfollow.errors import WallfollowError
from wallfollow.experiments.plots import plot_run
from wallfollow.experiments.reproduce import seed_blocks
from wallfollow.experiments.runner import Report, run_all
from wallfollow.experiments.trial import EvalPoint, TrialSpec, run_trial
from wallfollow.run.evaluate import evaluate_policy
from wallfollow.run.metrics import evaluation_metrics, hospital_doors, json_safe, wall_line_points
from wallfollow.run.rundir import RunDir, load_q
from wallfollow.run.train import train
from wallfollow.sim.maps import load_map

TINY = ["stages.0.episodes=4", "stages.1.episodes=2", "snapshot_every=2", "stages.0.max_episode_s=15",
        "stages.1.max_episode_s=15"]  # fmt: skip
OFFICE_WORLD = Path(__file__).resolve().parents[1] / "src" / "wallfollow" / "sim" / "worlds" / "office.world"


def tiny_spec(folder: Path, seeds: tuple[int, ...] = (0, 1)) -> TrialSpec:
    cfg = apply_overrides(load_config("robust"), TINY)
    points = (
        EvalPoint(4, "small_room", "small_room", 2, 10.0, 0),
        EvalPoint(6, "copy", str(OFFICE_WORLD), 2, 10.0, 3),  # a world file: its label names the files
    )
    return TrialSpec(cfg, seeds, str(folder), points, "test", (("note", "tiny"),))


def test_a_trial_evaluates_each_seed_as_a_run_of_its_own(tmp_path: Path) -> None:
    spec = tiny_spec(tmp_path / "trial")
    reported: list[int] = []
    results = run_trial(spec, reported.append)
    assert [r.seed for r in results] == [0, 1] and sum(reported) == spec.units == 2 * (6 + 2 + 2)
    alone = RunDir.create(tmp_path / "alone", cfg=dataclasses.replace(spec.cfg, seed=1))
    train(dataclasses.replace(spec.cfg, seed=1), alone)
    run = RunDir(tmp_path / "trial" / "seed-1")
    assert run.episodes_path.read_bytes() == alone.episodes_path.read_bytes()
    for point in spec.points:
        q, _ = load_q(alone.q_path(point.episode))
        rollouts = evaluate_policy(spec.cfg, GreedyPolicy(q), point.world, 2, 10.0, point.eval_seed)
        grid = load_map(point.world).grid
        line = wall_line_points(grid.occupied, grid.resolution_m, grid.origin_m, spec.cfg.encoder.distance_m)
        expected = evaluation_metrics(point.world, rollouts, q, line, hospital_doors())
        assert json.dumps(results[1].evals[point.key]) == json.dumps(expected)  # NaN equals NaN as text
        record = json.loads((run.path / "eval" / f"{point.key}.json").read_text(encoding="utf-8"))
        assert record["metrics"] == json_safe(expected) and record["ends"] == [r.end for r in rollouts]
        assert (run.path / "eval" / f"{point.key}.npz").is_file()
    assert "world_path" not in json.loads((run.path / "eval" / "4-small_room.json").read_text())
    assert json.loads((run.path / "eval" / "6-copy.json").read_text())["world_path"] == str(OFFICE_WORLD)
    meta = json.loads(run.meta_path.read_text(encoding="utf-8"))
    assert (meta["by"], meta["seed"], meta["trained_with_seeds"], meta["note"]) == ("test", 1, [0, 1], "tiny")
    assert meta["episodes"] == 6 and "started" in meta and "finished" in meta
    names = {p.name for p in plot_run(run.path)}  # the world file's trajectories plot from its eval record
    assert {"trajectories-4-small_room.png", "trajectories-6-copy.png"} <= names


def test_the_last_point_evaluates_the_averaged_policy(tmp_path: Path) -> None:
    """With policy_snapshots = 2 the point at the last episode runs q/policy.npz (the mean of snapshots 4
    and 6) and its record says so; an earlier point still runs its snapshot."""
    base = tiny_spec(tmp_path / "trial", seeds=(0,))
    spec = dataclasses.replace(base, cfg=apply_overrides(base.cfg, ["policy_snapshots=2"]))
    result = run_trial(spec)[0]
    run = RunDir(tmp_path / "trial" / "seed-0")
    policy, _ = load_q(run.policy_path)
    assert policy.tobytes() == ((load_q(run.q_path(4))[0] + load_q(run.q_path(6))[0]) / 2).tobytes()
    assert policy.tobytes() != load_q(run.q_path(6))[0].tobytes()
    last = spec.points[1]
    rollouts = evaluate_policy(spec.cfg, GreedyPolicy(policy), last.world, 2, 10.0, last.eval_seed)
    grid = load_map(last.world).grid
    line = wall_line_points(grid.occupied, grid.resolution_m, grid.origin_m, spec.cfg.encoder.distance_m)
    expected = evaluation_metrics(last.world, rollouts, policy, line, hospital_doors())
    assert json.dumps(result.evals[last.key]) == json.dumps(expected)  # NaN equals NaN as text
    record = json.loads((run.path / "eval" / f"{last.key}.json").read_text(encoding="utf-8"))
    assert record["q"] == "policy.npz" and record["ends"] == [r.end for r in rollouts]
    assert json.loads((run.path / "eval" / "4-small_room.json").read_text())["q"] == "00004.npz"


def test_a_point_that_is_not_a_snapshot_is_an_error(tmp_path: Path) -> None:
    spec = dataclasses.replace(tiny_spec(tmp_path), points=(EvalPoint(5, "office", "office", 1, 5.0, 0),))
    with pytest.raises(WallfollowError, match="no Q snapshot at episode 5"):
        run_trial(spec)


def test_seed_blocks_split_evenly_and_never_empty() -> None:
    assert seed_blocks(10, 2) == [(0, 1, 2, 3, 4), (5, 6, 7, 8, 9)]
    assert seed_blocks(5, 3) == [(0, 1), (2, 3), (4,)]
    assert seed_blocks(2, 8) == [(0,), (1,)]
    assert seed_blocks(3, 1) == [(0, 1, 2)]


def square(x: int, report: Report | None) -> int:
    """A piece of work: two units of progress, then x squared; 3 is refused as a user error would be."""
    if x == 3:
        raise WallfollowError("three is not allowed", "item 3")
    if report is not None:
        report(1)
        report(1)
    return x * x


@pytest.mark.parametrize("jobs", [1, 2])
def test_the_runner_gives_every_result_and_all_progress(jobs: int) -> None:
    done: list[int] = []
    assert sorted(run_all(square, [0, 1, 2, 4], jobs, report=done.append)) == [0, 1, 4, 16]
    assert sum(done) == 8


@pytest.mark.parametrize("jobs", [1, 2])
def test_a_worker_error_comes_back_as_the_same_wallfollow_error(jobs: int) -> None:
    with pytest.raises(WallfollowError) as info:
        list(run_all(square, [1, 3], jobs))
    assert (info.value.message, info.value.where) == ("three is not allowed", "item 3")


def test_the_runner_refuses_an_unknown_backend_and_a_missing_ray(monkeypatch: pytest.MonkeyPatch) -> None:
    with pytest.raises(WallfollowError, match="--backend must be one of local, ray"):
        run_all(square, [1], backend="dask")
    monkeypatch.setitem(sys.modules, "ray", None)  # import ray -> ImportError
    with pytest.raises(WallfollowError, match=r"pip install 'wallfollow\[ray\]'"):
        run_all(square, [1], backend="ray")


def test_work_bounds_every_episode_probe_and_rollout_by_its_cap(tmp_path: Path) -> None:
    spec = tiny_spec(tmp_path)
    per_seed = sum(st.episodes * st.max_episode_s for st in spec.cfg.stages) + 2 * 10.0 + 2 * 10.0
    assert spec.work_s == 2 * per_seed
    replay = StageConfig("replay", "small_room", 3, 0.1, 10.0, "failure_replay", 4, 30.0, 2.0)
    longer = dataclasses.replace(spec, cfg=dataclasses.replace(spec.cfg, stages=(*spec.cfg.stages, replay)))
    assert longer.work_s == spec.work_s + 2 * (3 * 10.0 + 4 * 30.0)
    # What the longest-first order is for: a generalist's 4 seeds outlast a 20-seed robust sweep trial,
    # though they count fewer episodes.
    general = TrialSpec(load_config("generalist"), tuple(range(4)), "g", spec.points, "test")
    robust = TrialSpec(load_config("robust"), tuple(range(20)), "r", spec.points, "test")
    assert general.work_s > robust.work_s and general.units < robust.units
