"""Sarsa(λ) against updates worked by hand, traces, and the greedy / ε-greedy policies.

Every hand-worked sequence runs in three layouts: one learner (L = 1), one learner of three stepped alone
(fancy indexing; the other two must stay untouched), and all three stepped together (views).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pytest
from numpy.typing import NDArray

from wallfollow.agent.policy import EpsilonGreedyPolicy, GreedyPolicy, greedy_action
from wallfollow.agent.sarsa import SarsaLambda

ALPHA, GAMMA, LAM = 0.1, 0.1, 0.9  # Table I; gamma * lambda = 0.09
LAYOUTS = {"L=1": (1, [0]), "L=3, learner 1 alone": (3, [1]), "L=3, all": (3, [0, 1, 2])}


def _close(actual: NDArray[np.float64], expected: list[list[float]]) -> None:
    """Equal to hand values up to rounding (relative 1e-12); untouched entries exactly 0."""
    np.testing.assert_allclose(actual, np.array(expected), rtol=1e-12, atol=0.0)


@dataclass
class _Run:
    """The same transitions fed to ``learners`` of ``agent``; each table is read from all of them."""

    agent: SarsaLambda
    learners: NDArray[np.int64]

    def step(self, s: int, a: int, r: float, s2: int, a2: int, terminal: bool = False) -> float:
        """One update of every learner in the run; returns the (common) TD error."""
        k = self.learners.size

        def ints(v: int) -> NDArray[np.int64]:
            return np.full(k, v, dtype=np.int64)

        delta = self.agent.update(
            self.learners,
            ints(s),
            ints(a),
            np.full(k, r),
            ints(s2),
            ints(a2),
            np.full(k, terminal),
            np.zeros(k),
        )
        assert delta.shape == (k,) and np.all(delta == delta[0])
        return float(delta[0])

    def _one(self, tables: NDArray[np.generic]) -> NDArray[np.generic]:
        """The table of the run's learners, after checking they all agree and the others are still 0."""
        first: NDArray[np.generic] = tables[int(self.learners[0])]
        for i in range(tables.shape[0]):
            if i in self.learners:
                assert tables[i].tobytes() == first.tobytes()
            else:
                assert not tables[i].any()
        return first

    @property
    def q(self) -> NDArray[np.float64]:
        return np.asarray(self._one(self.agent.q), dtype=np.float64)

    @property
    def traces(self) -> NDArray[np.float64]:
        return np.asarray(self._one(self.agent.traces), dtype=np.float64)

    @property
    def visits(self) -> NDArray[np.int64]:
        return np.asarray(self._one(self.agent.visits), dtype=np.int64)

    def set_q(self, s: int, a: int, value: float) -> None:
        self.agent.q[self.learners, s, a] = value

    def begin_episode(self) -> None:
        self.agent.begin_episode(self.learners)


@pytest.fixture(params=list(LAYOUTS), ids=list(LAYOUTS))
def layout(request: pytest.FixtureRequest) -> tuple[int, list[int]]:
    n, learners = LAYOUTS[str(request.param)]
    return n, learners


def _run(layout: tuple[int, list[int]], trace: str) -> _Run:
    n, learners = layout
    agent = SarsaLambda(n_learners=n, n_states=3, n_actions=2, alpha=ALPHA, gamma=GAMMA, lam=LAM, trace=trace)
    return _Run(agent, np.array(learners, dtype=np.int64))


def _first_two_updates(run: _Run) -> None:
    """Updates 1 and 2 of the hand-worked sequence; they visit (0,0) then (1,1), no revisit yet.

    Update 1: (s,a)=(0,0), r=1, (s',a')=(1,1). Q = 0 everywhere.
        target = 1 + 0.1 * Q[1,1] = 1;  delta = 1 - 0 = 1
        e *= 0.09 (all zero); e[0,0] = 1 (every kind: 1, 0 + 1 and 0.9 * 0 + 1)
        Q += 0.1 * 1 * e  ->  Q[0,0] = 0.1
    Update 2: (s,a)=(1,1), r=0, (s',a')=(0,0).
        target = 0 + 0.1 * Q[0,0] = 0.01;  delta = 0.01 - Q[1,1] = 0.01
        e *= 0.09 -> e[0,0] = 0.09;  e[1,1] = 1
        Q += 0.1 * 0.01 * e = 0.001 * e  ->  Q[0,0] = 0.1 + 0.00009 = 0.10009, Q[1,1] = 0.001
    """
    assert run.step(0, 0, 1.0, 1, 1) == pytest.approx(1.0, rel=1e-12)
    _close(run.q, [[0.1, 0.0], [0.0, 0.0], [0.0, 0.0]])
    assert run.traces.tolist() == [[1.0, 0.0], [0.0, 0.0], [0.0, 0.0]]
    assert run.step(1, 1, 0.0, 0, 0) == pytest.approx(0.01, rel=1e-12)
    _close(run.q, [[0.10009, 0.0], [0.0, 0.001], [0.0, 0.0]])
    _close(run.traces, [[0.09, 0.0], [0.0, 1.0], [0.0, 0.0]])


def test_replacing_traces_by_hand(layout: tuple[int, list[int]]) -> None:
    """Three updates revisiting (0,0): the replacing trace is set back to exactly 1.

    Update 3: (s,a)=(0,0), r=2, (s',a')=(2,0).
        target = 2 + 0.1 * Q[2,0] = 2;  delta = 2 - 0.10009 = 1.89991
        e *= 0.09 -> e[0,0] = 0.0081, e[1,1] = 0.09;  replacing: e[0,0] = 1
        alpha * delta = 0.189991
        Q[0,0] = 0.10009 + 0.189991 * 1    = 0.290081
        Q[1,1] = 0.001   + 0.189991 * 0.09 = 0.01809919
    """
    run = _run(layout, "replacing")
    _first_two_updates(run)
    assert run.step(0, 0, 2.0, 2, 0) == pytest.approx(1.89991, rel=1e-12)
    _close(run.traces, [[1.0, 0.0], [0.0, 0.09], [0.0, 0.0]])
    assert run.traces[0, 0] == 1.0
    _close(run.q, [[0.290081, 0.0], [0.0, 0.01809919], [0.0, 0.0]])
    assert run.visits.tolist() == [[2, 0], [0, 1], [0, 0]]


def test_accumulating_traces_by_hand(layout: tuple[int, list[int]]) -> None:
    """The same three updates with accumulating traces: the revisit makes e(0,0) exceed 1.

    Update 3: as for replacing, delta = 1.89991, but e[0,0] = 0.0081 + 1 = 1.0081
        Q[0,0] = 0.10009 + 0.189991 * 1.0081 = 0.10009 + 0.1915299271 = 0.2916199271
        Q[1,1] = 0.001   + 0.189991 * 0.09   = 0.01809919
    """
    run = _run(layout, "accumulating")
    _first_two_updates(run)
    assert run.step(0, 0, 2.0, 2, 0) == pytest.approx(1.89991, rel=1e-12)
    _close(run.traces, [[1.0081, 0.0], [0.0, 0.09], [0.0, 0.0]])
    assert run.traces[0, 0] > 1.0
    _close(run.q, [[0.2916199271, 0.0], [0.0, 0.01809919], [0.0, 0.0]])


def test_dutch_traces_by_hand(layout: tuple[int, list[int]]) -> None:
    """The same three updates with dutch traces: the revisit lands between replacing and accumulating.

    Update 3: as for replacing, delta = 1.89991; e[0,0] = (1 - 0.1) * 0.0081 + 1 = 1.00729
        Q[0,0] = 0.10009 + 0.189991 * 1.00729 = 0.10009 + 0.19137603439 = 0.29146603439
        Q[1,1] = 0.001   + 0.189991 * 0.09    = 0.01809919
    """
    run = _run(layout, "dutch")
    _first_two_updates(run)
    assert run.step(0, 0, 2.0, 2, 0) == pytest.approx(1.89991, rel=1e-12)
    _close(run.traces, [[1.00729, 0.0], [0.0, 0.09], [0.0, 0.0]])
    _close(run.q, [[0.29146603439, 0.0], [0.0, 0.01809919], [0.0, 0.0]])
    assert 0.290081 < run.q[0, 0] < 0.2916199271


def test_repeated_visits_replacing_stays_one_accumulating_and_dutch_grow(
    layout: tuple[int, list[int]],
) -> None:
    """Sitting in one state-action: replacing e stays 1; accumulating tends to 1 / (1 - 0.09), dutch to
    the fixed point of e = 0.9 * 0.09 e + 1, 1 / (1 - 0.081)."""
    rep, acc, dutch = _run(layout, "replacing"), _run(layout, "accumulating"), _run(layout, "dutch")
    for _ in range(50):
        for run in (rep, acc, dutch):
            run.step(0, 0, 0.0, 0, 0)
    assert rep.traces[0, 0] == 1.0
    assert acc.traces[0, 0] == pytest.approx(1.0 / (1.0 - GAMMA * LAM), rel=1e-12)
    assert dutch.traces[0, 0] == pytest.approx(1.0 / (1.0 - (1.0 - ALPHA) * GAMMA * LAM), rel=1e-12)


@pytest.mark.parametrize("trace", ["replacing", "accumulating", "dutch"])
def test_terminal_update_does_not_bootstrap(layout: tuple[int, list[int]], trace: str) -> None:
    """Terminal: target = r, so Q(s', a') = 5 is ignored.

    terminal:     delta = -10 - 0 = -10,             Q[0,0] = 0.1 * -10   = -1.0
    non-terminal: delta = -10 + 0.1 * 5 - 0 = -9.5,  Q[0,0] = 0.1 * -9.5  = -0.95
    """
    run = _run(layout, trace)
    run.set_q(1, 0, 5.0)
    assert run.step(0, 0, -10.0, 1, 0, terminal=True) == pytest.approx(-10.0, rel=1e-12)
    assert run.q[0, 0] == pytest.approx(-1.0, rel=1e-12)
    other = _run(layout, trace)
    other.set_q(1, 0, 5.0)
    assert other.step(0, 0, -10.0, 1, 0, terminal=False) == pytest.approx(-9.5, rel=1e-12)
    assert other.q[0, 0] == pytest.approx(-0.95, rel=1e-12)


@pytest.mark.parametrize("trace", ["replacing", "accumulating", "dutch"])
def test_begin_episode_zeroes_traces_not_q(layout: tuple[int, list[int]], trace: str) -> None:
    """begin_episode sets every trace to 0 and keeps Q (Q carries over between episodes and stages)."""
    run = _run(layout, trace)
    _first_two_updates(run)
    q_before = run.q.copy()
    run.begin_episode()
    assert not run.traces.any()
    np.testing.assert_array_equal(run.q, q_before)
    # The next update credits only the pair just visited.
    run.step(2, 1, 1.0, 2, 0)
    assert np.count_nonzero(run.traces) == 1


def test_begin_episode_resets_only_the_named_learners() -> None:
    """Learner 1's episode start leaves learners 0 and 2 mid-episode: their traces stay."""
    agent = SarsaLambda(3, 3, 2, ALPHA, GAMMA, LAM)
    everyone = np.arange(3, dtype=np.int64)
    ones = np.ones(3, dtype=np.int64)
    agent.update(everyone, ones, ones, np.ones(3), ones, ones, np.zeros(3, np.bool_), np.zeros(3))
    agent.begin_episode(np.array([1], dtype=np.int64))
    assert agent.traces[:, 1, 1].tolist() == [1.0, 0.0, 1.0]


def test_unknown_trace_kind() -> None:
    """A trace kind other than replacing / accumulating / dutch is refused, naming the valid ones."""
    with pytest.raises(ValueError, match="replacing, accumulating, dutch"):
        SarsaLambda(1, 3, 2, ALPHA, GAMMA, LAM, trace="eligibility")


def test_policy_reads_the_live_q_table() -> None:
    """A policy on one learner's row of ``q`` (a view) sees updates at once."""
    agent = SarsaLambda(2, 3, 2, ALPHA, GAMMA, LAM)
    policy = GreedyPolicy(agent.q[1])
    rng = np.random.default_rng(0)
    agent.q[1, 0] = [0.0, 1.0]
    assert policy.act(0, rng) == 1
    agent.q[1, 0] = [2.0, 1.0]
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
