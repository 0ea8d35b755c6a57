"""The behaviour policy of batched training: epsilon-greedy from uniforms each learner draws ahead.

Every step a learner uses exactly two uniforms, ``u[0]`` to decide whether to explore and ``u[1]`` to pick
the random action or the tie-break among equal maxima. Drawing them in blocks of ``BLOCK`` steps from the
learner's own Generator lets one compiled call choose the actions of all learners, and keeps each
learner's stream independent of the others. A new block is drawn at every episode start (the rest of the
old one is dropped), so at an episode boundary the Generator alone is the whole random state.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

from wallfollow.agent import _kernels

BLOCK = 64  # steps per block of uniforms


class EpsilonGreedyBehaviour:
    """Epsilon-greedy action choice for L learners (ties broken uniformly at random)."""

    def __init__(self, n_learners: int, block: int = BLOCK) -> None:
        self._uniforms = np.zeros((n_learners, block, 2))
        self._used = np.full(n_learners, block, dtype=np.int64)
        self._block = block

    def restart(self, learners: NDArray[np.int64]) -> None:
        """Episode start: the next action of these learners opens a fresh block."""
        self._used[learners] = self._block

    def act(
        self,
        q: NDArray[np.float64],
        learners: NDArray[np.int64],
        states: NDArray[np.int64],
        epsilon: NDArray[np.float64],
        rngs: Sequence[np.random.Generator],
    ) -> NDArray[np.int64]:
        """Actions (k,) of ``learners`` in ``states`` on their tables ``q[learners]`` (q is (L, S, A))."""
        if q.ndim != 3 or q.shape[0] != self._used.size:
            raise ValueError(f"q must be (learners={self._used.size}, states, actions), got {q.shape}")
        out = np.empty(learners.size, dtype=np.int64)
        if _kernels.epsilon_greedy(q, learners, states, epsilon, self._uniforms, self._used, out):
            rows = np.flatnonzero(out < 0)
            for i in learners[rows].tolist():
                self._uniforms[i] = rngs[i].random((self._block, 2))
                self._used[i] = 0
            sub = np.empty(rows.size, dtype=np.int64)
            _kernels.epsilon_greedy(
                q, learners[rows], states[rows], epsilon[rows], self._uniforms, self._used, sub
            )
            out[rows] = sub
        return out
