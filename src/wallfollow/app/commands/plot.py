"""``wallfollow plot``: a run directory's figures, trajectories included.

The trajectories are those of the run's ``eval/`` (written by ``wallfollow evaluate`` and ``reproduce``);
a run with none is first evaluated: its final Q, greedily, in its last stage's world.
"""

from __future__ import annotations

import argparse

from wallfollow.app.commands import EXIT_OK
from wallfollow.errors import WallfollowError
from wallfollow.experiments.plots import plot_run
from wallfollow.run.evaluations import evaluate_q, saved_evaluations
from wallfollow.run.rundir import RunDir
from wallfollow.run.runs import load_policy

DEFAULT_STARTS = 10  # as `wallfollow evaluate`
DEFAULT_MAX_S = 120.0


def run(args: argparse.Namespace) -> int:
    if not (args.run / "config.toml").is_file():
        raise WallfollowError("not a run directory (no config.toml)", str(args.run))
    if not saved_evaluations(RunDir(args.run)) and not args.no_evaluate:
        cfg, q, q_path = load_policy(args.run)
        world = cfg.stages[-1].world
        written = evaluate_q(cfg, q, q_path, world, DEFAULT_STARTS, DEFAULT_MAX_S).written
        print(
            f"no evaluation in {args.run / 'eval'} yet: evaluated {q_path.name} in {world} "
            f"({DEFAULT_STARTS} starts, {DEFAULT_MAX_S:g} s cap) -> {written[0]}"
        )
    for path in plot_run(args.run, args.out):
        print(f"wrote {path}")
    return EXIT_OK
