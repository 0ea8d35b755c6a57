"""Off-policy control towards the greedy policy: one-step Q-learning and Watkins's Q(lambda)."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from wallfollow.agent import _kernels
from wallfollow.agent.base import FloatArray, IndexArray, check_step
from wallfollow.agent.traces import check_trace_kind, trace_code


class QLearning:
    """L independent one-step Q-learners (Watkins 1989): Q(s, a) += alpha (r + gamma max Q(s', .) - Q(s, a)).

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
        """One Q-learning step per learner (``a2`` is not used); returns the TD errors delta."""
        check_step(learners, s, a, r, s2, a2, terminal, epsilon)
        delta = np.empty(learners.size)
        _kernels.q_learning(
            self.q, self.visits, learners, s, a, r, s2, terminal, self.alpha, self.gamma, delta
        )
        return delta


class WatkinsQ:
    """L independent Watkins's Q(lambda) learners (Sutton and Barto 1998, section 7.6).

    Traces credit earlier pairs with the TD error towards max_a Q(s', a), but only while the behaviour
    policy acts greedily: when a' is not greedy in s' the traces are cut to 0, since the greedy policy's
    return no longer follows from there. Greedy means Q(s', a') equals the row maximum before this step's
    update, so a random pick among tied maxima does not cut.

        delta = r + gamma max_a Q(s', a) - Q(s, a)     (r if s' is terminal)
        mark e(s, a);  Q += alpha delta e;  e <- gamma lambda e if a' is greedy in s', else 0

    Args:
        n_learners: how many independent tables.
        n_states: number of states.
        n_actions: number of actions.
        alpha: step size.
        gamma: discount.
        lam: trace decay lambda.
        trace: how a visit marks e(s, a): ``"replacing"``, ``"accumulating"`` or ``"dutch"``.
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
        """One Watkins Q(lambda) step per learner; returns the TD errors delta."""
        check_step(learners, s, a, r, s2, a2, terminal, epsilon)
        delta = np.empty(learners.size)
        _kernels.watkins_q(
            self.q, self.traces, self.visits, learners, s, a, r, s2, a2, terminal, self.alpha, self.gamma,
            self._decay, trace_code(self.trace), delta,
        )  # fmt: skip
        return delta
