"""The paper's reward (eq. 3) as a lookup table over (state, action, reward region GOOD before)."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from wallfollow.config import RewardConfig
from wallfollow.task.encoding import GOOD, LOW, StateEncoder

FORWARD, LEFT, RIGHT = 0, 1, 2
ACTION_NAMES = ("forward", "left", "right")


def reward(
    cfg: RewardConfig,
    classes: tuple[int, ...],
    reward_region: int,
    action: int,
    was_good: bool,
    stalled: bool,
) -> float:
    """Eq. 3, first matching row wins.

    -10 if stalled; -1 if any region is LOW; +2 if the reward region is GOOD and the action was forward;
    +0.25 if the reward region is GOOD (0 for a turn under ``no_turn_reward``); -1 if the reward region was
    GOOD in the previous state and is not now; 0 otherwise.
    """
    if stalled:
        return cfg.stall
    if LOW in classes:
        return cfg.low
    good = classes[reward_region] == GOOD
    if good and action == FORWARD:
        return cfg.good_forward
    if good:
        return 0.0 if cfg.variant == "no_turn_reward" else cfg.good
    if was_good:
        return cfg.left_region
    return 0.0


def reward_table(cfg: RewardConfig, encoder: StateEncoder, n_actions: int = 3) -> NDArray[np.float64]:
    """``table[s, a, was_good]`` for a robot that did not stall (a stall always earns ``cfg.stall``)."""
    table = np.empty((encoder.n_states, n_actions, 2))
    for s in range(encoder.n_states):
        classes = encoder.decode(s)
        for a in range(n_actions):
            for was_good in (0, 1):
                table[s, a, was_good] = reward(cfg, classes, encoder.reward_region, a, bool(was_good), False)
    return table
