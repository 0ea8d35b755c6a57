"""Numpy oracles of the learners' table updates: whole-array expressions, obviously the textbook rules.

Each takes a learner object (for its arrays and constants) and does to them what its compiled update in
``wallfollow._kernels`` must do, bit for bit; ``tests/test_algorithms.py`` compares the two.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

IntArray = NDArray[np.int64]
FloatArray = NDArray[np.float64]


def rows(learners: IntArray, n_learners: int) -> slice | IntArray:
    return slice(None) if learners.size == n_learners else learners


def mark(traces: FloatArray, learners: IntArray, s: IntArray, a: IntArray, trace: str, alpha: float) -> None:
    """replacing e = 1; accumulating e += 1; dutch e = (1 - alpha) e + 1 (after the decay)."""
    if trace == "replacing":
        traces[learners, s, a] = 1.0
    elif trace == "accumulating":
        traces[learners, s, a] += 1.0
    else:
        traces[learners, s, a] = (1.0 - alpha) * traces[learners, s, a] + 1.0


def expectation(q_rows: FloatArray, epsilon: FloatArray) -> FloatArray:
    """sum_b pi(b) Q(b) with pi epsilon-greedy, ties sharing the greedy mass, summed over b in order."""
    n_actions = q_rows.shape[1]
    ties = q_rows == q_rows.max(axis=1)[:, None]
    greedy_share = (1.0 - epsilon) / ties.sum(axis=1)
    explore_share = epsilon / n_actions
    out: FloatArray = np.zeros(q_rows.shape[0])
    for b in range(n_actions):
        out += (explore_share + np.where(ties[:, b], greedy_share, 0.0)) * q_rows[:, b]
    return out


def update(
    agent: Any,
    learners: IntArray,
    s: IntArray,
    a: IntArray,
    r: FloatArray,
    s2: IntArray,
    a2: IntArray,
    terminal: NDArray[np.bool_],
    epsilon: FloatArray,
) -> FloatArray:
    """The oracle update of ``agent``'s algorithm (chosen by its class name)."""
    kind = type(agent).__name__
    q = agent.q
    sel = rows(learners, q.shape[0])
    delta: FloatArray
    if kind == "SarsaLambda":
        e = agent.traces
        target = r + agent.gamma * np.where(terminal, 0.0, q[learners, s2, a2])
        delta = target - q[learners, s, a]
        e[sel] *= agent.gamma * agent.lam
        mark(e, learners, s, a, agent.trace, agent.alpha)
        q[sel] += (agent.alpha * delta)[:, None, None] * e[sel]
    elif kind == "TrueOnlineSarsa":
        z = agent.traces
        q_sa = q[learners, s, a]
        q_next = np.where(terminal, 0.0, q[learners, s2, a2])
        delta = r + agent.gamma * q_next - q_sa
        z[sel] *= agent.gamma * agent.lam
        mark(z, learners, s, a, "dutch", agent.alpha)
        correction = q_sa - agent.q_old[learners]
        q[sel] += (agent.alpha * (delta + correction))[:, None, None] * z[sel]
        q[learners, s, a] -= agent.alpha * correction
        agent.q_old[learners] = q_next
    elif kind == "QLearning":
        target = r + agent.gamma * np.where(terminal, 0.0, q[learners, s2].max(axis=1))
        delta = target - q[learners, s, a]
        q[learners, s, a] += agent.alpha * delta
    elif kind == "WatkinsQ":
        e = agent.traces
        q_next = q[learners, s2]
        best = q_next.max(axis=1)
        greedy = q_next[np.arange(learners.size), a2] == best
        target = r + agent.gamma * np.where(terminal, 0.0, best)
        delta = target - q[learners, s, a]
        mark(e, learners, s, a, agent.trace, agent.alpha)
        q[sel] += (agent.alpha * delta)[:, None, None] * e[sel]
        e[sel] *= np.where(greedy, agent.gamma * agent.lam, 0.0)[:, None, None]
    elif kind == "ExpectedSarsa":
        target = r + agent.gamma * np.where(terminal, 0.0, expectation(q[learners, s2], epsilon))
        delta = target - q[learners, s, a]
        q[learners, s, a] += agent.alpha * delta
    elif kind == "HandWrittenFollower":
        delta = np.zeros(learners.size)
    else:
        raise ValueError(f"no oracle for {kind}")
    agent.visits[learners, s, a] += 1
    return delta
