"""The shared base of the tabular learners: L tables, their visit counts and per-episode state, one update.

A learner holds L independent tables, Q of shape (L, states, actions), one per training seed. The loop
addresses learners by sorted int64 index arrays; learner i's numbers depend only on its own updates, so L
learners stepped together give the same bytes as each stepped alone. A subclass names its compiled rule
(``code``, one of ``agent/_kernels``' update codes) and documents it; allocation, the episode reset, the
validation of a step and the call of the kernel are written here once.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from wallfollow.agent import _kernels
from wallfollow.agent.traces import trace_keep

IndexArray = NDArray[np.int64]
FloatArray = NDArray[np.float64]
Tables = tuple[FloatArray, FloatArray, FloatArray, NDArray[np.int64], NDArray[np.int64], NDArray[np.int64]]
Params = _kernels.Params  # (alpha, gamma, decay = gamma * lambda, keep)

_STEP_NAMES = ("s", "a", "r", "s2", "a2", "terminal", "epsilon")


def check_step(learners: IndexArray, *arrays: NDArray[np.generic]) -> None:
    """Validate one update's arrays (s, a, r, s2, a2, terminal, epsilon) before a compiled kernel indexes
    with them: one row per learner. (The kernels check every index against the table's bounds, and numba
    refuses or converts other dtypes, so no bad index can reach memory.)"""
    shape = learners.shape
    for arr, name in zip(arrays, _STEP_NAMES, strict=True):
        if arr.shape != shape:
            raise ValueError(f"{name} must have one row per learner, shape {shape}, got {arr.shape}")


class Learner:
    """A batch of L tabular learners: Q (L, states, actions) initialised to 0 and visit counts, plus the
    eligibility traces and Q_old of the rules that keep them (reset at every episode start).

    Args:
        n_learners: how many independent tables.
        n_states: number of states.
        n_actions: number of actions.
        alpha: step size.
        gamma: discount.
        lam: trace decay lambda (rules with traces only).
        trace: how a visit marks e(s, a) (``agent/traces.py``; rules with traces only).
        keeps_traces: whether the rule uses eligibility traces.
    """

    code = _kernels.COUNT_ONLY  # the compiled rule; subclasses name theirs

    def __init__(
        self,
        n_learners: int,
        n_states: int,
        n_actions: int,
        alpha: float = 0.0,
        gamma: float = 0.0,
        lam: float = 0.0,
        trace: str = "replacing",
        keeps_traces: bool = False,
    ) -> None:
        self.alpha, self.gamma, self.lam, self.trace = alpha, gamma, lam, trace
        shape = (n_learners, n_states, n_actions)
        self.q: FloatArray = np.zeros(shape)
        self.visits: NDArray[np.int64] = np.zeros(shape, dtype=np.int64)  # updates of each (s, a)
        self.traces: FloatArray = np.zeros(shape if keeps_traces else (n_learners, 0, 0))
        # Where each learner's traces are nonzero: (s, a) pairs, n_live of them (see agent/_kernels).
        self.live: NDArray[np.int64] = np.zeros((n_learners, self.traces[0].size, 2), dtype=np.int64)
        self.n_live: NDArray[np.int64] = np.zeros(n_learners, dtype=np.int64)
        self.q_old: FloatArray = np.zeros(n_learners)  # Q(S', A') of the previous step (true online)
        self.params: Params = (alpha, gamma, gamma * lam, trace_keep(trace, alpha))

    @property
    def rule(self) -> tuple[Params | None, ...]:
        """This learner's rule and its parameters as the compiled update reads them
        (``_kernels.rule_slots``)."""
        return _kernels.rule_slots(self.code, self.params)

    @property
    def tables(self) -> Tables:
        """(Q, traces, Q_old, visits, live traces, their count): the arrays the compiled update changes in
        place."""
        return self.q, self.traces, self.q_old, self.visits, self.live, self.n_live

    def begin_episode(self, learners: IndexArray) -> None:
        """Per-episode state of ``learners`` <- 0: traces and Q_old."""
        self.traces[learners] = 0.0
        self.n_live[learners] = 0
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
        """One step for each of ``learners`` (row j belongs to learner ``learners[j]``): the transition
        (s, a, r, s2), the next action a2 the behaviour policy already chose, whether s2 is terminal, and
        that policy's epsilon (for expected updates). Returns the TD errors."""
        check_step(learners, s, a, r, s2, a2, terminal, epsilon)
        delta = np.empty(learners.size)
        _kernels.update(self.rule, self.tables, learners, s, a, r, s2, a2, terminal, epsilon, delta)
        return delta
