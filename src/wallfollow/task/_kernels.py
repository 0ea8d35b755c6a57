"""The task's numba kernels: the paper's episode rules (state, eq. 3 reward, lost wall, time cap).

Arithmetic only; ``task/task.py`` documents the rules, validates and allocates. Compiled with bounds
checks, the per-robot ones without numba's runtime. :func:`rule_one` (a step) and :func:`begin_one` (an
episode's start) are called both by the batched :func:`task_rules` and :func:`begin_tracks` here and by the
compiled episodes of ``run/_kernels.py``, so the rules exist once.

``rules`` = (powers, reward_classes, rewards, stall_reward, good, high, lost_states, max_states, held,
between): the encoder's digit weights 3**i, the reward region's class of every state, the eq. 3 table
``rewards[s2, a, was_good]``, the stall reward, the GOOD and HIGH class codes, the HIGH readings in a
row that lose the wall and the states that cap an episode, and the column of the classes (the sonar's with
hysteresis; -1: none) whose class ``between`` keeps the digit of the robot's last state (CLEAR, 0, at an
episode's start). ``tracks`` = (was_good, high_run, steps, states, xy, distance_m): each robot's episode so
far, updated in place.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any, TypeVar, cast

import numpy as np
from numba import njit

_F = TypeVar("_F", bound=Callable[..., Any])


# Compile-time options of every kernel here: numba's on-disk cache, bounds checks, and no C-callable
# wrapper (nothing takes a kernel's address; numba builds one per compiled function unless told not to).
_OPTIONS: dict[str, Any] = {"cache": True, "boundscheck": True, "no_cfunc_wrapper": True}


def _compiled(fn: _F, **options: Any) -> _F:
    """``njit`` with the options above and ``options``."""
    chosen: dict[str, Any] = {**_OPTIONS, **options}
    return cast(_F, njit(**chosen)(fn))


def _inner(fn: _F) -> _F:
    """``njit`` for the per-robot rules, which allocate nothing and only compiled code calls: without
    numba's runtime (option ``_nrt``; no reference counts) and without the wrapper for calls from Python
    (its unboxing of every argument costs compile time and nothing else)."""
    return _compiled(fn, _nrt=False, no_cpython_wrapper=True)


RUNNING, STALL, LOST_WALL, TIME = 0, 1, 2, 3  # end codes; stall and lost wall terminate, time truncates


@_inner
def rule_one(
    n: int,
    a: int,
    classes: np.ndarray,
    stalled: np.ndarray,
    poses: np.ndarray,
    rules: tuple[Any, ...],
    tracks: tuple[Any, ...],
) -> tuple[int, float, int]:
    """Robot n after a step with action a: (state from its region classes, reward, end code), and its
    tracks advanced (reward region GOOD, run of HIGH readings, step count, state, distance travelled)."""
    powers, reward_classes, rewards, stall_reward, good, high, lost_states, max_states, held, between = rules
    was_good, high_run, steps, states, xy, distance_m = tracks
    s2 = 0  # sum_r class_r * powers[r]; a held column reading ``between`` keeps the last state's digit
    for r in range(classes.shape[1]):
        c = classes[n, r]
        if r == held and c == between:  # a Schmitt trigger, its memory the state
            c = (states[n] // powers[r]) % 3
        s2 += c * powers[r]
    reward = stall_reward if stalled[n] else rewards[s2, a, 1 if was_good[n] else 0]
    rc = reward_classes[s2]
    was_good[n] = rc == good
    high_run[n] = high_run[n] + 1 if rc == high else 0
    steps[n] += 1
    states[n] = s2
    dx, dy = poses[n, 0] - xy[n, 0], poses[n, 1] - xy[n, 1]
    distance_m[n] += math.sqrt(dx * dx + dy * dy)
    xy[n, 0], xy[n, 1] = poses[n, 0], poses[n, 1]
    if stalled[n]:
        end = STALL
    elif high_run[n] >= lost_states:
        end = LOST_WALL
    elif steps[n] >= max_states:
        end = TIME
    else:
        end = RUNNING
    return s2, reward, end


@_compiled
def task_rules(
    robots: np.ndarray,
    actions: np.ndarray,
    classes: np.ndarray,
    stalled: np.ndarray,
    poses: np.ndarray,
    rules: tuple[Any, ...],
    tracks: tuple[Any, ...],
    out_states: np.ndarray,
    out_rewards: np.ndarray,
    out_ends: np.ndarray,
) -> int:
    """:func:`rule_one` for robot ``robots[j]`` with action ``actions[j]`` into row j of the outputs;
    returns how many episodes ended."""
    ended = 0
    for j in range(robots.shape[0]):
        s2, reward, end = rule_one(robots[j], actions[j], classes, stalled, poses, rules, tracks)
        out_states[j], out_rewards[j], out_ends[j] = s2, reward, end
        ended += end != RUNNING
    return ended


@_inner
def begin_one(
    n: int, classes: np.ndarray, poses: np.ndarray, rules: tuple[Any, ...], tracks: tuple[Any, ...]
) -> int:
    """Robot n at the start of an episode, sensed into ``classes[n]`` at ``poses[n]``: its first state (a
    held column reading ``between`` counts as 0), and its tracks reset (no steps, no distance, the reward
    region GOOD or not, no run of HIGH)."""
    powers, reward_classes, good = rules[0], rules[1], rules[4]
    was_good, high_run, steps, states, xy, distance_m = tracks
    held, between = rules[8], rules[9]
    s = 0  # as rule_one's, a held column reading ``between`` counting as 0: nothing of the last episode
    for r in range(classes.shape[1]):
        if not (r == held and classes[n, r] == between):
            s += classes[n, r] * powers[r]
    states[n] = s
    steps[n] = 0
    distance_m[n] = 0.0
    was_good[n] = reward_classes[s] == good
    high_run[n] = 0
    xy[n, 0], xy[n, 1] = poses[n, 0], poses[n, 1]
    return s


@_compiled
def begin_tracks(
    robots: np.ndarray,
    classes: np.ndarray,
    poses: np.ndarray,
    rules: tuple[Any, ...],
    tracks: tuple[Any, ...],
) -> None:
    """:func:`begin_one` for every robot of ``robots``."""
    for j in range(robots.shape[0]):
        begin_one(robots[j], classes, poses, rules, tracks)
