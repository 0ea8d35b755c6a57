"""Sarsa(λ) against updates worked by hand, traces, and the greedy / ε-greedy policies."""

from __future__ import annotations

import numpy as np
import pytest
from numpy.typing import NDArray

from wallfollow.agent.policy import EpsilonGreedyPolicy, GreedyPolicy, greedy_action
from wallfollow.agent.sarsa import SarsaLambda

ALPHA, GAMMA, LAM = 0.1, 0.1, 0.9  # Table I; gamma * lambda = 0.09


def _close(actual: NDArray[np.float64], expected: list[list[float]]) -> None:
    """Equal to hand values up to rounding (relative 1e-12); untouched entries exactly 0."""
    np.testing.assert_allclose(actual, np.array(expected), rtol=1e-12, atol=0.0)


def _agent(trace: str) -> SarsaLambda:
    return SarsaLambda(n_states=3, n_actions=2, alpha=ALPHA, gamma=GAMMA, lam=LAM, trace=trace)


def _first_two_updates(agent: SarsaLambda) -> None:
    """Updates 1 and 2 of the hand-worked sequence; they visit (0,0) then (1,1), no revisit yet.

    Update 1: (s,a)=(0,0), r=1, (s',a')=(1,1). Q = 0 everywhere.
        target = 1 + 0.1 * Q[1,1] = 1;  delta = 1 - 0 = 1
        e *= 0.09 (all zero); e[0,0] = 1 (both kinds: 0 + 1 = 1)
        Q += 0.1 * 1 * e  ->  Q[0,0] = 0.1
    Update 2: (s,a)=(1,1), r=0, (s',a')=(0,0).
        target = 0 + 0.1 * Q[0,0] = 0.01;  delta = 0.01 - Q[1,1] = 0.01
        e *= 0.09 -> e[0,0] = 0.09;  e[1,1] = 1
        Q += 0.1 * 0.01 * e = 0.001 * e  ->  Q[0,0] = 0.1 + 0.00009 = 0.10009, Q[1,1] = 0.001
    """
    assert agent.update(0, 0, 1.0, 1, 1, terminal=False) == pytest.approx(1.0, rel=1e-12)
    _close(agent.q, [[0.1, 0.0], [0.0, 0.0], [0.0, 0.0]])
    assert agent.traces.tolist() == [[1.0, 0.0], [0.0, 0.0], [0.0, 0.0]]
    assert agent.update(1, 1, 0.0, 0, 0, terminal=False) == pytest.approx(0.01, rel=1e-12)
    _close(agent.q, [[0.10009, 0.0], [0.0, 0.001], [0.0, 0.0]])
    _close(agent.traces, [[0.09, 0.0], [0.0, 1.0], [0.0, 0.0]])


def test_replacing_traces_by_hand() -> None:
    """Three updates revisiting (0,0): the replacing trace is set back to exactly 1.

    Update 3: (s,a)=(0,0), r=2, (s',a')=(2,0).
        target = 2 + 0.1 * Q[2,0] = 2;  delta = 2 - 0.10009 = 1.89991
        e *= 0.09 -> e[0,0] = 0.0081, e[1,1] = 0.09;  replacing: e[0,0] = 1
        alpha * delta = 0.189991
        Q[0,0] = 0.10009 + 0.189991 * 1    = 0.290081
        Q[1,1] = 0.001   + 0.189991 * 0.09 = 0.01809919
    """
    agent = _agent("replacing")
    _first_two_updates(agent)
    assert agent.update(0, 0, 2.0, 2, 0, terminal=False) == pytest.approx(1.89991, rel=1e-12)
    _close(agent.traces, [[1.0, 0.0], [0.0, 0.09], [0.0, 0.0]])
    assert agent.traces[0, 0] == 1.0
    _close(agent.q, [[0.290081, 0.0], [0.0, 0.01809919], [0.0, 0.0]])
    assert agent.visits.tolist() == [[2, 0], [0, 1], [0, 0]]


def test_accumulating_traces_by_hand() -> None:
    """The same three updates with accumulating traces: the revisit makes e(0,0) exceed 1.

    Update 3: as for replacing, delta = 1.89991, but e[0,0] = 0.0081 + 1 = 1.0081
        Q[0,0] = 0.10009 + 0.189991 * 1.0081 = 0.10009 + 0.1915299271 = 0.2916199271
        Q[1,1] = 0.001   + 0.189991 * 0.09   = 0.01809919
    """
    agent = _agent("accumulating")
    _first_two_updates(agent)
    assert agent.update(0, 0, 2.0, 2, 0, terminal=False) == pytest.approx(1.89991, rel=1e-12)
    _close(agent.traces, [[1.0081, 0.0], [0.0, 0.09], [0.0, 0.0]])
    assert agent.traces[0, 0] > 1.0
    _close(agent.q, [[0.2916199271, 0.0], [0.0, 0.01809919], [0.0, 0.0]])


def test_repeated_visits_replacing_stays_one_accumulating_grows() -> None:
    """Sitting in one state-action: replacing e stays 1; accumulating tends to 1 / (1 - 0.09)."""
    rep, acc = _agent("replacing"), _agent("accumulating")
    for _ in range(50):
        rep.update(0, 0, 0.0, 0, 0, terminal=False)
        acc.update(0, 0, 0.0, 0, 0, terminal=False)
    assert rep.traces[0, 0] == 1.0
    assert acc.traces[0, 0] == pytest.approx(1.0 / (1.0 - GAMMA * LAM), rel=1e-12)


@pytest.mark.parametrize("trace", ["replacing", "accumulating"])
def test_terminal_update_does_not_bootstrap(trace: str) -> None:
    """Terminal: target = r, so Q(s', a') = 5 is ignored.

    terminal:     delta = -10 - 0 = -10,             Q[0,0] = 0.1 * -10   = -1.0
    non-terminal: delta = -10 + 0.1 * 5 - 0 = -9.5,  Q[0,0] = 0.1 * -9.5  = -0.95
    """
    agent = _agent(trace)
    agent.q[1, 0] = 5.0
    assert agent.update(0, 0, -10.0, 1, 0, terminal=True) == pytest.approx(-10.0, rel=1e-12)
    assert agent.q[0, 0] == pytest.approx(-1.0, rel=1e-12)
    other = _agent(trace)
    other.q[1, 0] = 5.0
    assert other.update(0, 0, -10.0, 1, 0, terminal=False) == pytest.approx(-9.5, rel=1e-12)
    assert other.q[0, 0] == pytest.approx(-0.95, rel=1e-12)


@pytest.mark.parametrize("trace", ["replacing", "accumulating"])
def test_begin_episode_zeroes_traces_not_q(trace: str) -> None:
    """begin_episode sets every trace to 0 and keeps Q (Q carries over between episodes and stages)."""
    agent = _agent(trace)
    _first_two_updates(agent)
    q_before = agent.q.copy()
    agent.begin_episode()
    assert not agent.traces.any()
    np.testing.assert_array_equal(agent.q, q_before)
    # The next update credits only the pair just visited.
    agent.update(2, 1, 1.0, 2, 0, terminal=False)
    assert np.count_nonzero(agent.traces) == 1


def test_unknown_trace_kind() -> None:
    """A trace kind other than replacing / accumulating is refused."""
    with pytest.raises(ValueError, match="trace"):
        SarsaLambda(3, 2, ALPHA, GAMMA, LAM, trace="dutch")


def test_policy_reads_the_live_q_table() -> None:
    """agent.policy() acts on the learner's own Q, so updates change its choices at once."""
    agent = _agent("replacing")
    policy = agent.policy(0.0)
    rng = np.random.default_rng(0)
    agent.q[0] = [0.0, 1.0]
    assert policy.act(0, rng) == 1
    agent.q[0] = [2.0, 1.0]
    assert policy.act(0, rng) == 0


def test_greedy_unique_max_does_not_draw() -> None:
    """A unique argmax is chosen without touching the rng (so greedy runs do not shift the stream)."""
    rng = np.random.default_rng(7)
    before = rng.bit_generator.state
    assert greedy_action(np.array([0.0, -1.0, 0.5]), rng) == 2
    assert rng.bit_generator.state == before


def test_greedy_ties_are_random_among_ties() -> None:
    """Ties are broken uniformly among the tied actions only, each seen about half the time."""
    rng = np.random.default_rng(1)
    row = np.array([1.0, 3.0, 3.0])
    picks = [greedy_action(row, rng) for _ in range(2000)]
    assert set(picks) == {1, 2}
    assert 0.4 < picks.count(1) / len(picks) < 0.6
    all_tied = [greedy_action(np.zeros(3), rng) for _ in range(3000)]
    assert set(all_tied) == {0, 1, 2}


def test_greedy_ties_deterministic_given_seed() -> None:
    """The same seeded Generator gives the same tie-breaks; another seed gives other ones."""
    q = np.zeros((4, 3))
    q[3] = [0.0, 5.0, 0.0]  # state 3 has a unique best action

    def run(seed: int) -> list[int]:
        rng = np.random.default_rng(seed)
        policy = GreedyPolicy(q)
        return [policy.act(s % 4, rng) for s in range(200)]

    assert run(42) == run(42)
    assert run(42) != run(43)
    assert all(a == 1 for a in run(42)[3::4])


@pytest.mark.parametrize("epsilon", [0.1, 0.3])
def test_epsilon_greedy_explores_with_probability_epsilon(epsilon: float) -> None:
    """With a unique greedy action, a non-greedy action comes with probability 2ε/3 (uniform over 3).

    n = 20000 draws: the standard deviation of the frequency is below 0.004, the bounds are about 5 of it.
    """
    q = np.array([[1.0, 0.0, 0.0]])
    policy = EpsilonGreedyPolicy(q, epsilon)
    rng = np.random.default_rng(2024)
    n = 20000
    picks = np.array([policy.act(0, rng) for _ in range(n)])
    non_greedy = float(np.mean(picks != 0))
    assert abs(non_greedy - 2 * epsilon / 3) < 0.02
    # explored actions are uniform: both non-greedy actions appear about equally often
    assert abs(float(np.mean(picks == 1)) - float(np.mean(picks == 2))) < 0.02


def test_epsilon_zero_is_greedy_and_one_is_uniform() -> None:
    """ε = 0 never explores; ε = 1 picks each action about a third of the time."""
    q = np.array([[0.0, 0.0, 9.0]])
    rng = np.random.default_rng(5)
    assert {EpsilonGreedyPolicy(q, 0.0).act(0, rng) for _ in range(500)} == {2}
    picks = np.array([EpsilonGreedyPolicy(q, 1.0).act(0, rng) for _ in range(9000)])
    for a in range(3):
        assert abs(float(np.mean(picks == a)) - 1 / 3) < 0.03
