"""One trial, the unit of work of ``reproduce`` and ``sweep``: train a block of seeds of one config in
lockstep, then run each seed's greedy policy at a list of evaluation points.

The seeds train with one ``run.train.train_many`` call, each into ``FOLDER/seed-N/`` (byte-identical to
training it alone). An evaluation point is (Q snapshot episode, world, time cap, start poses, evaluation
seed); each writes ``eval/EPISODE-WORLD.json`` (metrics) and ``.npz`` (trajectories) into every seed's
run. A trial is plain data and a pure function of it, so it runs the same in this process, a process
pool or a Ray worker (``runner.py``).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from wallfollow.config import Config
from wallfollow.errors import WallfollowError
from wallfollow.run import meta as run_meta
from wallfollow.run.evaluate import Rollout, evaluate_many
from wallfollow.run.evaluations import Evaluation, save_evaluation
from wallfollow.run.metrics import evaluation_metrics, hospital_doors, wall_line_points
from wallfollow.run.rundir import RunDir
from wallfollow.run.train import EpisodeLog, TrainResult, train_many
from wallfollow.sim.maps import load_map

Report = Callable[[int], None]  # called with the number of units (episodes) just done
UNITS = "episodes trained or evaluated"  # what a trial's progress counts, as the bars name it
REPORT_EVERY = 10  # training episodes per progress report, so a queue to another process stays quiet


@dataclass(frozen=True)
class EvalPoint:
    """One greedy evaluation of every seed of a trial."""

    episode: int  # the Q snapshot evaluated; the curriculum's last episode: the run's greedy policy
    label: str  # the world's name in result keys and file names
    world: str  # a built-in name or an absolute path
    starts: int  # rollouts, one from each seeded start pose
    cap_s: float  # time cap of each rollout [s]
    eval_seed: int  # the start poses' seed: the same starts for every training seed

    @property
    def key(self) -> str:
        """``EPISODE-WORLD``: the file stem in ``eval/`` and the key in a seed's results."""
        return f"{self.episode}-{self.label}"


@dataclass(frozen=True)
class TrialSpec:
    """One trial as plain data, so that it pickles for a process pool and for Ray."""

    cfg: Config  # resolved; each seed replaces only ``seed``
    seeds: tuple[int, ...]
    folder: str  # seed N trains into FOLDER/seed-N (replacing what is there)
    points: tuple[EvalPoint, ...]
    by: str  # the command, for meta.json
    meta: tuple[tuple[str, Any], ...] = ()  # extra meta.json keys (a sweep's base and variant)

    def run_path(self, seed: int) -> Path:
        return Path(self.folder) / f"seed-{seed}"

    @property
    def units(self) -> int:
        """The progress a trial reports in all: its training episodes and evaluation rollouts."""
        episodes = sum(st.episodes for st in self.cfg.stages)
        return len(self.seeds) * (episodes + sum(p.starts for p in self.points))

    @property
    def work_s(self) -> float:
        """A bound on the simulated seconds [s] the trial runs, to start the longest trials first: every
        episode and failure-replay probe to its cap, every evaluation rollout to its cap. (Counting
        episodes instead put a generalist's 5 seeds, the longest work of ``reproduce --beyond``, last.)"""
        per_seed = 0.0
        for st in self.cfg.stages:
            probes_s = st.replay_probes * st.replay_probe_s if st.starts == "failure_replay" else 0.0
            per_seed += st.episodes * st.max_episode_s + probes_s
        per_seed += sum(p.starts * p.cap_s for p in self.points)
        return len(self.seeds) * per_seed


@dataclass(frozen=True)
class SeedResult:
    """What one seed of a trial measured."""

    seed: int
    evals: dict[str, dict[str, Any]]  # EvalPoint.key -> metrics (NaN where not defined)
    train_wall_s: float
    states: int


def run_trial(spec: TrialSpec, report: Report | None = None) -> list[SeedResult]:
    """Train the trial's seeds in lockstep, write their meta.json, evaluate every point; in seed order."""
    cfgs = [replace(spec.cfg, seed=s) for s in spec.seeds]
    metas = [run_meta.started(c, spec.by, spec.seeds, **dict(spec.meta)) for c in cfgs]
    runs = [
        RunDir.create(spec.run_path(c.seed), force=True, cfg=c, meta=m)
        for c, m in zip(cfgs, metas, strict=True)
    ]
    counter = _Counter(report)
    # No checkpoints between start and end: an interrupted trial's seeds train again from scratch.
    results = train_many(cfgs, runs, counter.episode, interim_checkpoints=False)
    counter.flush()
    for run, meta, result in zip(runs, metas, results, strict=True):
        run.write_meta(
            run_meta.finished(meta, len(result.episodes), result.states, result.wall_s, result.sim_s)
        )
    evals = evaluate_points(spec, results, runs, report)
    return [
        SeedResult(seed, ev, result.wall_s, result.states)
        for seed, ev, result in zip(spec.seeds, evals, results, strict=True)
    ]


def greedy_rollouts(cfg: Config, qs: Sequence[NDArray[np.float64]], point: EvalPoint) -> list[list[Rollout]]:
    """Each Q's greedy rollouts at ``point``, every seed's starts in one batch: the one place a trial
    calls evaluation."""
    return evaluate_many(cfg, list(qs), point.world, point.starts, point.cap_s, point.eval_seed)


def evaluate_points(
    spec: TrialSpec, results: Sequence[TrainResult], runs: Sequence[RunDir], report: Report | None = None
) -> list[dict[str, dict[str, Any]]]:
    """Every seed's metrics at every point of ``spec``, their ``eval/`` files written; per seed."""
    doors = hospital_doors()
    per_seed: list[dict[str, dict[str, Any]]] = [{} for _ in results]
    for point in spec.points:
        qs = [_table(r, point.episode, run) for r, run in zip(results, runs, strict=True)]
        cfg = spec.cfg  # the map as the rollouts see it (a config may set the world's resolution)
        grid = load_map(point.world, cfg.stage4_obstacle_return, cfg.world_resolution_m(point.world)).grid
        line = wall_line_points(grid.occupied, grid.resolution_m, grid.origin_m, spec.cfg.encoder.distance_m)
        for i, rollouts in enumerate(greedy_rollouts(spec.cfg, qs, point)):
            metrics = evaluation_metrics(point.world, rollouts, qs[i], line, doors)
            write_evaluation(runs[i], point, rollouts, metrics, _is_policy(results[i], point.episode))
            per_seed[i][point.key] = metrics
        if report is not None:
            report(point.starts * len(results))
    return per_seed


def write_evaluation(
    run: RunDir, point: EvalPoint, rollouts: list[Rollout], metrics: dict[str, Any], policy: bool = False
) -> None:
    """``eval/EPISODE-WORLD.json`` (what was evaluated, the metrics, how each rollout ended) and ``.npz``
    (the trajectories) in ``run``, in the one format ``run/evaluations.py`` writes (``wallfollow evaluate``
    too) and ``wallfollow plot`` reads; ``policy``: the table was ``q/policy.npz``, not the snapshot."""
    p = point
    ev = Evaluation(p.episode, p.label, p.world, p.starts, p.cap_s, p.eval_seed, policy)
    save_evaluation(run, ev, rollouts, metrics)


def _is_policy(result: TrainResult, episode: int) -> bool:
    """Whether ``episode`` is the run's last and its greedy policy the mean of several snapshots."""
    return result.policy_q is not None and episode == len(result.episodes)


def _table(result: TrainResult, episode: int, run: RunDir) -> NDArray[np.float64]:
    """The table evaluated at ``episode``: the snapshot, or at the last episode the run's greedy policy
    (``policy_snapshots``: the mean of its last snapshots; by default the final Q, the same snapshot)."""
    if _is_policy(result, episode):
        return result.policy
    if episode not in result.snapshots:
        raise WallfollowError(
            f"no Q snapshot at episode {episode} (snapshot_every and the stages' episodes decide which "
            "episodes are snapshots)",
            str(run.path),
        )
    return result.snapshots[episode]


class _Counter:
    """Training episodes of all seeds, reported in blocks of ``REPORT_EVERY``."""

    def __init__(self, report: Report | None) -> None:
        self.report, self.pending = report, 0

    def episode(self, _learner: int, _log: EpisodeLog, _states: int) -> None:
        self.pending += 1
        if self.pending >= REPORT_EVERY:
            self.flush()

    def flush(self) -> None:
        if self.report is not None and self.pending:
            self.report(self.pending)
        self.pending = 0
