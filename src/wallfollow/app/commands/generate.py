"""``wallfollow generate``: procedurally generated buildings (or the fixed test set) as Stage worlds."""

from __future__ import annotations

import argparse

import numpy as np

from wallfollow.app.commands import EXIT_OK
from wallfollow.config import parse_seeds
from wallfollow.experiments.testset import write_test_set
from wallfollow.sim.floorplan import generate
from wallfollow.sim.floorplan_io import write_floorplan


def run(args: argparse.Namespace) -> int:
    if args.test_set:
        paths = write_test_set(args.out)
    else:
        seeds = parse_seeds(args.seeds)
        paths = [write_floorplan(generate(np.random.default_rng(s)), args.out, f"gen-{s}") for s in seeds]
    for path in paths:
        print(path)
    return EXIT_OK
