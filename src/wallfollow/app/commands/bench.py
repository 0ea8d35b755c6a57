"""``wallfollow bench``: the simulator's throughput, then many learners training in lockstep."""

from __future__ import annotations

import argparse
import json

from wallfollow.app.bench import format_bench, run_bench
from wallfollow.app.bench_learning import run_learning_bench
from wallfollow.app.commands import EXIT_OK


def run(args: argparse.Namespace) -> int:
    result = run_bench(rounds=args.rounds, seed=args.seed, n_poses=args.n_poses, duration_s=args.duration_s)
    learning = run_learning_bench(args.learners, args.learning_rounds)
    result.update({k: v for k, v in learning.items() if k.startswith("learners")})
    result["meta"]["learning"] = {k: v for k, v in learning.items() if not k.startswith("learners")}
    print(json.dumps(result, indent=2) if args.json else format_bench(result))
    return EXIT_OK
