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


def _assert_clean(cfg: Config, q: np.ndarray, seed: int, when: str) -> None:
    """Greedy for 120 s from 10 seeded starts: >= 8 runs reach the cap (no stall, no lost wall), the
    reward region GOOD >= 70% of states."""
    rollouts = evaluate_policy(cfg, GreedyPolicy(q), "small_room", episodes=10, max_s=120.0, seed=seed)
    capped = sum(r.end == "time" for r in rollouts)
    good = float(np.concatenate([r.reward_region_good for r in rollouts]).mean())
    assert clean_follower(rollouts), f"seed {seed} {when}: {capped}/10 runs to the cap, GOOD {good:.0%}"


@pytest.mark.slow
@pytest.mark.parametrize("seed", SEEDS)
def test_robust_learns_a_clean_wall_follower_in_stage_1(seed: int) -> None:
    """After stage 1 (600 small-room episodes) every seed is a clean follower in the small room."""
    cfg, result = _trained("robust")[seed]
    _assert_clean(cfg, result.snapshots[cfg.stages[0].episodes], seed, "after stage 1")


FORGETS = pytest.mark.xfail(
    strict=True,
    reason="measured not to hold (issue 15): robust seed 0 runs to the cap from all 10 starts after stage 1, "
    "but after the 48 greedy office episodes 9 of the 10 lose the wall in the small room (stage 2 forgets); "
    "the criterion counted only stalls before, and called it clean. Strict: should it start to hold, this "
    "fails and the finding must be revisited.",
)


@pytest.mark.slow
@pytest.mark.parametrize("seed", [pytest.param(0, marks=FORGETS), *SEEDS[1:]])
def test_robust_final_policy_is_a_clean_wall_follower(seed: int) -> None:
    """The final policy (after stage 2) too, on every seed but the one measured to forget."""
    cfg, result = _trained("robust")[seed]
    _assert_clean(cfg, result.q, seed, "after stage 2")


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
