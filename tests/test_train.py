"""Training: determinism, Q snapshots, the episode log, ε schedule and episode ends."""

from __future__ import annotations

import csv
import math
import time
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from PIL import Image

import wallfollow.run.train as train_module
from tests import naive_train
from wallfollow.agent.behaviour import EpsilonGreedyBehaviour
from wallfollow.config import Config
from wallfollow.config_io import apply_overrides, load_config
from wallfollow.errors import WallfollowError
from wallfollow.run.rundir import EPISODE_FIELDS, RunDir, load_q
from wallfollow.run.train import TrainResult, train
from wallfollow.task.encoding import HIGH
from wallfollow.task.reward import FORWARD
from wallfollow.task.task import END_LOST_WALL, END_STALL, END_TIME, WallFollowTask

ENDS = {END_STALL, END_LOST_WALL, END_TIME}
TINY = ["stages.0.episodes=5", "stages.1.episodes=2", "stages.1.max_episode_s=20"]


def _tiny(*extra: str) -> Config:
    return apply_overrides(load_config("paper"), [*TINY, *extra])


def _train_into(path: Path, cfg: Config) -> tuple[RunDir, TrainResult]:
    run = RunDir.create(path)
    return run, train(cfg, run)


def _run_bytes(run: RunDir) -> dict[str, bytes]:
    files = {"episodes.csv": run.episodes_path.read_bytes()}
    files.update({f"q/{p.name}": p.read_bytes() for p in sorted(run.q_dir.glob("*.npz"))})
    return files


def _rows(run: RunDir) -> list[dict[str, str]]:
    with open(run.episodes_path, newline="", encoding="utf-8") as f:
        return list(csv.DictReader(f))


def test_same_seed_gives_identical_files(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """Two runs of one config and seed write byte-identical episodes.csv and q/*.npz, even an hour apart."""
    cfg = _tiny("snapshot_every=3")
    run_a, _ = _train_into(tmp_path / "a", cfg)
    real_time = time.time
    monkeypatch.setattr(time, "time", lambda: real_time() + 3600.0)  # no wall-clock time in the files
    run_b, _ = _train_into(tmp_path / "b", cfg)
    a, b = _run_bytes(run_a), _run_bytes(run_b)
    assert sorted(a) == ["episodes.csv", "q/00003.npz", "q/00006.npz", "q/00007.npz"]
    assert a.keys() == b.keys()
    for name in a:
        assert a[name] == b[name], name


def test_two_seeds_differ(tmp_path: Path) -> None:
    """Another seed gives other start poses, so another episode log and another Q."""
    run_a, res_a = _train_into(tmp_path / "a", _tiny("seed=0"))
    run_b, res_b = _train_into(tmp_path / "b", _tiny("seed=1"))
    assert run_a.episodes_path.read_bytes() != run_b.episodes_path.read_bytes()
    assert not np.array_equal(res_a.q, res_b.q)


def test_snapshots_every_n_and_at_the_end(tmp_path: Path) -> None:
    """Q is saved as q/EPISODE.npz every ``snapshot_every`` episodes and after the last one, once each."""
    run, result = _train_into(tmp_path / "run", _tiny("snapshot_every=2"))
    assert [(e, p.name) for e, p in run.snapshots()] == [
        (2, "00002.npz"), (4, "00004.npz"), (6, "00006.npz"), (7, "00007.npz"),
    ]  # fmt: skip
    assert sorted(result.snapshots) == [2, 4, 6, 7]
    for episode, path in run.snapshots():
        q, visits = load_q(path)
        np.testing.assert_array_equal(q, result.snapshots[episode])
        assert visits is not None and visits.shape == (81, 3)
        with np.load(path) as data:
            assert int(data["episode"]) == episode
    q_final, visits_final = load_q(run.final_q_path())
    np.testing.assert_array_equal(q_final, result.q)
    assert visits_final is not None
    assert int(visits_final.sum()) == result.states == sum(e.steps for e in result.episodes)
    assert RunDir(tmp_path).q_path(50).name == "00050.npz"


def test_no_extra_snapshot_when_last_episode_is_a_multiple(tmp_path: Path) -> None:
    """With 6 episodes and snapshot_every=3 the snapshots are 3 and 6 only."""
    run, _ = _train_into(tmp_path / "run", _tiny("stages.0.episodes=4", "snapshot_every=3"))
    assert [e for e, _ in run.snapshots()] == [3, 6]


def test_snapshots_differ_as_q_learns(tmp_path: Path) -> None:
    """An early snapshot is not the final Q (each snapshot is a copy, not the live table)."""
    run, result = _train_into(tmp_path / "run", _tiny("snapshot_every=1"))
    assert len(result.snapshots) == 7
    assert not np.array_equal(result.snapshots[1], result.snapshots[7])
    first, _ = load_q(run.q_path(1))
    np.testing.assert_array_equal(first, result.snapshots[1])


def test_episode_log(tmp_path: Path) -> None:
    """episodes.csv has the documented columns, one row per episode numbered across stages, and plausible
    values: ends in {stall, lost_wall, time}, sim_s = steps x 0.25 s, starts inside the map."""
    run, result = _train_into(tmp_path / "run", _tiny())
    with open(run.episodes_path, newline="", encoding="utf-8") as f:
        header = next(csv.reader(f))
    assert tuple(header) == EPISODE_FIELDS
    rows = _rows(run)
    assert len(rows) == len(result.episodes) == 7
    assert [int(r["episode"]) for r in rows] == list(range(1, 8))
    assert [r["stage"] for r in rows] == ["small_room"] * 5 + ["office"] * 2
    for r, log in zip(rows, result.episodes, strict=True):
        assert r["end"] in ENDS
        assert int(r["steps"]) >= 1
        assert float(r["sim_s"]) == pytest.approx(int(r["steps"]) * 0.25)
        assert float(r["distance_m"]) >= 0.0
        assert -math.pi <= float(r["start_theta_rad"]) <= math.pi
        assert float(r["return"]) == log.ret  # floats written as repr: exact
        assert float(r["start_x_m"]) == log.start_x_m
    for r in rows[5:]:
        assert float(r["sim_s"]) <= 20.0


def test_epsilon_decays_per_episode_and_stage_two_is_greedy(tmp_path: Path) -> None:
    """ε starts each stage at its configured value and is multiplied by 0.999 after every episode;
    the paper's stage 2 is strictly greedy (ε = 0 throughout)."""
    run, _ = _train_into(tmp_path / "run", _tiny())
    eps = [float(r["epsilon"]) for r in _rows(run)]
    assert eps[0] == 0.1
    for i in range(5):
        assert eps[i] == pytest.approx(0.1 * 0.999**i, rel=1e-12)
    assert eps[5:] == [0.0, 0.0]


def test_epsilon_resets_at_stage_start(tmp_path: Path) -> None:
    """A non-zero stage-2 ε starts at its own value, not the decayed stage-1 one."""
    run, _ = _train_into(tmp_path / "run", _tiny("stages.1.epsilon=0.05", "agent.epsilon_decay=0.5"))
    eps = [float(r["epsilon"]) for r in _rows(run)]
    assert eps == pytest.approx([0.1, 0.05, 0.025, 0.0125, 0.00625, 0.05, 0.025], rel=1e-12)


def test_greedy_stage_never_explores(monkeypatch: pytest.MonkeyPatch) -> None:
    """With ε = 0 the behaviour policy is greedy: every action is an argmax of Q at the time (seen in the
    step-by-step loop, which the compiled one equals)."""
    picks: list[tuple[bool, float]] = []
    real_act = EpsilonGreedyBehaviour.act

    def act(self: EpsilonGreedyBehaviour, q: Any, learners: Any, states: Any, epsilon: Any, rngs: Any) -> Any:
        out = real_act(self, q, learners, states, epsilon, rngs)
        for i, s, a, eps in zip(learners, states, out, epsilon, strict=True):
            picks.append((bool(q[i, s, a] == q[i, s].max()), float(eps)))
        return out

    monkeypatch.setattr(EpsilonGreedyBehaviour, "act", act)
    cfg = _tiny("stages.0.episodes=0")
    stepwise = naive_train.train_stepwise(cfg)  # every action through ``act``
    assert len(picks) > 100 and all(eps == 0.0 for _, eps in picks)
    assert all(is_greedy for is_greedy, _ in picks)
    assert train(cfg).q.tobytes() == stepwise.q.tobytes()  # and the compiled loop does the same


# --- episode ends, through the task ------------------------------------------------------------------


def _open_world(tmp_path: Path) -> Path:
    """A 10 m x 10 m empty room with a thin border wall (0.05 m / pixel)."""
    pixels = np.full((200, 200), 255, dtype=np.uint8)
    pixels[:2, :] = pixels[-2:, :] = 0
    pixels[:, :2] = pixels[:, -2:] = 0
    Image.fromarray(pixels, mode="L").save(tmp_path / "open.png")
    world = tmp_path / "open.world"
    world.write_text(
        'floorplan\n(\n  name "open"\n  bitmap "open.png"\n  size [ 10 10 0.5 ]\n)\n', encoding="utf-8"
    )
    return world


def _drive_forward(task: WallFollowTask, pose: np.ndarray[Any, Any], max_steps: int = 10_000) -> list[Any]:
    task.reset(np.random.default_rng(0), pose)
    steps = []
    for _ in range(max_steps):
        step = task.step(FORWARD)
        steps.append(step)
        if step.terminated or step.truncated:
            break
    return steps


def test_driving_into_a_wall_stalls_and_terminates() -> None:
    """Facing the wall 0.75 m away and always going forward ends the episode with a stall: terminated,
    not truncated, reward -10, within the time the robot needs to cover that distance."""
    cfg = load_config("paper")
    task = WallFollowTask(cfg, "small_room", 60.0)
    start = task.starts.sample(np.random.default_rng(3), 1)[0]
    start[2] += math.pi / 2  # the wall is on the left: turn to face it
    steps = _drive_forward(task, start)
    last = steps[-1]
    assert last.end == END_STALL
    assert last.stalled and last.terminated and not last.truncated
    assert last.reward == cfg.reward.stall
    assert not any(s.end for s in steps[:-1])
    assert task.sim_s <= 0.75 / cfg.actions.forward_mps + 0.25
    assert not task.world.collides(task.pose[None, :])[0]  # the colliding move was undone


def test_time_cap_truncates(tmp_path: Path) -> None:
    """In an open room, forward past max_episode_s: truncated (not terminated) at exactly the cap."""
    cfg = load_config("paper")
    task = WallFollowTask(cfg, str(_open_world(tmp_path)), 2.0)
    steps = _drive_forward(task, np.array([0.0, 0.0, 0.0]))
    last = steps[-1]
    assert last.end == END_TIME
    assert last.truncated and not last.terminated and not last.stalled
    assert len(steps) == 8 and task.sim_s == pytest.approx(2.0)
    assert task.distance_m == pytest.approx(2.0 * cfg.actions.forward_mps, rel=1e-6)


def test_losing_the_wall_terminates(tmp_path: Path) -> None:
    """Far from every wall the reward region reads HIGH; after lost_wall_s the episode is terminated."""
    cfg = load_config("paper")
    task = WallFollowTask(cfg, str(_open_world(tmp_path)), 60.0)
    steps = _drive_forward(task, np.array([-2.0, 0.0, 0.0]))
    last = steps[-1]
    assert last.end == END_LOST_WALL
    assert last.terminated and not last.truncated and not last.stalled
    assert all(task.encoder.reward_class(s.state) == HIGH for s in steps)
    assert cfg.episode.lost_wall_s - 0.25 <= task.sim_s <= cfg.episode.lost_wall_s


def test_four_learners_in_lockstep_equal_four_single_runs(tmp_path: Path) -> None:
    """``train_many`` on seeds 0-3 writes, for each, the bytes of training that seed alone: episodes.csv,
    every Q snapshot, the final Q and visit counts."""
    cfgs = [_tiny("snapshot_every=3", "stages.0.episodes=9", f"seed={seed}") for seed in range(4)]
    runs = [RunDir.create(tmp_path / f"many{seed}") for seed in range(4)]
    together = train_module.train_many(cfgs, runs)
    for seed, (cfg, res) in enumerate(zip(cfgs, together, strict=True)):
        alone_run, alone = _train_into(tmp_path / f"one{seed}", cfg)
        assert _run_bytes(runs[seed]) == _run_bytes(alone_run), seed
        assert res.q.tobytes() == alone.q.tobytes() and res.visits.tobytes() == alone.visits.tobytes()
        assert res.states == alone.states and len(res.episodes) == 11
    assert len({r.q.tobytes() for r in together}) == 4  # the seeds really differ


def test_train_many_refuses_configs_that_differ_beyond_the_seed() -> None:
    with pytest.raises(WallfollowError, match="except for the seed"):
        train_module.train_many([_tiny(), _tiny("agent.gamma=0.9", "seed=1")])


def test_noisy_laser_training_is_seeded_and_batches_exactly() -> None:
    """With range noise each learner's noise comes from its own Generator: three seeds in lockstep equal
    three single runs, and the noise does change what is learned."""
    noisy = [_tiny("laser.noise_std_m=0.05", f"seed={seed}") for seed in range(3)]
    together = train_module.train_many(noisy)
    for cfg, res in zip(noisy, together, strict=True):
        alone = train(cfg)
        assert res.q.tobytes() == alone.q.tobytes()
        assert [e.row() for e in res.episodes] == [e.row() for e in alone.episodes]
    assert together[0].q.tobytes() != train(_tiny("seed=0")).q.tobytes()


def test_policy_snapshots_average_the_last_snapshots(tmp_path: Path) -> None:
    """policy_snapshots = 3 makes the run's policy the mean of its last three Q snapshots (episodes 6, 8 and
    the last, 9), written to q/policy.npz and preferred by final_q_path; training itself is unchanged."""
    short = ["stages.0.episodes=7", "stages.1.episodes=2", "stages.1.max_episode_s=20", "snapshot_every=2"]
    base = apply_overrides(load_config("robust"), short)
    cfg = apply_overrides(base, ["policy_snapshots=3"])
    run = RunDir.create(tmp_path / "avg", cfg=cfg)
    averaged = train(cfg, run)
    plain = train(base)
    assert np.array_equal(averaged.q, plain.q)
    assert plain.policy_q is None and plain.policy is plain.q
    assert sorted(plain.snapshots) == [2, 4, 6, 8, 9]
    expected = np.mean([plain.snapshots[e] for e in (6, 8, 9)], axis=0)
    assert np.array_equal(averaged.policy, expected)
    assert run.final_q_path() == run.policy_path
    assert np.array_equal(load_q(run.policy_path)[0], expected)
