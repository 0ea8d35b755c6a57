"""Tabular Sarsa(lambda) with eligibility traces, as Sutton and Barto write it (backward view)."""

from __future__ import annotations

from wallfollow.agent import _kernels
from wallfollow.agent.base import Learner
from wallfollow.agent.traces import check_trace_kind


class SarsaLambda(Learner):
    """L independent Sarsa(lambda) learners: Q(s, a) initialised to 0, traces reset at every episode.

        delta = r + gamma Q(s', a') - Q(s, a)     (r if s' is terminal)
        e <- gamma lambda e;  mark e(s, a);  Q += alpha delta e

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

    code = _kernels.SARSA_LAMBDA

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
        super().__init__(n_learners, n_states, n_actions, alpha, gamma, lam, trace, keeps_traces=True)
