"""Off-policy control towards the greedy policy: one-step Q-learning and Watkins's Q(lambda)."""

from __future__ import annotations

from wallfollow.agent import _kernels
from wallfollow.agent.base import Learner
from wallfollow.agent.traces import check_trace_kind


class QLearning(Learner):
    """L independent one-step Q-learners (Watkins 1989): Q(s, a) += alpha (r + gamma max Q(s', .) - Q(s, a)).

    Args:
        n_learners: how many independent tables.
        n_states: number of states.
        n_actions: number of actions.
        alpha: step size.
        gamma: discount.
    """

    code = _kernels.Q_LEARNING

    def __init__(self, n_learners: int, n_states: int, n_actions: int, alpha: float, gamma: float) -> None:
        super().__init__(n_learners, n_states, n_actions, alpha, gamma)


class WatkinsQ(Learner):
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

    code = _kernels.WATKINS_Q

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
