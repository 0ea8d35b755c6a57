"""The seam between learning and evaluation: anything that picks an action for a state."""

from __future__ import annotations

from typing import Protocol

import numpy as np
from numpy.typing import NDArray


class Policy(Protocol):
    """Anything with ``act`` can be evaluated."""

    def act(self, state: int, rng: np.random.Generator) -> int:
        """The action for ``state``; ``rng`` breaks ties and explores."""
        ...


def greedy_action(row: NDArray[np.float64], rng: np.random.Generator) -> int:
    """argmax of one Q row, ties broken uniformly at random (the rng is drawn only on a tie)."""
    values = row.tolist()
    best = max(values)
    ties = [a for a, v in enumerate(values) if v == best]
    if len(ties) == 1:
        return ties[0]
    return ties[int(rng.integers(len(ties)))]


class GreedyPolicy:
    """Greedy in a fixed Q table, as the paper tests its learned policy."""

    def __init__(self, q: NDArray[np.float64]) -> None:
        self.q = q

    def act(self, state: int, rng: np.random.Generator) -> int:
        return greedy_action(self.q[state], rng)


class EpsilonGreedyPolicy:
    """With probability epsilon a uniformly random action, else greedy with random tie-breaks."""

    def __init__(self, q: NDArray[np.float64], epsilon: float) -> None:
        self.q = q
        self.epsilon = epsilon

    def act(self, state: int, rng: np.random.Generator) -> int:
        if self.epsilon > 0.0 and rng.random() < self.epsilon:
            return int(rng.integers(self.q.shape[1]))
        return greedy_action(self.q[state], rng)
