"""The agent's numba kernels: the epsilon-greedy behaviour and the table updates of L tabular learners.

Arithmetic only; ``agent/behaviour.py`` and the learners validate and allocate. Compiled with bounds checks;
their numpy oracles are in ``tests/naive_learners.py`` and agree bit for bit.
"""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True, boundscheck=True)
def epsilon_greedy(
    q: np.ndarray,
    learners: np.ndarray,
    states: np.ndarray,
    epsilon: np.ndarray,
    uniforms: np.ndarray,
    used: np.ndarray,
    out: np.ndarray,
) -> int:
    """Action of learner n = ``learners[j]`` in ``states[j]`` from its next two uniforms
    u = ``uniforms[n, used[n]]`` in [0, 1): a uniformly random action from u[1] when u[0] < epsilon[j],
    else the greedy action, ties broken uniformly by u[1]. A learner whose uniforms are used up gets
    ``out[j] = -1``; returns how many did."""
    n_actions = q.shape[2]
    missing = 0
    for j in range(learners.shape[0]):
        n = learners[j]
        k = used[n]
        if k >= uniforms.shape[1]:
            out[j] = -1
            missing += 1
            continue
        used[n] = k + 1
        u0, u1 = uniforms[n, k, 0], uniforms[n, k, 1]
        if u0 < epsilon[j]:
            out[j] = min(int(u1 * n_actions), n_actions - 1)
            continue
        row = q[n, states[j]]
        best = row[0]
        ties = 1
        for b in range(1, n_actions):
            if row[b] > best:
                best, ties = row[b], 1
            elif row[b] == best:
                ties += 1
        pick = min(int(u1 * ties), ties - 1)
        for b in range(n_actions):
            if row[b] == best:
                if pick == 0:
                    out[j] = b
                    break
                pick -= 1
    return missing


# --- table updates of L tabular learners (agent/), row j for learner n = learners[j] ---------------------
# Every element is computed with the same operations, in the same order, as the numpy oracles in
# tests/naive_learners.py, so the two agree bit for bit.

TRACE_REPLACING, TRACE_ACCUMULATING, TRACE_DUTCH = 0, 1, 2


@njit(cache=True, inline="always")
def _mark(e: np.ndarray, n: int, s: int, a: int, kind: int, alpha: float) -> None:
    if kind == TRACE_REPLACING:
        e[n, s, a] = 1.0
    elif kind == TRACE_ACCUMULATING:
        e[n, s, a] += 1.0
    else:
        e[n, s, a] = (1.0 - alpha) * e[n, s, a] + 1.0


@njit(cache=True, inline="always")
def _scale(e: np.ndarray, n: int, factor: float) -> None:
    for x in range(e.shape[1]):
        for y in range(e.shape[2]):
            e[n, x, y] *= factor


@njit(cache=True, inline="always")
def _add_scaled(q: np.ndarray, e: np.ndarray, n: int, step: float) -> None:
    for x in range(q.shape[1]):
        for y in range(q.shape[2]):
            q[n, x, y] += step * e[n, x, y]


@njit(cache=True, boundscheck=True)
def sarsa_lambda(
    q: np.ndarray,
    e: np.ndarray,
    visits: np.ndarray,
    learners: np.ndarray,
    s: np.ndarray,
    a: np.ndarray,
    r: np.ndarray,
    s2: np.ndarray,
    a2: np.ndarray,
    terminal: np.ndarray,
    alpha: float,
    gamma: float,
    decay: float,
    kind: int,
    delta_out: np.ndarray,
) -> None:
    """Backward-view Sarsa(lambda): delta = r + gamma Q(s2, a2) - Q(s, a); e <- decay e; mark e(s, a);
    Q += alpha delta e."""
    for j in range(learners.shape[0]):
        n = learners[j]
        q_next = 0.0 if terminal[j] else q[n, s2[j], a2[j]]
        delta = r[j] + gamma * q_next - q[n, s[j], a[j]]
        _scale(e, n, decay)
        _mark(e, n, s[j], a[j], kind, alpha)
        _add_scaled(q, e, n, alpha * delta)
        visits[n, s[j], a[j]] += 1
        delta_out[j] = delta


@njit(cache=True, boundscheck=True)
def true_online_sarsa(
    q: np.ndarray,
    e: np.ndarray,
    q_old: np.ndarray,
    visits: np.ndarray,
    learners: np.ndarray,
    s: np.ndarray,
    a: np.ndarray,
    r: np.ndarray,
    s2: np.ndarray,
    a2: np.ndarray,
    terminal: np.ndarray,
    alpha: float,
    gamma: float,
    decay: float,
    delta_out: np.ndarray,
) -> None:
    """True online Sarsa(lambda) with one-hot features (Sutton and Barto 2018, section 12.8)."""
    for j in range(learners.shape[0]):
        n = learners[j]
        q_sa = q[n, s[j], a[j]]
        q_next = 0.0 if terminal[j] else q[n, s2[j], a2[j]]
        delta = r[j] + gamma * q_next - q_sa
        _scale(e, n, decay)
        _mark(e, n, s[j], a[j], TRACE_DUTCH, alpha)
        correction = q_sa - q_old[n]
        _add_scaled(q, e, n, alpha * (delta + correction))
        q[n, s[j], a[j]] -= alpha * correction
        q_old[n] = q_next
        visits[n, s[j], a[j]] += 1
        delta_out[j] = delta


@njit(cache=True, boundscheck=True)
def q_learning(
    q: np.ndarray,
    visits: np.ndarray,
    learners: np.ndarray,
    s: np.ndarray,
    a: np.ndarray,
    r: np.ndarray,
    s2: np.ndarray,
    terminal: np.ndarray,
    alpha: float,
    gamma: float,
    delta_out: np.ndarray,
) -> None:
    """One-step Q-learning: Q(s, a) += alpha (r + gamma max_b Q(s2, b) - Q(s, a))."""
    for j in range(learners.shape[0]):
        n = learners[j]
        best = 0.0 if terminal[j] else q[n, s2[j]].max()
        delta = r[j] + gamma * best - q[n, s[j], a[j]]
        q[n, s[j], a[j]] += alpha * delta
        visits[n, s[j], a[j]] += 1
        delta_out[j] = delta


@njit(cache=True, boundscheck=True)
def watkins_q(
    q: np.ndarray,
    e: np.ndarray,
    visits: np.ndarray,
    learners: np.ndarray,
    s: np.ndarray,
    a: np.ndarray,
    r: np.ndarray,
    s2: np.ndarray,
    a2: np.ndarray,
    terminal: np.ndarray,
    alpha: float,
    gamma: float,
    decay: float,
    kind: int,
    delta_out: np.ndarray,
) -> None:
    """Watkins's Q(lambda): mark e(s, a); Q += alpha delta e with delta towards max_b Q(s2, b); then
    e <- decay e if a2 is greedy in s2 (before this update), else e <- 0."""
    for j in range(learners.shape[0]):
        n = learners[j]
        best = q[n, s2[j]].max()
        greedy = q[n, s2[j], a2[j]] == best
        delta = r[j] + gamma * (0.0 if terminal[j] else best) - q[n, s[j], a[j]]
        _mark(e, n, s[j], a[j], kind, alpha)
        _add_scaled(q, e, n, alpha * delta)
        _scale(e, n, decay if greedy else 0.0)
        visits[n, s[j], a[j]] += 1
        delta_out[j] = delta


@njit(cache=True, boundscheck=True)
def expected_sarsa(
    q: np.ndarray,
    visits: np.ndarray,
    learners: np.ndarray,
    s: np.ndarray,
    a: np.ndarray,
    r: np.ndarray,
    s2: np.ndarray,
    terminal: np.ndarray,
    epsilon: np.ndarray,
    alpha: float,
    gamma: float,
    delta_out: np.ndarray,
) -> None:
    """Expected Sarsa towards the epsilon-greedy policy of ``epsilon_greedy`` above (ties share its greedy
    mass equally): Q(s, a) += alpha (r + gamma sum_b pi(b | s2) Q(s2, b) - Q(s, a))."""
    n_actions = q.shape[2]
    for j in range(learners.shape[0]):
        n = learners[j]
        row = q[n, s2[j]]
        best = row.max()
        ties = 0
        for b in range(n_actions):
            if row[b] == best:
                ties += 1
        greedy_share = (1.0 - epsilon[j]) / ties
        explore_share = epsilon[j] / n_actions
        expected = 0.0
        for b in range(n_actions):
            expected += (explore_share + (greedy_share if row[b] == best else 0.0)) * row[b]
        delta = r[j] + gamma * (0.0 if terminal[j] else expected) - q[n, s[j], a[j]]
        q[n, s[j], a[j]] += alpha * delta
        visits[n, s[j], a[j]] += 1
        delta_out[j] = delta
