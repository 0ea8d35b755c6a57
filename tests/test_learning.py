"""Does it learn? Full curricula trained in CI, judged by greedy rollouts in the small room."""

from __future__ import annotations

import numpy as np
import pytest

from wallfollow.agent.policy import GreedyPolicy
from wallfollow.config import apply_overrides, load_config
from wallfollow.evaluate import clean_follower, evaluate_policy
from wallfollow.train import train

SEEDS = range(5)


@pytest.mark.slow
@pytest.mark.parametrize("seed", SEEDS)
def test_robust_learns_a_clean_wall_follower(seed: int) -> None:
    """Greedy for 120 s from 10 seeded starts: no stall in >= 8, the reward region GOOD >= 70% of states."""
    cfg = apply_overrides(load_config("robust"), [f"seed={seed}"])
    result = train(cfg)
    rollouts = evaluate_policy(cfg, GreedyPolicy(result.q), "small_room", episodes=10, max_s=120.0, seed=seed)
    no_stall = sum(r.end != "stall" for r in rollouts)
    good = float(np.concatenate([r.reward_region_good for r in rollouts]).mean())
    assert clean_follower(rollouts), f"seed {seed}: {no_stall}/10 runs without a stall, GOOD {good:.0%}"
