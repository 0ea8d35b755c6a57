"""Does it learn? Full curricula trained in CI (the five seeds of a config in lockstep), judged by greedy
rollouts in the small room."""

from __future__ import annotations

from functools import cache

import numpy as np
import pytest

from wallfollow.agent.policy import GreedyPolicy
from wallfollow.config import Config
from wallfollow.config_io import apply_overrides, load_config
from wallfollow.run.evaluate import evaluate_policy
from wallfollow.run.metrics import clean_follower
from wallfollow.run.train import TrainResult, train_many

SEEDS = range(5)


@cache
def _trained(config: str) -> tuple[tuple[Config, TrainResult], ...]:
    cfgs = [apply_overrides(load_config(config), [f"seed={seed}"]) for seed in SEEDS]
    return tuple(zip(cfgs, train_many(cfgs), strict=True))


@pytest.mark.slow
@pytest.mark.parametrize("seed", SEEDS)
def test_robust_learns_a_clean_wall_follower(seed: int) -> None:
    """Greedy for 120 s from 10 seeded starts: no stall in >= 8, the reward region GOOD >= 70% of states."""
    cfg, result = _trained("robust")[seed]
    rollouts = evaluate_policy(cfg, GreedyPolicy(result.q), "small_room", episodes=10, max_s=120.0, seed=seed)
    no_stall = sum(r.end != "stall" for r in rollouts)
    good = float(np.concatenate([r.reward_region_good for r in rollouts]).mean())
    assert clean_follower(rollouts), f"seed {seed}: {no_stall}/10 runs without a stall, GOOD {good:.0%}"


@pytest.mark.slow
@pytest.mark.xfail(
    strict=True,
    reason="measured not to hold (issue 3): with the paper's gamma = 0.1 the values are one-step rewards, "
    "so where the reward region is GOOD 'forward' (+2) always beats turning back towards a receding wall "
    "(+0.25) and the robot drives off it, and in corners every action is worth about -1.11, so left and "
    "right alternate until the turns' forward creep stalls it. 7/20 seeds reach 3x (tools/seed_share.py). "
    "Strict: should it start to hold, this fails and the finding must be revisited.",
)
def test_paper_survives_three_times_longer_than_untrained_on_every_seed() -> None:
    """The issue's criterion for the paper config, exactly: for each of 5 seeds, the trained greedy policy's
    mean survival in small_room (10 starts, 120 s) is at least 3x that of the all-zero Q policy."""
    ratios = []
    for seed, (cfg, result) in zip(SEEDS, _trained("paper"), strict=True):
        trained = evaluate_policy(cfg, GreedyPolicy(result.q), "small_room", 10, 120.0, seed=seed)
        untrained = evaluate_policy(
            cfg, GreedyPolicy(np.zeros_like(result.q)), "small_room", 10, 120.0, seed=seed
        )
        ratios.append(np.mean([r.survival_s for r in trained]) / np.mean([r.survival_s for r in untrained]))
    assert min(ratios) >= 3.0, f"survival ratios of seeds 0-4: {[round(float(r), 2) for r in ratios]}"
