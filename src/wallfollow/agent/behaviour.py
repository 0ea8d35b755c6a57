"""The behaviour policy of batched training: epsilon-greedy from uniforms each learner draws ahead.

Every step a learner uses exactly two uniforms, ``u[0]`` to decide whether to explore and ``u[1]`` to pick
the random action or the tie-break among equal maxima. Drawing them in blocks of ``BLOCK`` steps from the
learner's own Generator lets one compiled call choose the actions of all learners, and keeps each
learner's stream independent of the others. A new block is drawn at every episode start (the rest of the
old one is dropped), so at an episode boundary the Generator alone is the whole random state. The compiled
episodes of ``run/`` read the same ``uniforms`` and advance ``used``, and return to Python for a refill.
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
        self.uniforms = np.zeros((n_learners, block, 2))  # each learner's current block
        self.used = np.full(n_learners, block, dtype=np.int64)  # pairs of it used; ``block``: none left
        self.block = block

    def restart(self, learners: NDArray[np.int64]) -> None:
        """Episode start: the next action of these learners opens a fresh block."""
        self.used[learners] = self.block

    def refill(self, learner: int, rng: np.random.Generator) -> None:
        """Draw learner ``learner``'s next block from its generator (when its block is used up)."""
        rng.random(out=self.uniforms[learner])  # the values of rng.random((block, 2)), in place
        self.used[learner] = 0

    def act(
        self,
        q: NDArray[np.float64],
        learners: NDArray[np.int64],
        states: NDArray[np.int64],
        epsilon: NDArray[np.float64],
        rngs: Sequence[np.random.Generator],
    ) -> NDArray[np.int64]:
        """Actions (k,) of ``learners`` in ``states`` on their tables ``q[learners]`` (q is (L, S, A))."""
        if q.ndim != 3 or q.shape[0] != self.used.size:
            raise ValueError(f"q must be (learners={self.used.size}, states, actions), got {q.shape}")
        out = np.empty(learners.size, dtype=np.int64)
        if _kernels.epsilon_greedy(q, learners, states, epsilon, self.uniforms, self.used, out):
            rows = np.flatnonzero(out < 0)
            for i in learners[rows].tolist():
                self.refill(i, rngs[i])
            sub = np.empty(rows.size, dtype=np.int64)
            _kernels.epsilon_greedy(
                q, learners[rows], states[rows], epsilon[rows], self.uniforms, self.used, sub
            )
            out[rows] = sub
        return out
