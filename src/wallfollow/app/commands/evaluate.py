"""``wallfollow evaluate``: greedy rollouts of a run's final Q (or a Q ``.npz``) from seeded start poses."""

from __future__ import annotations

import argparse
import json
import sys

from wallfollow.agent.policy import GreedyPolicy
from wallfollow.app.commands import EXIT_OK
from wallfollow.run.bag_writer import check_new_bag, write_rollout_bag
from wallfollow.run.evaluate import evaluate_policy
from wallfollow.run.runs import load_policy


def run(args: argparse.Namespace) -> int:
    cfg, q, q_path = load_policy(args.source, args.config)
    if args.bag is not None:
        check_new_bag(args.bag)  # before the rollouts, not after
    rollouts = evaluate_policy(cfg, GreedyPolicy(q), args.world, args.episodes, args.max_s, args.seed)
    episodes = [{"sim_s": r.sim_s, "distance_m": r.distance_m, "end": r.end} for r in rollouts]
    if args.json:
        print(json.dumps({"q": str(q_path), "world": args.world, "episodes": episodes}, indent=2))
    else:
        print(f"{q_path} in {args.world}, {len(episodes)} greedy episodes of at most {args.max_s:g} s")
        for i, e in enumerate(episodes):
            print(f"  {i:3d}  {e['sim_s']:7.2f} s  {e['distance_m']:7.2f} m  {e['end']}")
    if args.bag is not None:
        bag = write_rollout_bag(args.bag, cfg, args.world, rollouts)
        print(f"wrote {bag.path}: {bag.describe()}", file=sys.stderr if args.json else sys.stdout)
    return EXIT_OK
