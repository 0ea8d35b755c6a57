"""How many training seeds learn a clean wall follower: the measurement behind the `robust` config.

For each seed: train the config's full curriculum, then run the greedy policy in `small_room` for 120 s
from 10 seeded start poses; a seed passes when at least 8 runs reach the time cap (a stall and a lost wall
both fail) and the reward region reads GOOD for at least 70% of all states (`metrics.clean_follower`).
Also prints the mean greedy episode length and survival time (to a stall or to where the wall was lost) of
the trained policy and of the untrained (all-zero Q) policy from the same starts, and how many seeds survive
at least 3x as long as the untrained policy.

    python tools/seed_share.py --config paper --seeds 20 [--set agent.gamma=0.9 ...]
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

from wallfollow.agent.policy import GreedyPolicy
from wallfollow.config_io import apply_overrides, load_config
from wallfollow.run.evaluate import evaluate_policy
from wallfollow.run.metrics import clean_follower
from wallfollow.run.train import train_many


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--config", default="paper")
    parser.add_argument("--seeds", type=int, default=20)
    parser.add_argument("--first-seed", type=int, default=0)
    parser.add_argument("--set", action="append", default=[])
    args = parser.parse_args()
    base = apply_overrides(load_config(args.config), args.set)
    rows = []
    t0 = time.perf_counter()
    seeds = range(args.first_seed, args.first_seed + args.seeds)
    cfgs = [apply_overrides(base, [f"seed={seed}"]) for seed in seeds]
    results = train_many(cfgs)  # in lockstep; each seed's result is that of training it alone
    for seed, cfg, result in zip(seeds, cfgs, results, strict=True):
        trained = evaluate_policy(cfg, GreedyPolicy(result.q), "small_room", 10, 120.0, seed=seed)
        zero_q = GreedyPolicy(np.zeros_like(result.q))
        untrained = evaluate_policy(cfg, zero_q, "small_room", 10, 120.0, seed=seed)
        states = np.concatenate([r.reward_region_good for r in trained])
        rows.append(
            {
                "seed": seed,
                "clean": clean_follower(trained),
                "no_stall_runs": sum(r.end != "stall" for r in trained),
                "capped_runs": sum(r.end == "time" for r in trained),
                "good_fraction": round(float(states.mean()), 3),
                "mean_episode_s": round(float(np.mean([r.sim_s for r in trained])), 2),
                "untrained_mean_episode_s": round(float(np.mean([r.sim_s for r in untrained])), 2),
                "survival_s": round(float(np.mean([r.survival_s for r in trained])), 2),
                "untrained_survival_s": round(float(np.mean([r.survival_s for r in untrained])), 2),
                "states": result.states,
            }
        )
        print(json.dumps(rows[-1]), flush=True)
    clean = sum(r["clean"] for r in rows)
    learned = sum(r["survival_s"] >= 3.0 * r["untrained_survival_s"] for r in rows)
    print(
        f"{args.config} {' '.join(args.set)}: {clean}/{len(rows)} seeds clean; "
        f"{learned}/{len(rows)} survive >= 3x the all-zero Q policy; {time.perf_counter() - t0:.0f} s"
    )


if __name__ == "__main__":
    main()
