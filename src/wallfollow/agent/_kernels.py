"""The agent's numba kernels: the epsilon-greedy behaviour and the table updates of L tabular learners.

Arithmetic only; ``agent/behaviour.py`` and the learners (``agent/base.py``) validate and allocate.
Compiled with bounds checks, the per-learner ones without numba's runtime (they allocate nothing, so no
reference counts per call); their numpy oracles are in ``tests/naive_learners.py`` and agree bit for bit.
The per-learner functions (:func:`act_one`, :func:`update_one`) are called both by the batched kernels here
and by the compiled episodes of ``run/_kernels.py``, so the two cannot drift apart.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, TypeVar, cast

import numpy as np
from numba import njit

_F = TypeVar("_F", bound=Callable[..., Any])


# Compile-time options of every kernel here: numba's on-disk cache, bounds checks, and no C-callable
# wrapper (nothing takes a kernel's address; numba builds one per compiled function unless told not to).
_OPTIONS: dict[str, Any] = {"cache": True, "boundscheck": True, "no_cfunc_wrapper": True}


def _compiled(fn: _F, **options: Any) -> _F:
    """``njit`` with the options above and ``options``."""
    chosen: dict[str, Any] = {**_OPTIONS, **options}
    return cast(_F, njit(**chosen)(fn))


def _inner(fn: _F) -> _F:
    """``njit`` for the per-learner functions, which allocate nothing and only compiled code calls: without
    numba's runtime (option ``_nrt``; no reference counts) and without the wrapper for calls from Python
    (its unboxing of every argument costs compile time and nothing else)."""
    return _compiled(fn, _nrt=False, no_cpython_wrapper=True)


# The table update a learner runs; each learner class names its own.
SARSA_LAMBDA, TRUE_ONLINE_SARSA, Q_LEARNING, WATKINS_Q, EXPECTED_SARSA, COUNT_ONLY = range(6)
Params = tuple[float, float, float, float]  # (alpha, gamma, decay = gamma * lambda, keep)


def rule_slots(code: int, params: Params) -> tuple[Params | None, ...]:
    """The rule ``code`` as :func:`update_one` reads it: one slot per rule, in the order of the codes, its
    ``params`` in the slot of ``code`` and None in the others (all None for COUNT_ONLY). numba decides
    ``slot is None`` when it compiles, so a kernel compiles the one rule it runs, not all five: a learner's
    first compile costs about a second less."""
    return tuple(params if code == rule else None for rule in range(COUNT_ONLY))


@_inner
def act_one(q: np.ndarray, n: int, state: int, epsilon: float, u0: float, u1: float) -> int:
    """Learner n's action in ``state`` from two uniforms in [0, 1): a uniformly random action from u1
    when u0 < epsilon, else the greedy action, ties broken uniformly by u1."""
    n_actions = q.shape[2]
    if u0 < epsilon:
        return min(int(u1 * n_actions), n_actions - 1)
    best = q[n, state, 0]
    ties = 1
    for b in range(1, n_actions):
        if q[n, state, b] > best:
            best, ties = q[n, state, b], 1
        elif q[n, state, b] == best:
            ties += 1
    pick = min(int(u1 * ties), ties - 1)
    for b in range(n_actions):
        if q[n, state, b] == best:
            if pick == 0:
                return b
            pick -= 1
    return n_actions - 1  # not reached: some action equals the maximum


@_compiled
def epsilon_greedy(
    q: np.ndarray,
    learners: np.ndarray,
    states: np.ndarray,
    epsilon: np.ndarray,
    uniforms: np.ndarray,
    used: np.ndarray,
    out: np.ndarray,
) -> int:
    """Action of learner n = ``learners[j]`` in ``states[j]`` (:func:`act_one`) from its next two uniforms
    ``uniforms[n, used[n]]``. A learner whose uniforms are used up gets ``out[j] = -1``; returns how many
    did."""
    missing = 0
    for j in range(learners.shape[0]):
        n = learners[j]
        k = used[n]
        if k >= uniforms.shape[1]:
            out[j] = -1
            missing += 1
            continue
        used[n] = k + 1
        out[j] = act_one(q, n, states[j], epsilon[j], uniforms[n, k, 0], uniforms[n, k, 1])
    return missing


# --- table updates of L tabular learners, learner n -------------------------------------------------------
# Every element is computed with the same operations, in the same order, as the numpy oracles in
# tests/naive_learners.py, so the two agree bit for bit. A visit marks the eligibility of (s, a), after the
# decay, as e(s, a) <- keep * e(s, a) + 1: keep is 0 for a replacing trace, 1 for an accumulating one and
# 1 - alpha for a dutch one (agent/traces.py), so the kernels need no code for the trace kind.
# Each learner lists its nonzero traces, (s, a) pairs in ``live`` (L, S * A, 2), ``n_live`` (L,) of them:
# decaying and adding touch only those (a trace is nonzero for the (s, a) visited this episode, often a
# tenth of the table), and skipping the zeros changes no bit (0 * decay is 0; Q + step * 0 is Q).


@njit(cache=True, inline="always")
def _scale(e: np.ndarray, live: np.ndarray, n_live: np.ndarray, n: int, factor: float) -> None:
    """e <- factor * e for learner n. Only its listed (nonzero) traces are touched, since the rest stay
    0; a trace that reaches 0 leaves the list, so listed <=> nonzero holds after every call."""
    kept = 0
    for i in range(n_live[n]):
        x, y = live[n, i, 0], live[n, i, 1]
        value = e[n, x, y] * factor
        e[n, x, y] = value
        if value != 0.0:
            live[n, kept, 0], live[n, kept, 1] = x, y
            kept += 1
    n_live[n] = kept


@njit(cache=True, inline="always")
def _mark(e: np.ndarray, live: np.ndarray, n_live: np.ndarray, n: int, s: int, a: int, keep: float) -> None:
    """The visit of (s, a): e(s, a) <- keep * e(s, a) + 1 (>= 1), listed if it was 0."""
    if e[n, s, a] == 0.0:
        live[n, n_live[n], 0], live[n, n_live[n], 1] = s, a
        n_live[n] += 1
    e[n, s, a] = keep * e[n, s, a] + 1.0


@njit(cache=True, inline="always")
def _add_scaled(
    q: np.ndarray, e: np.ndarray, live: np.ndarray, n_live: np.ndarray, n: int, step: float
) -> None:
    """Q <- Q + step * e for learner n, on its listed traces: where e is 0, Q + step * 0 is Q itself (Q is
    never -0.0, so not even the sign of a zero changes)."""
    for i in range(n_live[n]):
        x, y = live[n, i, 0], live[n, i, 1]
        q[n, x, y] += step * e[n, x, y]


@njit(cache=True, inline="always")
def _max(q: np.ndarray, n: int, s: int) -> float:
    """max_b Q(s, b) of learner n (a loop: the same number as ``ndarray.max``, and quicker to compile)."""
    best = q[n, s, 0]
    for b in range(1, q.shape[2]):
        if q[n, s, b] > best:
            best = q[n, s, b]
    return best


@njit(cache=True, inline="always")
def _expected(q: np.ndarray, n: int, s2: int, epsilon: float) -> float:
    """sum_b pi(b | s2) Q(s2, b) for the epsilon-greedy policy of :func:`act_one` (ties share its greedy
    mass equally)."""
    n_actions = q.shape[2]
    best = _max(q, n, s2)
    ties = 0
    for b in range(n_actions):
        if q[n, s2, b] == best:
            ties += 1
    greedy_share = (1.0 - epsilon) / ties
    explore_share = epsilon / n_actions
    expected = 0.0
    for b in range(n_actions):
        expected += (explore_share + (greedy_share if q[n, s2, b] == best else 0.0)) * q[n, s2, b]
    return expected


@_inner
def update_one(
    sarsa: Params | None,
    true_online: Params | None,
    q_learning: Params | None,
    watkins: Params | None,
    expected: Params | None,
    q: np.ndarray,
    e: np.ndarray,
    q_old: np.ndarray,
    visits: np.ndarray,
    live: np.ndarray,
    n_live: np.ndarray,
    n: int,
    s: int,
    a: int,
    r: float,
    s2: int,
    a2: int,
    terminal: bool,
    epsilon: float,
) -> float:
    """One step of learner n's rule on (s, a, r, s2, a2); returns the TD error. The first five arguments
    are :func:`rule_slots`: the rule that runs is the one whose (alpha, gamma, decay = gamma * lambda,
    keep) is not None. The rules are written out in the learners' docstrings (``agent/sarsa.py``,
    ``true_online.py``, ``q_learning.py``, ``expected_sarsa.py``); with every slot None (COUNT_ONLY, a
    fixed rule) nothing changes and the error is 0. Every rule counts the visit of (s, a).
    """
    visits[n, s, a] += 1
    if sarsa is not None:
        alpha, gamma, decay, keep = sarsa
        q_next = 0.0 if terminal else q[n, s2, a2]
        delta = r + gamma * q_next - q[n, s, a]
        _scale(e, live, n_live, n, decay)
        _mark(e, live, n_live, n, s, a, keep)
        _add_scaled(q, e, live, n_live, n, alpha * delta)
        return delta
    if true_online is not None:
        alpha, gamma, decay, keep = true_online
        q_sa = q[n, s, a]
        q_next = 0.0 if terminal else q[n, s2, a2]
        delta = r + gamma * q_next - q_sa
        _scale(e, live, n_live, n, decay)
        _mark(e, live, n_live, n, s, a, keep)
        correction = q_sa - q_old[n]
        _add_scaled(q, e, live, n_live, n, alpha * (delta + correction))
        q[n, s, a] -= alpha * correction
        q_old[n] = q_next
        return delta
    if q_learning is not None:
        alpha, gamma = q_learning[0], q_learning[1]
        best = 0.0 if terminal else _max(q, n, s2)
        delta = r + gamma * best - q[n, s, a]
        q[n, s, a] += alpha * delta
        return delta
    if watkins is not None:
        alpha, gamma, decay, keep = watkins
        best = _max(q, n, s2)
        greedy = q[n, s2, a2] == best
        delta = r + gamma * (0.0 if terminal else best) - q[n, s, a]
        _mark(e, live, n_live, n, s, a, keep)
        _add_scaled(q, e, live, n_live, n, alpha * delta)
        _scale(e, live, n_live, n, decay if greedy else 0.0)
        return delta
    if expected is not None:
        alpha, gamma = expected[0], expected[1]
        value = 0.0 if terminal else _expected(q, n, s2, epsilon)
        delta = r + gamma * value - q[n, s, a]
        q[n, s, a] += alpha * delta
        return delta
    return 0.0


@njit(cache=True, inline="always")
def update_by_rule(
    rule: tuple[Params | None, ...],
    q: np.ndarray,
    e: np.ndarray,
    q_old: np.ndarray,
    visits: np.ndarray,
    live: np.ndarray,
    n_live: np.ndarray,
    n: int,
    s: int,
    a: int,
    r: float,
    s2: int,
    a2: int,
    terminal: bool,
    epsilon: float,
) -> float:
    """:func:`update_one` with the learner's ``rule`` (:func:`rule_slots`) spread into its five slots, so
    that callers need not know them."""
    return update_one(
        rule[0], rule[1], rule[2], rule[3], rule[4], q, e, q_old, visits, live, n_live, n, s, a, r, s2, a2,
        terminal, epsilon,
    )  # fmt: skip


@_compiled
def update(
    rule: tuple[Params | None, ...],
    tables: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray],
    learners: np.ndarray,
    s: np.ndarray,
    a: np.ndarray,
    r: np.ndarray,
    s2: np.ndarray,
    a2: np.ndarray,
    terminal: np.ndarray,
    epsilon: np.ndarray,
    delta_out: np.ndarray,
) -> None:
    """:func:`update_one` by ``rule`` (:func:`rule_slots`) for learner ``learners[j]`` on row j of the
    transition arrays; ``tables`` = (Q, traces, Q_old, visits, live traces, their count)."""
    q, e, q_old, visits, live, n_live = tables
    for j in range(learners.shape[0]):
        delta_out[j] = update_by_rule(
            rule, q, e, q_old, visits, live, n_live, learners[j], s[j], a[j], r[j], s2[j], a2[j], terminal[j],
            epsilon[j],
        )  # fmt: skip
