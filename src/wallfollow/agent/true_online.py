"""True online Sarsa(lambda) (van Seijen and Sutton 2014; Sutton and Barto 2018, section 12.8), tabular."""

from __future__ import annotations

from wallfollow.agent import _kernels
from wallfollow.agent.base import Learner


class TrueOnlineSarsa(Learner):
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

    code = _kernels.TRUE_ONLINE_SARSA

    def __init__(
        self, n_learners: int, n_states: int, n_actions: int, alpha: float, gamma: float, lam: float
    ) -> None:
        super().__init__(n_learners, n_states, n_actions, alpha, gamma, lam, "dutch", keeps_traces=True)
