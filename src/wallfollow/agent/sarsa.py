"""Tabular Sarsa(lambda) with eligibility traces, as Sutton and Barto write it (backward view)."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from wallfollow.agent.policy import EpsilonGreedyPolicy

TRACE_KINDS = ("replacing", "accumulating")


class SarsaLambda:
    """Q(s, a) initialised to 0, eligibility traces reset at every episode start.

    Replacing traces are the default: with the paper's 81 coarse states the robot sits in one state for
    many steps, and accumulating traces then grow past 1 and over-credit that state (Singh and Sutton,
    1996). Both kinds are available for comparison.

    Args:
        n_states: number of states.
        n_actions: number of actions.
        alpha: step size.
        gamma: discount.
        lam: trace decay lambda.
        trace: ``"replacing"`` (e(s, a) = 1) or ``"accumulating"`` (e(s, a) += 1).
    """

    def __init__(
        self, n_states: int, n_actions: int, alpha: float, gamma: float, lam: float, trace: str = "replacing"
    ) -> None:
        if trace not in TRACE_KINDS:
            raise ValueError(f"trace must be one of {TRACE_KINDS}, got {trace!r}")
        self.alpha, self.gamma, self.lam = alpha, gamma, lam
        self.replacing = trace == "replacing"
        self.q: NDArray[np.float64] = np.zeros((n_states, n_actions))
        self.traces: NDArray[np.float64] = np.zeros((n_states, n_actions))
        self.visits: NDArray[np.int64] = np.zeros((n_states, n_actions), dtype=np.int64)
        self._decay = gamma * lam

    def begin_episode(self) -> None:
        """Traces <- 0."""
        self.traces.fill(0.0)

    def policy(self, epsilon: float) -> EpsilonGreedyPolicy:
        """The epsilon-greedy behaviour policy on the live Q table."""
        return EpsilonGreedyPolicy(self.q, epsilon)

    def update(self, s: int, a: int, r: float, s2: int, a2: int, terminal: bool) -> float:
        """One backward-view Sarsa(lambda) step; returns the TD error delta."""
        target = r if terminal else r + self.gamma * self.q[s2, a2]
        delta = float(target - self.q[s, a])
        self.traces *= self._decay
        if self.replacing:
            self.traces[s, a] = 1.0
        else:
            self.traces[s, a] += 1.0
        self.q += (self.alpha * delta) * self.traces
        self.visits[s, a] += 1
        return delta
