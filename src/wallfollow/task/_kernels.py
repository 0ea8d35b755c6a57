"""The task's numba kernel: the paper's episode rules (state, eq. 3 reward, lost wall, time cap) for a batch
of robots. Arithmetic only; ``task/task.py`` documents the rules, validates and allocates. Compiled with
bounds checks."""

from __future__ import annotations

import math

import numpy as np
from numba import njit

# --- the learning step: the task's rules and the behaviour policy, for a batch of robots/learners -------
# Arithmetic on the task's and learners' arrays; the rules themselves are documented in task.py and
# agent/behaviour.py, whose wrappers validate and allocate.


@njit(cache=True, boundscheck=True)
def task_rules(
    robots: np.ndarray,
    classes: np.ndarray,
    stalled: np.ndarray,
    actions: np.ndarray,
    powers: np.ndarray,
    reward_classes: np.ndarray,
    rewards: np.ndarray,
    stall_reward: float,
    good: int,
    high: int,
    lost_states: int,
    max_states: int,
    poses: np.ndarray,
    was_good: np.ndarray,
    high_run: np.ndarray,
    steps: np.ndarray,
    states: np.ndarray,
    xy: np.ndarray,
    distance_m: np.ndarray,
    out_states: np.ndarray,
    out_rewards: np.ndarray,
    out_ends: np.ndarray,
    out_terminated: np.ndarray,
) -> int:
    """For robot ``robots[j]`` after a step: its state from its region classes, reward (eq. 3 table
    ``rewards[s2, a, was_good]``, or the stall reward), run of HIGH readings, step count, distance
    travelled, and end code (0 running, 1 stall, 2 lost wall, 3 time cap; stall and lost wall terminate)
    into row j of the outputs. Returns how many episodes ended."""
    ended = 0
    for j in range(robots.shape[0]):
        n = robots[j]
        s2 = 0
        for r in range(classes.shape[1]):
            s2 += classes[n, r] * powers[r]
        a = actions[j]
        out_rewards[j] = stall_reward if stalled[n] else rewards[s2, a, 1 if was_good[n] else 0]
        rc = reward_classes[s2]
        was_good[n] = rc == good
        high_run[n] = high_run[n] + 1 if rc == high else 0
        steps[n] += 1
        states[n] = s2
        out_states[j] = s2
        dx, dy = poses[n, 0] - xy[n, 0], poses[n, 1] - xy[n, 1]
        distance_m[n] += math.sqrt(dx * dx + dy * dy)
        xy[n, 0], xy[n, 1] = poses[n, 0], poses[n, 1]
        out_terminated[j] = stalled[n] or high_run[n] >= lost_states
        if stalled[n]:
            out_ends[j] = 1
        elif high_run[n] >= lost_states:
            out_ends[j] = 2
        elif steps[n] >= max_states:
            out_ends[j] = 3
        else:
            out_ends[j] = 0
        ended += out_ends[j] != 0
    return ended
