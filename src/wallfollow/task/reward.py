"""The paper's reward (eq. 3) as a lookup table over (state, action, reward region GOOD before)."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from wallfollow.config import RewardConfig
from wallfollow.task.encoding import GOOD, LOW, StateEncoder

FORWARD, LEFT, RIGHT = 0, 1, 2
ACTION_NAMES = ("forward", "left", "right")  # the paper's three; extra actions follow (action_name)


def action_name(action: int) -> str:
    """``forward``, ``left``, ``right``, then ``arc``, ``arc2``, ... for the extra actions of
    ``actions.extra_mps`` (their speeds are in the config)."""
    if action < len(ACTION_NAMES):
        return ACTION_NAMES[action]
    return "arc" if action == len(ACTION_NAMES) else f"arc{action - len(ACTION_NAMES) + 1}"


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

    An extra action (``actions.extra_mps``, index 3 and up) earns what a turn earns: eq. 3 pays +2 for
    driving straight along the wall in the band, and an arc inside the band curves into the wall (a 0.3 m/s,
    30 deg/s arc has a 0.57 m radius, less than the 0.75 m wall distance). Paid like a turn, the arc is
    worth taking for where it leads (back to a lost wall), never for itself while the wall is in the band.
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
    """``table[s, a, was_good]`` for a robot that did not stall (a stall always earns ``cfg.stall``);
    actions 3 and up are extra actions, rewarded as turns."""
    table = np.empty((encoder.n_states, n_actions, 2))
    for s in range(encoder.n_states):
        classes = encoder.decode(s)
        for a in range(n_actions):
            for was_good in (0, 1):
                table[s, a, was_good] = reward(cfg, classes, encoder.reward_region, a, bool(was_good), False)
    return table
