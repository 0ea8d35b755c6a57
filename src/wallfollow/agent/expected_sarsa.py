"""One-step expected Sarsa (van Seijen et al. 2009): the target averages Q(s', .) over the policy."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from wallfollow.agent import _kernels
from wallfollow.agent.base import FloatArray, IndexArray, check_step


class ExpectedSarsa:
    """L independent one-step expected Sarsa learners; Q(s, a) initialised to 0.

        delta = r + gamma sum_a pi(a | s') Q(s', a) - Q(s, a)     (r if s' is terminal)

    with pi the epsilon-greedy behaviour policy (``EpsilonGreedyBehaviour``: ties
    among maxima share 1 - epsilon) at each learner's own epsilon, so the target does not depend on which
    a' was drawn: less variance than Sarsa for the same policy.

    Args:
        n_learners: how many independent tables.
        n_states: number of states.
        n_actions: number of actions.
        alpha: step size.
        gamma: discount.
    """

    def __init__(self, n_learners: int, n_states: int, n_actions: int, alpha: float, gamma: float) -> None:
        self.alpha, self.gamma = alpha, gamma
        shape = (n_learners, n_states, n_actions)
        self.q: FloatArray = np.zeros(shape)
        self.visits: NDArray[np.int64] = np.zeros(shape, dtype=np.int64)

    def begin_episode(self, learners: IndexArray) -> None:
        """Nothing: a one-step learner keeps no per-episode state."""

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
        """One expected Sarsa step per learner (``a2`` is not used); returns the TD errors delta."""
        check_step(learners, s, a, r, s2, a2, terminal, epsilon)
        delta = np.empty(learners.size)
        _kernels.expected_sarsa(
            self.q, self.visits, learners, s, a, r, s2, terminal, epsilon, self.alpha, self.gamma, delta
        )
        return delta
