"""True online Sarsa(lambda) (van Seijen and Sutton 2014; Sutton and Barto 2018, section 12.8), tabular."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from wallfollow.agent import _kernels
from wallfollow.agent.base import FloatArray, IndexArray, check_step


class TrueOnlineSarsa:
    """L independent true online Sarsa(lambda) learners; Q(s, a) initialised to 0.

    Sutton and Barto's algorithm with one-hot features x(s, a), so w is the table Q and z the traces:

        delta = R + gamma Q' - Q                     Q = Q(S, A), Q' = Q(S', A') (0 if S' is terminal)
        z     = gamma lambda z + (1 - alpha gamma lambda z(S, A)) x(S, A)
        Q     = Q + alpha (delta + Q - Q_old) z - alpha (Q - Q_old) x(S, A)
        Q_old = Q'

    with z(S, A) in the dutch term taken *before* the decay. Entry-wise that is the dutch trace after
    the decay, (1 - alpha) gamma lambda z(S, A) + 1, which is how it is computed. It updates towards the
    online lambda-return exactly; with lambda = 0 it is one-step Sarsa. z and Q_old are per episode.

    Args:
        n_learners: how many independent tables.
        n_states: number of states.
        n_actions: number of actions.
        alpha: step size.
        gamma: discount.
        lam: trace decay lambda.
    """

    def __init__(
        self, n_learners: int, n_states: int, n_actions: int, alpha: float, gamma: float, lam: float
    ) -> None:
        self.alpha, self.gamma, self.lam = alpha, gamma, lam
        shape = (n_learners, n_states, n_actions)
        self.q: FloatArray = np.zeros(shape)
        self.traces: FloatArray = np.zeros(shape)
        self.q_old: FloatArray = np.zeros(n_learners)  # Q(S', A') of each learner's previous step
        self.visits: NDArray[np.int64] = np.zeros(shape, dtype=np.int64)
        self._decay = gamma * lam

    def begin_episode(self, learners: IndexArray) -> None:
        """Traces <- 0 and Q_old <- 0."""
        self.traces[learners] = 0.0
        self.q_old[learners] = 0.0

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
        """One true online Sarsa(lambda) step per learner; returns the TD errors delta."""
        check_step(learners, s, a, r, s2, a2, terminal, epsilon)
        delta = np.empty(learners.size)
        _kernels.true_online_sarsa(
            self.q, self.traces, self.q_old, self.visits, learners, s, a, r, s2, a2, terminal, self.alpha,
            self.gamma, self._decay, delta,
        )  # fmt: skip
        return delta
