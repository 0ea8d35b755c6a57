"""One-step expected Sarsa (van Seijen et al. 2009): the target averages Q(s', .) over the policy."""

from __future__ import annotations

from wallfollow.agent import _kernels
from wallfollow.agent.base import Learner


class ExpectedSarsa(Learner):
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

    code = _kernels.EXPECTED_SARSA

    def __init__(self, n_learners: int, n_states: int, n_actions: int, alpha: float, gamma: float) -> None:
        super().__init__(n_learners, n_states, n_actions, alpha, gamma)
