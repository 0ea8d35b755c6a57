"""A run's greedy evaluations, measured and kept in its ``eval/`` folder, so that every run tells its story.

``eval/EPISODE-WORLD.json`` says what was evaluated (the Q snapshot, the world, the start poses' count
and seed, the time cap), the metrics (``metrics.py``) and how each rollout ended; ``eval/EPISODE-WORLD.npz``
holds the trajectories (``evaluate.save_rollouts``). ``wallfollow evaluate`` and ``reproduce`` write
them; ``wallfollow plot`` draws every one it finds.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from wallfollow.agent.policy import GreedyPolicy
from wallfollow.config import Config
from wallfollow.run.evaluate import Rollout, evaluate_policy, save_rollouts
from wallfollow.run.metrics import (
    evaluation_metrics,
    hospital_doors,
    json_safe,
    rollout_metrics,
    wall_line_points,
)
from wallfollow.run.rundir import RunDir, atomic_write_text
from wallfollow.sim.maps import BUILTIN_WORLDS, load_map


@dataclass(frozen=True)
class Evaluation:
    """What one greedy evaluation ran: a Q snapshot in a world from seeded start poses."""

    episode: int  # the Q snapshot (q/EPISODE.npz)
    label: str  # the world's name in file names (``world_label``; a sweep may choose its own)
    world: str  # a built-in name or a world file's path (absolute, so that plot finds it from anywhere)
    starts: int  # rollouts, one from each seeded start pose
    max_s: float  # time cap of each rollout [s]
    eval_seed: int  # seed of the start poses and tie-breaks
    policy: bool = False  # the table was the run's q/policy.npz (policy_snapshots), not q/EPISODE.npz

    @property
    def key(self) -> str:
        """``EPISODE-WORLD``, the file stem in ``eval/``."""
        return f"{self.episode}-{self.label}"


def world_label(world: str) -> str:
    """A world's name in file names: a built-in name, or the world file's stem."""
    return world if world in BUILTIN_WORLDS else Path(world).stem


def snapshot_of(q_path: Path) -> tuple[RunDir, int, bool] | None:
    """(run, episode, policy) when ``q_path`` is a snapshot ``RUN/q/EPISODE.npz`` of a run directory or
    its greedy policy ``RUN/q/policy.npz`` (policy True, episode the last snapshot's), else None."""
    q_path = Path(q_path)
    run = RunDir(q_path.parent.parent)
    if q_path.parent.name != "q" or not run.config_path.is_file():
        return None
    if q_path.name == run.policy_path.name:
        snaps = run.snapshots()
        return (run, snaps[-1][0], True) if snaps else None
    return (run, int(q_path.stem), False) if q_path.stem.isdigit() else None


def measure(cfg: Config, world: str, rollouts: list[Rollout], q: NDArray[np.float64]) -> dict[str, Any]:
    """Every metric of one evaluation (``metrics.evaluation_metrics``), against the wall-following line
    of ``world`` at the config's distance, with hospital's doors."""
    grid = load_map(world).grid
    line = wall_line_points(grid.occupied, grid.resolution_m, grid.origin_m, cfg.encoder.distance_m)
    return evaluation_metrics(world, rollouts, q, line, hospital_doors())


def save_evaluation(
    run: RunDir, ev: Evaluation, rollouts: list[Rollout], metrics: dict[str, Any]
) -> tuple[Path, Path]:
    """``eval/KEY.json`` and ``eval/KEY.npz`` of ``ev`` in ``run``, each written atomically; their paths."""
    q_name = run.policy_path.name if ev.policy else run.q_path(ev.episode).name
    record: dict[str, Any] = {"q": q_name, "episode": ev.episode, "world": ev.label}
    if ev.world != ev.label:
        record["world_path"] = ev.world
    record.update({"starts": ev.starts, "max_s": ev.max_s, "eval_seed": ev.eval_seed,
                   "metrics": json_safe(metrics), "ends": [r.end for r in rollouts]})  # fmt: skip
    json_path, npz_path = (run.path / "eval" / f"{ev.key}{suffix}" for suffix in (".json", ".npz"))
    atomic_write_text(json_path, json.dumps(record, indent=2) + "\n")
    save_rollouts(npz_path, rollouts)
    return json_path, npz_path


@dataclass(frozen=True)
class SavedEvaluation:
    """An evaluation found in a run's ``eval/``: its trajectories and what it ran (from its ``.json``)."""

    npz_path: Path
    episode: int
    label: str  # the world's name in the file name
    world: str  # what to load the map from: a built-in name or the world file's path


def saved_evaluations(run: RunDir) -> list[SavedEvaluation]:
    """Every ``eval/EPISODE-WORLD.npz`` of ``run``, in file-name order; the world file of one made in a
    world file comes from the ``.json`` beside it (``world_path``)."""
    out = []
    for npz in sorted((run.path / "eval").glob("*.npz")):
        episode, _, label = npz.stem.partition("-")
        if not (episode.isdigit() and label):
            continue
        world = label
        try:
            record = json.loads(npz.with_suffix(".json").read_text(encoding="utf-8"))
            world = str(record.get("world_path", label)) if isinstance(record, dict) else label
        except (OSError, ValueError):
            pass  # no record beside it: a built-in world's name is its label
        out.append(SavedEvaluation(npz, int(episode), label, world))
    return out


@dataclass(frozen=True)
class EvaluationResult:
    """Greedy rollouts, their metrics and the ``eval/`` files written (none when not saved)."""

    rollouts: list[Rollout]
    metrics: dict[str, Any]
    written: tuple[Path, ...]


def evaluate_q(
    cfg: Config,
    q: NDArray[np.float64],
    q_path: Path,
    world: str,
    starts: int = 10,
    max_s: float = 120.0,
    eval_seed: int = 0,
    save: bool = True,
) -> EvaluationResult:
    """Greedy rollouts of ``q`` (loaded from ``q_path``) in ``world`` from the evaluation seed's start
    poses; with ``save``, and when ``q_path`` is a run's snapshot, measured in full and written to the
    run's ``eval/`` (what ``wallfollow evaluate`` does). Otherwise the metrics leave out coverage."""
    rollouts = evaluate_policy(cfg, GreedyPolicy(q), world, starts, max_s, eval_seed)
    found = snapshot_of(q_path) if save else None
    if found is None:
        return EvaluationResult(rollouts, dict(rollout_metrics(rollouts, q)), ())
    run, episode, policy = found
    metrics = measure(cfg, world, rollouts, q)
    where = world if world in BUILTIN_WORLDS else str(Path(world).resolve())  # found again from anywhere
    ev = Evaluation(episode, world_label(world), where, starts, max_s, eval_seed, policy)
    return EvaluationResult(rollouts, metrics, save_evaluation(run, ev, rollouts, metrics))
