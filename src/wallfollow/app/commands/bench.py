"""``wallfollow bench``: the simulator's throughput, then many learners training in lockstep; progress
on stderr (the figures alone on stdout)."""

from __future__ import annotations

import argparse
import json
import sys

from tqdm import tqdm

from wallfollow.app.bench import BENCH_WORLDS, bench_steps, format_bench, run_bench
from wallfollow.app.bench_learning import run_learning_bench
from wallfollow.app.commands import EXIT_OK


def run(args: argparse.Namespace) -> int:
    total = bench_steps(len(BENCH_WORLDS), args.rounds) + 1 + args.learning_rounds
    form = "bench: {n}/{total} measurements [{elapsed}<{remaining}] {desc}"
    with tqdm(total=total, desc="setting up", disable=args.quiet, file=sys.stderr, mininterval=0.2,
              bar_format=form) as bar:  # fmt: skip

        def progress(done: str) -> None:
            bar.set_description_str(done, refresh=False)
            bar.update(1)

        result = run_bench(
            rounds=args.rounds, seed=args.seed, n_poses=args.n_poses, duration_s=args.duration_s,
            progress=progress,
        )  # fmt: skip
        learning = run_learning_bench(args.learners, args.learning_rounds, progress=progress)
    result.update({k: v for k, v in learning.items() if k.startswith("learners")})
    result["meta"]["learning"] = {k: v for k, v in learning.items() if not k.startswith("learners")}
    print(json.dumps(result, indent=2) if args.json else format_bench(result))
    return EXIT_OK
