"""What every learner offers the training loop: batched tables and one update per step.

A learner holds L independent tables, Q of shape (L, states, actions), one per training seed. The loop
addresses learners by sorted int64 index arrays; learner i's numbers depend only on its own updates, so L
learners stepped together give the same bytes as each stepped alone.
"""

from __future__ import annotations

from typing import Protocol

import numpy as np
from numpy.typing import NDArray

IndexArray = NDArray[np.int64]
FloatArray = NDArray[np.float64]


class Learner(Protocol):
    """A batch of tabular learners."""

    q: FloatArray  # (L, states, actions)
    visits: NDArray[np.int64]  # (L, states, actions): updates of each (s, a)

    def begin_episode(self, learners: IndexArray) -> None:
        """Per-episode state (eligibility traces) of ``learners`` <- 0."""
        ...

    def update(
        self,
        learners: IndexArray,
        s: IndexArray,
        a: IndexArray,
        r: FloatArray,
        s2: IndexArray,
        a2: IndexArray,
        terminal: NDArray[np.bool_],
        epsilon: FloatArray,
    ) -> FloatArray:
        """One step for each of ``learners`` (row j belongs to learner ``learners[j]``): the transition
        (s, a, r, s2), the next action a2 the behaviour policy already chose, whether s2 is terminal, and
        that policy's epsilon (for expected updates). Returns the TD errors."""
        ...


_STEP_NAMES = ("s", "a", "r", "s2", "a2", "terminal", "epsilon")


def check_step(learners: IndexArray, *arrays: NDArray[np.generic]) -> None:
    """Validate one update's arrays (s, a, r, s2, a2, terminal, epsilon) before a compiled kernel indexes
    with them: one row per learner. (The kernels check every index against the table's bounds, and numba
    refuses or converts other dtypes, so no bad index can reach memory.)"""
    shape = learners.shape
    for arr, name in zip(arrays, _STEP_NAMES, strict=True):
        if arr.shape != shape:
            raise ValueError(f"{name} must have one row per learner, shape {shape}, got {arr.shape}")
