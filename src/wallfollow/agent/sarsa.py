"""Tabular Sarsa(lambda) with eligibility traces, as Sutton and Barto write it (backward view)."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from wallfollow.agent import _kernels
from wallfollow.agent.base import FloatArray, IndexArray, check_step
from wallfollow.agent.traces import check_trace_kind, trace_code


class SarsaLambda:
    """L independent Sarsa(lambda) learners: Q(s, a) initialised to 0, traces reset at every episode.

    Replacing traces are the default: with the paper's 81 coarse states the robot sits in one state for
    many steps, and accumulating traces then grow past 1 and over-credit that state (Singh and Sutton,
    1996). Accumulating and dutch traces are available for comparison.

    Args:
        n_learners: how many independent tables.
        n_states: number of states.
        n_actions: number of actions.
        alpha: step size.
        gamma: discount.
        lam: trace decay lambda.
        trace: ``"replacing"`` (e(s, a) = 1), ``"accumulating"`` (e(s, a) += 1) or ``"dutch"``
            (e(s, a) = (1 - alpha) e(s, a) + 1).
    """

    def __init__(
        self,
        n_learners: int,
        n_states: int,
        n_actions: int,
        alpha: float,
        gamma: float,
        lam: float,
        trace: str = "replacing",
    ) -> None:
        check_trace_kind(trace)
        self.alpha, self.gamma, self.lam, self.trace = alpha, gamma, lam, trace
        shape = (n_learners, n_states, n_actions)
        self.q: FloatArray = np.zeros(shape)
        self.traces: FloatArray = np.zeros(shape)
        self.visits: NDArray[np.int64] = np.zeros(shape, dtype=np.int64)
        self._decay = gamma * lam

    def begin_episode(self, learners: IndexArray) -> None:
        """Traces <- 0."""
        self.traces[learners] = 0.0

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
        """One backward-view Sarsa(lambda) step per learner; returns the TD errors delta."""
        check_step(learners, s, a, r, s2, a2, terminal, epsilon)
        delta = np.empty(learners.size)
        _kernels.sarsa_lambda(
            self.q, self.traces, self.visits, learners, s, a, r, s2, a2, terminal, self.alpha, self.gamma,
            self._decay, trace_code(self.trace), delta,
        )  # fmt: skip
        return delta
