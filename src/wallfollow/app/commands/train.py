"""``wallfollow train``: new runs (one per seed) or resumed ones, with a progress bar and a clean stop.

The runs themselves are ``run/runs.py``'s; this module turns flags into its calls, draws the bar, turns
SIGINT / SIGTERM into a stop after the current episode and prints the summary.
"""

from __future__ import annotations

import argparse
import contextlib
import signal
import sys
import time
from collections.abc import Iterator, Sequence
from typing import Any

from tqdm import tqdm

from wallfollow.app.commands import EXIT_OK
from wallfollow.config import parse_seeds
from wallfollow.config_io import apply_overrides, load_config
from wallfollow.errors import WallfollowError
from wallfollow.run import runs
from wallfollow.run.train import EpisodeLog, TrainResult


def run(args: argparse.Namespace) -> int:
    jobs = _jobs(args)
    if args.resume is not None and not jobs:
        print(f"{args.resume} is already finished; nothing to resume")
        return EXIT_OK
    caught: list[int] = []  # the signal that asked to stop, set by the handler, read between episodes
    bar_opts: dict[str, Any] = {"unit": "ep", "disable": args.quiet, "file": sys.stderr, "mininterval": 0.5}
    total = sum(job.episodes_total for job in jobs)
    with (
        _stop_on_signals(caught),
        tqdm(total=total, initial=sum(j.episodes_done for j in jobs), **bar_opts) as bar,
    ):
        results = runs.train_jobs(jobs, _Progress(bar, jobs), lambda: bool(caught))
    if any(r.stopped for r in results):
        where = jobs[0].run.path if len(jobs) == 1 else jobs[0].run.path.parent
        print(
            f"wallfollow: stopped by {signal.Signals(caught[0]).name} after "
            f"{sum(len(r.episodes) for r in results)} of {total} episodes, checkpoint saved; "
            f"continue with: wallfollow train --resume {where}",
            file=sys.stderr,
        )
        return 128 + caught[0]
    print(_summary(jobs, results))
    return EXIT_OK


def _jobs(args: argparse.Namespace) -> list[runs.Job]:
    """The runs the flags ask for: resumed ones (``--resume``), else new ones, created."""
    if args.resume is not None:
        chosen = {"--config": args.config, "--set": args.set, "--seed": args.seed, "--seeds": args.seeds,
                  "--out": args.out, "--force": args.force, "--resolution": args.resolution}  # fmt: skip
        given = [flag for flag, v in chosen.items() if v not in (None, [], False)]
        if given:
            raise WallfollowError(f"--resume continues the run's own config.toml; drop {', '.join(given)}")
        return runs.resume_jobs(args.resume)
    seed = [] if args.seed is None else [f"seed={args.seed}"]
    resolution = [] if args.resolution is None else [f"resolution_m={args.resolution!r}"]
    cfg = apply_overrides(
        load_config(args.config if args.config is not None else "paper"), [*args.set, *seed, *resolution]
    )
    seeds = parse_seeds(args.seeds) if args.seeds is not None else None
    return runs.new_jobs(cfg, args.out, seeds, args.force)


@contextlib.contextmanager
def _stop_on_signals(caught: list[int]) -> Iterator[None]:
    """While inside, SIGINT and SIGTERM are appended to ``caught`` instead of stopping the process."""
    handlers = {sig: signal.signal(sig, lambda signum, _f: caught.append(signum))
                for sig in (signal.SIGINT, signal.SIGTERM)}  # fmt: skip
    try:
        yield
    finally:
        for sig, old in handlers.items():
            signal.signal(sig, old)


class _Progress:
    """The bar's postfix after each episode: the stage, states per second, the recent mean return."""

    def __init__(self, bar: tqdm[Any], jobs: Sequence[runs.Job]) -> None:
        self.bar = bar
        self.n_jobs = len(jobs)
        self.returns: list[float] = []
        self.states = [job.states_done for job in jobs]
        self.t0 = time.perf_counter()

    def __call__(self, i: int, log: EpisodeLog, learner_states: int) -> None:
        self.returns.append(log.ret)
        self.states[i] = learner_states
        recent = self.returns[-20 * self.n_jobs :]
        rate = sum(self.states) / max(time.perf_counter() - self.t0, 1e-9)
        self.bar.set_postfix_str(
            f"{log.stage} states/s={rate:,.0f} return~{sum(recent) / len(recent):.1f}", refresh=False
        )
        self.bar.update(1)


def _summary(jobs: Sequence[runs.Job], results: Sequence[TrainResult]) -> str:
    """One line: episodes, states, wall time, throughput and where the runs are."""
    wall_s = max(max(r.wall_s for r in results), 1e-9)
    n_states, sim_s = sum(r.states for r in results), sum(r.sim_s for r in results)
    many = len(jobs) > 1
    out = f"{jobs[0].run.path.parent}/seed-*" if many else str(jobs[0].run.path)
    return (
        f"trained {sum(len(r.episodes) for r in results)} episodes, {n_states:,} states"
        f"{f' by {len(jobs)} learners' if many else ''} in {wall_s:.1f} s: "
        f"{n_states / wall_s:,.0f} states/s, {sim_s / 3600:.2f} simulated hours, "
        f"{sim_s / len(jobs) / wall_s:,.0f}x real time"
        f"{' per learner' if many else ''} -> {out}"
    )
