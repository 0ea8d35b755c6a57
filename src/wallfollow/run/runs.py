"""Runs as a user makes them: new run directories (one per seed), a stopped run resumed, a policy loaded.

Everything ``wallfollow train``, ``evaluate`` and ``view`` do besides parsing arguments and printing, so
that Python code does the same without the command line::

    from wallfollow.config_io import load_config
    from wallfollow.run import runs

    runs.train_new(load_config("robust"), Path("runs/robust"), seeds=[0, 1, 2])  # runs/robust/seed-N/
    runs.resume(Path("runs/robust"))  # after a stop or a kill: continues every seed-N/, bit-identically
    cfg, q, q_path = runs.load_policy(Path("runs/robust/seed-0"))

A run directory is created complete (``RunDir.create``) with its config and ``meta.json`` (a ``--seeds``
run's root is created complete with every ``seed-N/``); resuming validates the config, the checkpoint and
the episode log against each other before anything is written. Whoever writes a run holds its lock
(``folders.py``) from creating or opening it to the end of training: a second writer is refused.
"""

from __future__ import annotations

import json
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np
from numpy.typing import NDArray

from wallfollow.config import Config
from wallfollow.config_io import apply_overrides, load_config
from wallfollow.errors import WallfollowError
from wallfollow.run import meta as run_meta
from wallfollow.run.checkpoint import Checkpoint, check_episodes_file, load_checkpoint
from wallfollow.run.folders import FolderLock, create_staged, read_marker, remove_leftovers, remove_temp_files
from wallfollow.run.rundir import RunDir, load_q
from wallfollow.run.train import ManyProgress, TrainResult, check_lockstep, train_many
from wallfollow.task.encoding import StateEncoder

RUNS_ROOT = Path("runs")  # where run directories go unless told otherwise, relative to the working dir


@dataclass
class Job:
    """One learner to train: its run directory, config, the checkpoint it continues from (None for a new
    run) and the ``meta.json`` it writes."""

    run: RunDir
    cfg: Config
    resume: Checkpoint | None
    meta: dict[str, Any]

    @property
    def episodes_total(self) -> int:
        return sum(st.episodes for st in self.cfg.stages)

    @property
    def episodes_done(self) -> int:
        return 0 if self.resume is None else self.resume.episodes_done

    @property
    def states_done(self) -> int:
        return 0 if self.resume is None else self.resume.states

    @property
    def finished(self) -> bool:
        return self.episodes_done >= self.episodes_total


def default_out(cfg: Config, many: bool) -> Path:
    """``runs/NAME-seedN`` for one run, ``runs/NAME-seeds`` (holding ``seed-N/``) for many seeds."""
    return RUNS_ROOT / (f"{cfg.name}-seeds" if many else f"{cfg.name}-seed{cfg.seed}")


def new_jobs(
    cfg: Config, out: Path | None = None, seeds: Sequence[int] | None = None, force: bool = False
) -> list[Job]:
    """New run directories, each holding its config and ``meta.json``: with ``seeds`` None one run of
    ``cfg`` in ``out``; else one per seed in ``out/seed-N/``, trained in lockstep.

    Refuses an existing non-empty ``out`` unless ``force`` and wallfollow made it (then the new run
    replaces it whole, once complete). The runs are locked by this process until ``train_jobs`` ends.
    """
    chosen = [cfg.seed] if seeds is None else list(seeds)
    check_lockstep(len(chosen), StateEncoder(cfg.encoder).n_states, cfg.actions.n_actions)
    cfgs = [cfg] if seeds is None else [apply_overrides(cfg, [f"seed={seed}"]) for seed in chosen]
    metas = [run_meta.started(c, "train", chosen if seeds is not None else ()) for c in cfgs]
    if seeds is None:
        run = RunDir.create(out if out is not None else default_out(cfg, many=False), force, cfg, metas[0])
        return [Job(run, cfg, None, metas[0])]
    root = Path(out if out is not None else default_out(cfg, many=True))

    def fill(staging: Path) -> None:
        for c, m in zip(cfgs, metas, strict=True):
            RunDir.make_inside(staging / f"seed-{c.seed}", "train", c, m)

    lock = create_staged(root, "seeds", "train", force, fill)
    return [Job(RunDir(root / f"seed-{c.seed}", lock), c, None, m) for c, m in zip(cfgs, metas, strict=True)]


def open_run(path: Path, lock: FolderLock | None = None) -> Job:
    """A run directory to continue, locked (by ``lock`` when its parent's lock covers it) and cleared of
    what a killed writer left, then validated: its config, checkpoint (None if it has none yet) and
    episode log agree; ``meta.json`` is read if it can be (it is metadata only)."""
    run = RunDir(path)
    if not run.path.is_dir():
        raise WallfollowError("no such run directory to resume", str(run.path))
    if not run.config_path.is_file():
        raise WallfollowError("not a run directory (no config.toml)", str(run.path))
    run.lock = lock if lock is not None else FolderLock.take(run.path, "resume")
    try:
        remove_temp_files(run.path)
        cfg = load_config(run.config_path)
        ck = None
        if run.checkpoint_path.exists():
            ck = load_checkpoint(run.checkpoint_path, cfg, StateEncoder(cfg.encoder).n_states)
            check_episodes_file(run, ck)
    except BaseException:
        if lock is None:
            run.release()
        raise
    meta: dict[str, Any] = {}
    try:
        loaded = json.loads(run.meta_path.read_text(encoding="utf-8"))
        meta = loaded if isinstance(loaded, dict) else {}
    except (OSError, ValueError):
        pass  # metadata only: started afresh rather than refusing to resume
    return Job(run, cfg, ck, meta)


def resume_jobs(path: Path) -> list[Job]:
    """The unfinished runs of ``path`` (one run directory, or every ``seed-N/`` of a many-seed run), each
    locked and validated and its meta stamped ``resumed``; finished ones are left out and untouched.

    A ``--seeds`` run is locked at its root, also when one ``seed-N/`` of it is resumed alone."""
    root = Path(path)
    many = not (root / "config.toml").exists() and sorted(root.glob("seed-*/config.toml"))
    marker = None if many else read_marker(root.parent)
    one_of_many = marker is not None and marker["kind"] == "seeds"
    covering = FolderLock.take(root if many else root.parent, "resume") if many or one_of_many else None
    try:
        jobs = [open_run(p.parent, covering) for p in many] if many else [open_run(root, covering)]
    except BaseException:
        if covering is not None:
            covering.release()
        raise
    remove_leftovers(root)
    now = run_meta.now_utc()
    todo = [job for job in jobs if not job.finished]
    for job in todo:
        job.meta.setdefault("resumed", []).append(now)
    if not todo:
        for job in jobs:
            job.run.release()
    return todo


def train_jobs(
    jobs: Sequence[Job], progress: ManyProgress | None = None, stop: Callable[[], bool] | None = None
) -> list[TrainResult]:
    """Train ``jobs`` in lockstep (they differ only in seed), their ``meta.json`` written before and after.

    ``progress(i, episode_log, states)`` is called after each episode of learner i; ``stop`` is asked after
    every episode and, when it says so, every learner checkpoints and returns (``result.stopped``).
    """
    if not jobs:
        return []
    try:
        for job in jobs:
            job.run.write_meta(job.meta)
        results = train_many(
            [j.cfg for j in jobs], [j.run for j in jobs], progress, stop, [j.resume for j in jobs]
        )
        for job, r in zip(jobs, results, strict=True):
            job.run.write_meta(
                run_meta.finished(job.meta, len(r.episodes), r.states, r.wall_s, r.sim_s, r.stopped)
            )
    finally:
        for job in jobs:
            job.run.release()
    return results


def train_new(
    cfg: Config,
    out: Path | None = None,
    seeds: Sequence[int] | None = None,
    force: bool = False,
    progress: ManyProgress | None = None,
    stop: Callable[[], bool] | None = None,
) -> list[TrainResult]:
    """``new_jobs`` then ``train_jobs``: what ``wallfollow train`` does."""
    return train_jobs(new_jobs(cfg, out, seeds, force), progress, stop)


def resume(
    path: Path, progress: ManyProgress | None = None, stop: Callable[[], bool] | None = None
) -> list[TrainResult]:
    """Continue a stopped or killed run (or every seed of a many-seed run) from its checkpoint; the files
    end as an uninterrupted run's. Returns one result per unfinished run: none if all were finished."""
    return train_jobs(resume_jobs(path), progress, stop)


class LoadedPolicy(NamedTuple):
    """A Q table with the config it was learned under and the file it came from."""

    cfg: Config
    q: NDArray[np.float64]
    q_path: Path


def load_policy(source: Path, config: str | Path | None = None) -> LoadedPolicy:
    """The final Q of a run directory, or a Q ``.npz``; ``config`` (default: the run's own, else
    ``paper``) must have as many states and actions as Q."""
    source = Path(source)
    if source.is_dir():
        run = RunDir(source)
        cfg = load_config(config if config is not None else run.config_path)
        q_path = run.final_q_path()
    else:
        cfg = load_config(config if config is not None else "paper")
        q_path = source
    q, _ = load_q(q_path)
    n_states = StateEncoder(cfg.encoder).n_states
    if q.shape[0] != n_states:
        raise WallfollowError(
            f"Q has {q.shape[0]} states but the config's encoder has {n_states}", str(q_path)
        )
    if q.shape[1] != cfg.actions.n_actions:
        raise WallfollowError(
            f"Q has {q.shape[1]} actions but the config has {cfg.actions.n_actions} (actions.extra_mps)",
            str(q_path),
        )
    return LoadedPolicy(cfg, q, q_path)
