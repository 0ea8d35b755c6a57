"""The learners a config can name (``agent.algorithm``), built for L learners at once."""

from __future__ import annotations

from wallfollow.agent.base import Learner
from wallfollow.agent.expected_sarsa import ExpectedSarsa
from wallfollow.agent.hand_written import HandWrittenFollower
from wallfollow.agent.q_learning import QLearning, WatkinsQ
from wallfollow.agent.sarsa import SarsaLambda
from wallfollow.agent.true_online import TrueOnlineSarsa
from wallfollow.config import ALGORITHMS, AgentConfig
from wallfollow.task.encoding import StateEncoder

__all__ = ["ALGORITHMS", "make_learner"]


def make_learner(cfg: AgentConfig, n_learners: int, encoder: StateEncoder, n_actions: int = 3) -> Learner:
    """``n_learners`` independent learners of ``cfg.algorithm`` over the encoder's states.

    ``cfg.trace`` applies to sarsa_lambda and watkins_q; ``cfg.lam`` to those and true_online_sarsa.
    """
    n, alpha, gamma, lam = encoder.n_states, cfg.alpha, cfg.gamma, cfg.lam
    if cfg.algorithm == "sarsa_lambda":
        return SarsaLambda(n_learners, n, n_actions, alpha, gamma, lam, cfg.trace)
    if cfg.algorithm == "true_online_sarsa":
        return TrueOnlineSarsa(n_learners, n, n_actions, alpha, gamma, lam)
    if cfg.algorithm == "q_learning":
        return QLearning(n_learners, n, n_actions, alpha, gamma)
    if cfg.algorithm == "watkins_q":
        return WatkinsQ(n_learners, n, n_actions, alpha, gamma, lam, cfg.trace)
    if cfg.algorithm == "expected_sarsa":
        return ExpectedSarsa(n_learners, n, n_actions, alpha, gamma)
    if cfg.algorithm == "hand_written":
        return HandWrittenFollower(n_learners, encoder, n_actions)
    raise ValueError(f"unknown algorithm {cfg.algorithm!r}; known: {', '.join(ALGORITHMS)}")
