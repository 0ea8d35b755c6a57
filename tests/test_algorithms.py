"""Every learner ``agent.algorithm`` can name: updates worked by hand, the batching contract, the factory,
the hand-written follower and the config keys that select them."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from numpy.typing import NDArray

from tests import naive_learners
from wallfollow.agent import _kernels as agent_kernels
from wallfollow.agent.algorithms import make_learner
from wallfollow.agent.base import Learner
from wallfollow.agent.behaviour import EpsilonGreedyBehaviour
from wallfollow.agent.expected_sarsa import ExpectedSarsa
from wallfollow.agent.hand_written import HandWrittenFollower, rule_action, rule_table
from wallfollow.agent.policy import GreedyPolicy, greedy_action
from wallfollow.agent.q_learning import QLearning, WatkinsQ
from wallfollow.agent.sarsa import SarsaLambda
from wallfollow.agent.true_online import TrueOnlineSarsa
from wallfollow.config import ALGORITHMS, TRACE_KINDS, AgentConfig, Config, EncoderConfig
from wallfollow.config_io import apply_overrides
from wallfollow.errors import WallfollowError
from wallfollow.task.encoding import GOOD, HIGH, LOW, StateEncoder
from wallfollow.task.reward import FORWARD, LEFT, RIGHT

ALPHA, GAMMA, LAM = 0.5, 0.5, 0.5  # gamma * lambda = 0.25: most hand values are exact binary fractions
ONE = np.zeros(1, dtype=np.int64)  # learner 0 of one


def _step(
    learner: Learner,
    s: int,
    a: int,
    r: float,
    s2: int,
    a2: int,
    terminal: bool = False,
    epsilon: float = 0.0,
) -> float:
    """One update of a single learner (L = 1); returns its TD error."""

    def ints(v: int) -> NDArray[np.int64]:
        return np.array([v], dtype=np.int64)

    delta = learner.update(
        ONE, ints(s), ints(a), np.array([r]), ints(s2), ints(a2), np.array([terminal]), np.array([epsilon])
    )
    return float(delta[0])


def _close(actual: NDArray[np.float64], expected: list[list[float]]) -> None:
    """Equal to hand values up to rounding (relative 1e-12); untouched entries exactly 0."""
    np.testing.assert_allclose(actual, np.array(expected), rtol=1e-12, atol=0.0)


# --- true online Sarsa(lambda) ----------------------------------------------------------------------------


def test_true_online_sarsa_by_hand() -> None:
    """Four updates (alpha = gamma = lambda = 0.5), the third revisiting (0,0), the fourth terminal.

    Update 1: (0,0), r=1, (1,1). Q = Q(0,0) = 0, Q' = Q(1,1) = 0, Q_old = 0.
        delta = 1;  z = 0.25 z = 0;  z(0,0) = 0 + 1 - 0.5 * 0.25 * 0 = 1
        Q += 0.5 (1 + 0 - 0) z - 0.5 (0 - 0) x  ->  Q(0,0) = 0.5;  Q_old = 0
    Update 2: (1,1), r=0, (0,0). Q = 0, Q' = Q(0,0) = 0.5.
        delta = 0 + 0.5 * 0.5 - 0 = 0.25;  z(0,0) = 0.25;  z(1,1) = 1
        Q += 0.5 * 0.25 z = 0.125 z  ->  Q(0,0) = 0.53125, Q(1,1) = 0.125;  Q_old = 0.5
    Update 3: (0,0), r=2, (2,0). Q = 0.53125, Q' = 0, Q - Q_old = 0.03125.
        delta = 2 - 0.53125 = 1.46875
        z(1,1) = 0.25;  z(0,0) = 0.25 * 0.25 + 1 - 0.5 * 0.25 * 0.25 = 1.03125  (the pre-decay z(0,0) = 0.25)
        Q += 0.5 (1.46875 + 0.03125) z = 0.75 z  ->  Q(0,0) = 0.53125 + 0.7734375 = 1.3046875,
                                                      Q(1,1) = 0.125 + 0.1875 = 0.3125
        Q(0,0) -= 0.5 * 0.03125  ->  1.2890625;  Q_old = 0
    Update 4: (2,1), r=-1, (0,0) terminal: Q' = 0, not Q(0,0). Q = 0, Q_old = 0.
        delta = -1;  z(0,0) = 0.2578125, z(1,1) = 0.0625, z(2,1) = 1
        Q += -0.5 z  ->  Q(0,0) = 1.16015625, Q(1,1) = 0.28125, Q(2,1) = -0.5
    """
    agent = TrueOnlineSarsa(1, 3, 2, ALPHA, GAMMA, LAM)
    assert _step(agent, 0, 0, 1.0, 1, 1) == 1.0
    assert agent.q[0].tolist() == [[0.5, 0.0], [0.0, 0.0], [0.0, 0.0]]
    assert _step(agent, 1, 1, 0.0, 0, 0) == 0.25
    assert agent.q[0].tolist() == [[0.53125, 0.0], [0.0, 0.125], [0.0, 0.0]]
    assert agent.q_old.tolist() == [0.5]
    assert _step(agent, 0, 0, 2.0, 2, 0) == 1.46875
    assert agent.traces[0].tolist() == [[1.03125, 0.0], [0.0, 0.25], [0.0, 0.0]]
    assert agent.q[0].tolist() == [[1.2890625, 0.0], [0.0, 0.3125], [0.0, 0.0]]
    assert _step(agent, 2, 1, -1.0, 0, 0, terminal=True) == -1.0
    assert agent.q[0].tolist() == [[1.16015625, 0.0], [0.0, 0.28125], [0.0, -0.5]]
    assert agent.visits[0].tolist() == [[2, 0], [0, 1], [0, 1]]


def test_true_online_begin_episode_resets_traces_and_q_old() -> None:
    """Both pieces of per-episode state go back to 0; Q stays."""
    agent = TrueOnlineSarsa(1, 3, 2, ALPHA, GAMMA, LAM)
    _step(agent, 0, 0, 1.0, 1, 1)
    _step(agent, 1, 1, 0.0, 0, 0)
    assert agent.q_old[0] == 0.5 and agent.traces.any()
    q_before = agent.q.copy()
    agent.begin_episode(ONE)
    assert agent.q_old[0] == 0.0 and not agent.traces.any()
    np.testing.assert_array_equal(agent.q, q_before)


def _transitions(seed: int, steps: int, n_states: int = 3, n_actions: int = 2) -> list[tuple[int, ...]]:
    """(s, a, r * 4, s2, a2) of one random trajectory over a few states (many revisits)."""
    rng = np.random.default_rng(seed)
    s = rng.integers(n_states, size=steps + 1)
    a = rng.integers(n_actions, size=steps + 1)
    r = rng.integers(-4, 9, size=steps)
    return [(int(s[t]), int(a[t]), int(r[t]), int(s[t + 1]), int(a[t + 1])) for t in range(steps)]


def _episode(agent: Learner, q0: NDArray[np.float64], steps: list[tuple[int, ...]]) -> NDArray[np.float64]:
    """Q - Q0 after one episode from Q0, its last step terminal."""
    agent.q[0] = q0
    agent.begin_episode(ONE)
    for t, (s, a, r4, s2, a2) in enumerate(steps):
        _step(agent, s, a, r4 / 4, s2, a2, terminal=t == len(steps) - 1)
    change: NDArray[np.float64] = agent.q[0] - q0
    return change


def test_true_online_with_lambda_zero_is_one_step_sarsa() -> None:
    """lambda = 0: z = x(S, A) every step and the Q_old terms cancel, leaving alpha delta x(S, A)."""
    steps = _transitions(1, 200)
    q0 = np.random.default_rng(2).normal(size=(3, 2))
    true_online = _episode(TrueOnlineSarsa(1, 3, 2, ALPHA, GAMMA, 0.0), q0, steps)
    sarsa = _episode(SarsaLambda(1, 3, 2, ALPHA, GAMMA, 0.0), q0, steps)
    np.testing.assert_allclose(true_online, sarsa, rtol=1e-12, atol=1e-12)


def test_true_online_agrees_with_accumulating_to_first_order_in_alpha() -> None:
    """Both approximate the same lambda-return update: over an episode their changes to Q agree up to
    O(alpha^2), so the relative gap shrinks in proportion to alpha. Replacing traces credit revisits
    differently and stay apart at any alpha, so the comparison could fail."""
    steps = _transitions(3, 40)
    q0 = np.random.default_rng(4).normal(size=(3, 2))

    def gap(alpha: float, trace: str) -> float:
        true_online = _episode(TrueOnlineSarsa(1, 3, 2, alpha, 0.9, 0.8), q0, steps)
        sarsa = _episode(SarsaLambda(1, 3, 2, alpha, 0.9, 0.8, trace), q0, steps)
        return float(np.abs(true_online - sarsa).max() / np.abs(sarsa).max())

    assert gap(1e-4, "accumulating") < 1e-3
    assert 5.0 < gap(1e-3, "accumulating") / gap(1e-4, "accumulating") < 20.0
    assert gap(1e-4, "replacing") > 1e-2


# --- Q-learning and Watkins's Q(lambda) -------------------------------------------------------------------


def test_q_learning_by_hand() -> None:
    """The target takes the max over s', whatever a' is; terminal steps do not bootstrap; no traces.

    Q(1) = [2, -1].
    Update 1: (0,1), r=1, s'=1, a'=1 (not greedy): delta = 1 + 0.5 * max(2, -1) - 0 = 2;  Q(0,1) = 0.5 * 2 = 1
        (Sarsa would use Q(1,1) = -1.)
    Update 2: (1,0), r=-1, s'=0 terminal: delta = -1 - 2 = -3;  Q(1,0) = 2 - 1.5 = 0.5
        (not terminal: delta = -1 + 0.5 * max(0, 1) - 2 = -2.5)
    """
    agent = QLearning(1, 3, 2, ALPHA, GAMMA)
    agent.q[0, 1] = [2.0, -1.0]
    assert _step(agent, 0, 1, 1.0, 1, 1) == 2.0
    assert agent.q[0].tolist() == [[0.0, 1.0], [2.0, -1.0], [0.0, 0.0]]
    assert _step(agent, 1, 0, -1.0, 0, 0, terminal=True) == -3.0
    assert agent.q[0].tolist() == [[0.0, 1.0], [0.5, -1.0], [0.0, 0.0]]
    other = QLearning(1, 3, 2, ALPHA, GAMMA)
    other.q[0] = [[0.0, 1.0], [2.0, -1.0], [0.0, 0.0]]
    assert _step(other, 1, 0, -1.0, 0, 0) == -2.5
    assert agent.visits[0].tolist() == [[0, 1], [1, 0], [0, 0]]


def test_watkins_q_cuts_traces_on_a_non_greedy_action_only() -> None:
    """Replacing traces, alpha = gamma = lambda = 0.5.

    Update 1: (0,0), r=1, s'=1, a'=1. Q(1) = [0, 0]: a' is tied for the max, so greedy: no cut.
        delta = 1 + 0.5 * 0 - 0 = 1;  e(0,0) = 1;  Q(0,0) = 0.5;  e <- 0.25 e: e(0,0) = 0.25
    Update 2: (1,1), r=0, s'=0, a'=1. Q(0) = [0.5, 0]: a' = 1 is not greedy: cut after the update.
        delta = 0 + 0.5 * 0.5 - 0 = 0.25;  e(1,1) = 1
        Q += 0.5 * 0.25 e = 0.125 e  ->  Q(0,0) = 0.5 + 0.03125 = 0.53125 (the uncut trace), Q(1,1) = 0.125
        e <- 0
    Update 3: (0,1), r=2, s'=2, a'=0. delta = 2;  e(0,1) = 1;  Q(0,1) = 1, and nothing else moves.
    """
    agent = WatkinsQ(1, 3, 2, ALPHA, GAMMA, LAM)
    assert _step(agent, 0, 0, 1.0, 1, 1) == 1.0
    assert agent.traces[0].tolist() == [[0.25, 0.0], [0.0, 0.0], [0.0, 0.0]]
    assert _step(agent, 1, 1, 0.0, 0, 1) == 0.25
    assert agent.q[0].tolist() == [[0.53125, 0.0], [0.0, 0.125], [0.0, 0.0]]
    assert not agent.traces.any()
    assert _step(agent, 0, 1, 2.0, 2, 0) == 2.0
    assert agent.q[0].tolist() == [[0.53125, 1.0], [0.0, 0.125], [0.0, 0.0]]
    assert agent.traces[0].tolist() == [[0.0, 0.25], [0.0, 0.0], [0.0, 0.0]]


@pytest.mark.parametrize(
    ("trace", "mark", "q00"),
    [("replacing", 1.0, 0.375), ("accumulating", 1.25, 0.34375), ("dutch", 1.125, 0.359375)],
)
def test_watkins_q_trace_kinds_by_hand(trace: str, mark: float, q00: float) -> None:
    """Two greedy visits of (0,0): the second marks the decayed trace 0.25 by each kind's rule.

    Update 1: (0,0), r=1, s'=0, a'=0 (Q(0) = [0, 0], tied: greedy). delta = 1;  e(0,0) = 1;  Q(0,0) = 0.5;
        e(0,0) <- 0.25
    Update 2: (0,0), r=0, s'=0, a'=0 (greedy). delta = 0.5 * 0.5 - 0.5 = -0.25
        e(0,0): replacing 1, accumulating 0.25 + 1 = 1.25, dutch 0.5 * 0.25 + 1 = 1.125
        Q(0,0) = 0.5 - 0.125 e(0,0) = 0.375, 0.34375, 0.359375;  e(0,0) <- 0.25 e(0,0)
    """
    agent = WatkinsQ(1, 3, 2, ALPHA, GAMMA, LAM, trace)
    _step(agent, 0, 0, 1.0, 0, 0)
    assert _step(agent, 0, 0, 0.0, 0, 0) == -0.25
    assert agent.q[0, 0, 0] == q00
    assert agent.traces[0, 0, 0] == 0.25 * mark


@pytest.mark.parametrize("algorithm", ["watkins_q", "q_learning", "expected_sarsa"])
def test_max_and_expected_targets_do_not_bootstrap_from_terminal(algorithm: str) -> None:
    """Q(1) = [5, 3]: terminal, delta = -10 and Q(0,0) = -5; otherwise the max (or with epsilon = 0 the
    greedy expectation) 5 gives delta = -10 + 0.5 * 5 = -7.5 and Q(0,0) = -3.75."""
    cfg = AgentConfig(algorithm=algorithm, alpha=ALPHA, gamma=GAMMA, lam=LAM)
    for terminal, delta, q00 in ((True, -10.0, -5.0), (False, -7.5, -3.75)):
        agent = make_learner(cfg, 1, StateEncoder(EncoderConfig()))
        agent.q[0, 1, :2] = [5.0, 3.0]
        agent.q[0, 1, 2] = -1.0
        assert _step(agent, 0, 0, -10.0, 1, 1, terminal=terminal) == delta
        assert agent.q[0, 0, 0] == q00


# --- expected Sarsa ---------------------------------------------------------------------------------------


def test_expected_sarsa_by_hand_with_a_tie() -> None:
    """Three learners, one transition (0,0), r=1, s'=1 with Q(1) = [2, 2, -1], each at its own epsilon.

    epsilon = 0.3: pi = 0.3/3 + 0.7/2 = 0.45 for each tied max, 0.1 for the third action
        E = 0.45 * 2 + 0.45 * 2 + 0.1 * -1 = 1.7;  delta = 1 + 0.5 * 1.7 = 1.85;  Q(0,0) = 0.925
    epsilon = 0:   E = 2 (either max);          delta = 2;    Q(0,0) = 1
    epsilon = 1:   E = (2 + 2 - 1) / 3 = 1;     delta = 1.5;  Q(0,0) = 0.75
    """
    agent = ExpectedSarsa(3, 3, 3, ALPHA, GAMMA)
    agent.q[:, 1] = [2.0, 2.0, -1.0]
    everyone = np.arange(3, dtype=np.int64)
    zeros, ones = np.zeros(3, dtype=np.int64), np.ones(3, dtype=np.int64)
    delta = agent.update(
        everyone, zeros, zeros, np.ones(3), ones, zeros, np.zeros(3, np.bool_), np.array([0.3, 0, 1])
    )
    np.testing.assert_allclose(delta, [1.85, 2.0, 1.5], rtol=1e-12)
    np.testing.assert_allclose(agent.q[:, 0, 0], [0.925, 1.0, 0.75], rtol=1e-12)
    assert agent.visits[:, 0, 0].tolist() == [1, 1, 1]


def test_expected_sarsa_target_is_what_the_behaviour_policy_draws() -> None:
    """Unique max: Q = [0, 3, 1], epsilon 0.3: pi = [0.1, 0.8, 0.1], E = 2.4 + 0.1 = 2.5. And on a tied
    row the expectation the update uses matches the mean of 20000 draws of the training behaviour policy
    (sd of the mean below 0.01)."""
    np.testing.assert_allclose(
        naive_learners.expectation(np.array([[0.0, 3.0, 1.0]]), np.array([0.3])), [2.5]
    )
    row = np.array([2.0, -1.0, 2.0])
    agent = ExpectedSarsa(1, 2, 3, alpha=1.0, gamma=1.0)
    agent.q[0, 1] = row
    i = np.zeros(1, dtype=np.int64)
    eps = np.array([0.3])
    agent.update(i, i, i, np.zeros(1), i + 1, i, np.zeros(1, dtype=np.bool_), eps)  # Q(0, 0) <- E
    expected = float(agent.q[0, 0, 0])
    assert expected == pytest.approx(2.0 * 0.9 + 0.1 * -1.0)  # both maxima share 0.7, each gets 0.1
    behaviour = EpsilonGreedyBehaviour(1)
    rngs = [np.random.default_rng(9)]
    draws = np.concatenate([behaviour.act(agent.q, i, i + 1, eps, rngs) for _ in range(20000)])
    assert float(np.mean(row[draws])) == pytest.approx(expected, abs=0.03)


# --- the batching contract --------------------------------------------------------------------------------

VARIANTS = [("sarsa_lambda", t) for t in TRACE_KINDS] + [("watkins_q", t) for t in TRACE_KINDS]
VARIANTS += [(name, "replacing") for name in ALGORITHMS if name not in ("sarsa_lambda", "watkins_q")]


@pytest.mark.parametrize(("algorithm", "trace"), VARIANTS)
def test_four_learners_together_equal_four_alone_to_the_byte(algorithm: str, trace: str) -> None:
    """Random transitions over 6 states, each step for all four learners or a random subset, with
    terminals, episode resets and per-learner epsilons: learner i of the batch ends byte-identical to a
    lone learner fed learner i's rows."""
    cfg = AgentConfig(algorithm=algorithm, alpha=0.3, gamma=0.9, lam=0.8, trace=trace)
    encoder = StateEncoder(EncoderConfig())
    n = 4
    batch = make_learner(cfg, n, encoder)
    alone = [make_learner(cfg, 1, encoder) for _ in range(n)]
    rng = np.random.default_rng([ALGORITHMS.index(algorithm), TRACE_KINDS.index(trace)])
    for _ in range(400):
        if rng.random() < 0.4:
            learners = np.arange(n, dtype=np.int64)
        else:
            learners = np.flatnonzero(rng.random(n) < 0.5).astype(np.int64)
            if learners.size == 0:
                continue
        k = learners.size
        s, a, s2 = rng.integers(6, size=k), rng.integers(3, size=k), rng.integers(6, size=k)
        greedy_a2 = batch.q[learners, s2].argmax(axis=1)
        a2 = np.where(rng.random(k) < 0.5, greedy_a2, rng.integers(3, size=k)).astype(np.int64)
        r = rng.choice([-10.0, -1.0, 0.0, 0.25, 2.0], size=k)
        terminal = rng.random(k) < 0.1
        epsilon = rng.choice([0.0, 0.1, 0.5], size=k)
        delta = batch.update(learners, s, a, r, s2, a2, terminal, epsilon)
        for j, i in enumerate(learners.tolist()):
            row = slice(j, j + 1)
            one = alone[i].update(ONE, s[row], a[row], r[row], s2[row], a2[row], terminal[row], epsilon[row])
            assert one.tobytes() == delta[row].tobytes()
        restart = learners[terminal | (rng.random(k) < 0.05)]
        batch.begin_episode(restart)
        for i in restart.tolist():
            alone[i].begin_episode(ONE)
    for i in range(n):
        assert np.array_equal(batch.q[i], alone[i].q[0])
        assert batch.q[i].tobytes() == alone[i].q[0].tobytes()
        assert batch.visits[i].tobytes() == alone[i].visits[0].tobytes()
    assert len({batch.q[i].tobytes() for i in range(n)}) == (1 if algorithm == "hand_written" else n)


@pytest.mark.parametrize(("algorithm", "trace"), VARIANTS)
def test_compiled_updates_equal_the_numpy_oracle_to_the_byte(algorithm: str, trace: str) -> None:
    """The compiled update of every algorithm against the whole-array numpy rules of
    ``tests/naive_learners.py``, on random transitions of three learners (subsets too) from random Q."""
    cfg = AgentConfig(algorithm=algorithm, alpha=0.3, gamma=0.9, lam=0.8, trace=trace)
    encoder = StateEncoder(EncoderConfig())
    fast, slow = make_learner(cfg, 3, encoder), make_learner(cfg, 3, encoder)
    rng = np.random.default_rng([7, ALGORITHMS.index(algorithm), TRACE_KINDS.index(trace)])
    start = rng.choice([-1.0, 0.0, 0.5, 1.0], size=fast.q.shape)  # ties and distinct values
    fast.q[...], slow.q[...] = start, start
    for _ in range(300):
        learners = np.flatnonzero(rng.random(3) < 0.7).astype(np.int64)
        if learners.size == 0:
            continue
        k = learners.size
        s, a, s2, a2 = (rng.integers(n, size=k) for n in (9, 3, 9, 3))
        r = rng.choice([-10.0, -1.0, 0.0, 0.25, 2.0], size=k)
        terminal, epsilon = rng.random(k) < 0.1, rng.choice([0.0, 0.1, 0.5], size=k)
        d_fast = fast.update(learners, s, a, r, s2, a2, terminal, epsilon)
        d_slow = naive_learners.update(slow, learners, s, a, r, s2, a2, terminal, epsilon)
        assert d_fast.tobytes() == d_slow.tobytes()
        if rng.random() < 0.05:
            fast.begin_episode(learners)
            slow.begin_episode(learners)
    assert fast.q.tobytes() == slow.q.tobytes() and fast.visits.tobytes() == slow.visits.tobytes()
    if hasattr(fast, "traces"):
        assert getattr(fast, "traces").tobytes() == getattr(slow, "traces").tobytes()  # noqa: B009


@pytest.mark.parametrize("algorithm", ALGORITHMS)
def test_a_learner_hands_the_compiled_update_its_own_rule_alone(algorithm: str) -> None:
    """The rule reaches the kernels as one filled slot per rule (numba compiles only the filled one): the
    learner's parameters in its own rule's slot, None in the others, and none filled for a fixed rule."""
    learner = make_learner(
        AgentConfig(algorithm=algorithm, alpha=0.3, gamma=0.9, lam=0.8), 2, StateEncoder(EncoderConfig())
    )
    slots = learner.rule
    assert len(slots) == agent_kernels.COUNT_ONLY
    filled = [i for i, slot in enumerate(slots) if slot is not None]
    if learner.code == agent_kernels.COUNT_ONLY:
        assert filled == []
    else:
        assert filled == [learner.code]
        assert slots[learner.code] == learner.params
        assert learner.params[:2] == (0.3, 0.9)


def test_updates_refuse_arrays_of_the_wrong_kind() -> None:
    """The kernels index without Python's checks, so the wrapper refuses bad arrays first."""
    agent = make_learner(AgentConfig(), 2, StateEncoder(EncoderConfig()))
    i = np.zeros(1, dtype=np.int64)
    good = (i, i, i, np.zeros(1), i, i, np.zeros(1, dtype=np.bool_), np.zeros(1))
    agent.update(*good)
    with pytest.raises(ValueError, match="s must have one row per learner"):
        agent.update(i, np.zeros(2, dtype=np.int64), *good[2:])
    with pytest.raises(ValueError, match="r must have one row per learner"):
        agent.update(i, i, i, np.zeros(2), *good[4:])
    with pytest.raises(IndexError):
        agent.update(i, np.array([81]), *good[2:])  # state out of range: the kernel's bounds check


# --- the factory ------------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("algorithm", "cls"),
    [
        ("sarsa_lambda", SarsaLambda),
        ("true_online_sarsa", TrueOnlineSarsa),
        ("q_learning", QLearning),
        ("watkins_q", WatkinsQ),
        ("expected_sarsa", ExpectedSarsa),
        ("hand_written", HandWrittenFollower),
    ],
)
def test_make_learner_builds_each_algorithm(algorithm: str, cls: type) -> None:
    """Each name gives its class with (L, 81, 3) tables, the config's parameters passed through."""
    cfg = AgentConfig(algorithm=algorithm, alpha=0.2, gamma=0.3, lam=0.4, trace="dutch")
    learner = make_learner(cfg, 5, StateEncoder(EncoderConfig()))
    assert isinstance(learner, cls)
    assert learner.q.shape == learner.visits.shape == (5, 81, 3)
    if isinstance(learner, HandWrittenFollower):
        assert learner.q.any()
    else:
        assert not learner.q.any()
        assert isinstance(learner, SarsaLambda | TrueOnlineSarsa | QLearning | WatkinsQ | ExpectedSarsa)
        assert (learner.alpha, learner.gamma) == (0.2, 0.3)
    if isinstance(learner, SarsaLambda | WatkinsQ):
        assert (learner.lam, learner.trace) == (0.4, "dutch")


def test_make_learner_refuses_an_unknown_name() -> None:
    """A name the config would refuse is refused here too, naming the known ones."""
    with pytest.raises(ValueError, match="sarsa_lambda"):
        make_learner(AgentConfig(algorithm="td0"), 1, StateEncoder(EncoderConfig()))


# --- the hand-written follower ----------------------------------------------------------------------------


def _state(encoder: StateEncoder, r1: int, r2: int, r3: int, r4: int) -> int:
    return int(encoder.encode(np.array([[r1, r2, r3, r4]], dtype=np.int8))[0])


@pytest.mark.parametrize(
    ("classes", "action"),
    [
        ((HIGH, HIGH, GOOD, GOOD), FORWARD),  # parallel to the wall at its distance, open ahead
        ((HIGH, HIGH, HIGH, GOOD), LEFT),  # heading away from the wall, or it ends ahead
        ((HIGH, HIGH, GOOD, LOW), RIGHT),  # too close to the wall
        ((HIGH, LOW, GOOD, GOOD), RIGHT),  # something close ahead
        ((HIGH, HIGH, LOW, GOOD), RIGHT),  # closing in on the wall at an angle
        ((HIGH, GOOD, GOOD, GOOD), RIGHT),  # an inner corner coming up
        ((LOW, HIGH, GOOD, GOOD), LEFT),  # close on the front right: away from it
        ((LOW, HIGH, GOOD, LOW), RIGHT),  # ... unless the wall is close too
        ((HIGH, HIGH, GOOD, HIGH), FORWARD),  # the wall is ahead on the left: close in
        ((HIGH, HIGH, HIGH, HIGH), LEFT),  # the wall has ended: round it
    ],
)
def test_hand_written_rule_in_named_states(classes: tuple[int, int, int, int], action: int) -> None:
    """The rule's action, read both from ``rule_action`` and greedily from the follower's ``q``."""
    encoder = StateEncoder(EncoderConfig())
    follower = HandWrittenFollower(2, encoder)
    s = _state(encoder, *classes)
    assert rule_action(*classes) == action
    rng = np.random.default_rng(0)
    assert greedy_action(follower.q[0, s], rng) == greedy_action(follower.q[1, s], rng) == action


def test_hand_written_table_is_one_hot_everywhere() -> None:
    """Exactly one 1 per state: greedy evaluation is the rule, and no state is an all-zero row."""
    table = rule_table(StateEncoder(EncoderConfig()))
    assert table.shape == (81, 3)
    assert np.array_equal(table.sum(axis=1), np.ones(81))
    assert set(np.unique(table).tolist()) == {0.0, 1.0}
    assert {LOW, GOOD, HIGH} == {0, 1, 2}


def test_hand_written_update_changes_nothing_but_visits() -> None:
    """update returns zero TD errors and leaves q byte for byte; visits are counted."""
    encoder = StateEncoder(EncoderConfig())
    follower = make_learner(AgentConfig(algorithm="hand_written"), 3, encoder)
    before = follower.q.tobytes()
    learners = np.array([0, 2], dtype=np.int64)
    s, a = np.array([5, 7], dtype=np.int64), np.array([0, 1], dtype=np.int64)
    follower.begin_episode(learners)
    delta = follower.update(
        learners, s, a, np.array([2.0, -10.0]), s, a, np.array([False, True]), np.zeros(2)
    )
    assert delta.tolist() == [0.0, 0.0]
    assert follower.q.tobytes() == before
    assert follower.visits.sum() == 2 and follower.visits[0, 5, 0] == 1 and follower.visits[2, 7, 1] == 1


def test_hand_written_needs_the_papers_four_regions() -> None:
    """Another region layout has no meaning for the rule: refused when built."""
    five = StateEncoder(
        EncoderConfig(region_bounds_deg=(-45.0, -15.0, 15.0, 45.0, 75.0, 135.0), reward_region=5)
    )
    with pytest.raises(ValueError, match="four regions"):
        HandWrittenFollower(1, five)


def test_hand_written_follows_the_small_room_wall() -> None:
    """Greedy in the rule's table, three 60 s rollouts in the small room: no stall, and the reward region
    GOOD most of the time (10 rollouts of 120 s measured 0.89 when the rule was written)."""
    from wallfollow.run.evaluate import evaluate_policy

    cfg = Config()
    q = rule_table(StateEncoder(cfg.encoder))
    rollouts = evaluate_policy(cfg, GreedyPolicy(q), "small_room", 3, 60.0)
    assert [r.end for r in rollouts] == ["time"] * 3
    good = np.concatenate([r.reward_region_good for r in rollouts])
    assert good.mean() > 0.8


# --- config -----------------------------------------------------------------------------------------------


def _error(overrides: list[str]) -> WallfollowError:
    with pytest.raises(WallfollowError) as info:
        apply_overrides(Config(), overrides)
    return info.value


def test_config_names_the_algorithm_and_trace_keys() -> None:
    """Unknown names are refused with the key and the valid values."""
    err = _error(["agent.algorithm=td0"])
    assert err.where == "agent.algorithm"
    assert err.message == f"must be one of {', '.join(ALGORITHMS)}, got 'td0'"
    err = _error(["agent.trace=eligibility"])
    assert err.where == "agent.trace"
    assert err.message == "must be one of replacing, accumulating, dutch, got 'eligibility'"


def test_config_accepts_every_algorithm_and_trace() -> None:
    """Each name in ALGORITHMS and TRACE_KINDS loads."""
    for name in ALGORITHMS:
        assert apply_overrides(Config(), [f"agent.algorithm={name}"]).agent.algorithm == name
    for trace in TRACE_KINDS:
        assert apply_overrides(Config(), [f"agent.trace={trace}"]).agent.trace == trace


def test_config_refuses_hand_written_on_other_regions() -> None:
    """hand_written with five regions names agent.algorithm."""
    cfg = dataclasses.replace(Config(), agent=AgentConfig(algorithm="hand_written"))
    with pytest.raises(WallfollowError) as info:
        apply_overrides(
            cfg, ["encoder.region_bounds_deg=[-45, -15, 15, 45, 75, 135]", "encoder.reward_region=5"]
        )
    assert info.value.where == "agent.algorithm"
