"""Compiled episodes: the per-state loop of training and of greedy evaluation, in one numba call per event.

The loop of one state is the simulator's step and fast state path (``sim/_kernels``), the task's rules
(``task/_kernels``) and the learner's behaviour and update (``agent/_kernels``). Those layers keep their own
kernels and know nothing of each other (sim knows nothing of learning, the agent nothing of the
simulator); this module, in the run layer that already imports all three, is the one place that calls
kernels of other files, and composes their per-robot functions into one compiled loop.

Why its cache cannot go stale: numba's on-disk cache of a function is keyed on the content of the file
that defines it, so a kernel that inlines another file's kernel would keep running the old code after an
edit of that file. The kernels here are therefore compiled with :func:`_kernel`, whose cache is keyed on
the content of this file *and of every module of the package it imports, transitively* (found from the
source with ``ast``, so constants imported from another file count too). Editing any of those files changes
the key, and numba recompiles. ``tests/test_episode_cache.py`` shows a plain cache going stale and this one
not.

Random draws stay exactly those of the step-by-step loop: the kernels draw nothing. A learner runs until it
needs Python (``NEED_UNIFORMS``: its next action needs a fresh block of uniforms; ``NEED_NOISE``: its next
scan needs laser noise; ``NEED_TIE``: a greedy rollout met tied maxima and needs its tie-break) or its
episode ends (the task's end code); the caller draws from the robot's own Generator in the loop's order and
calls again.
"""

from __future__ import annotations

import ast
import hashlib
import math
from collections.abc import Callable
from functools import cache
from pathlib import Path
from typing import Any

import numpy as np
from numba import njit
from numba.core import caching
from numba.core.dispatcher import Dispatcher
from numba.np.random import generator_core

from wallfollow.agent import _kernels as agent_kernels
from wallfollow.sim import _kernels as sim_kernels
from wallfollow.task import _kernels as task_kernels

NEED_UNIFORMS, NEED_NOISE, NEED_TIE = -1, -2, -3  # events; an ended episode: its end code
STEP, UPDATE, FIRST, SENSE = 0, 1, 2, 3  # where a learner is in its loop (``learn``)

# --- a numba cache keyed on this file and every package module it imports --------------------------------


@cache
def _package_files(path: Path) -> tuple[Path, ...]:
    """``path`` and the files of every module of its top-level package it imports, transitively, sorted."""
    root = path.resolve().parent
    while (root.parent / "__init__.py").is_file():
        root = root.parent  # src/wallfollow for this file
    seen: set[Path] = set()
    todo = [path.resolve()]
    while todo:
        f = todo.pop()
        if f not in seen:
            seen.add(f)
            todo.extend(_imported_files(f, root))
    return tuple(sorted(seen))


def _imported_files(f: Path, root: Path) -> list[Path]:
    """The files of the modules of package ``root`` that ``f`` imports (read with ast; relative imports
    resolved against ``f``'s package)."""
    package = list(f.relative_to(root.parent).with_suffix("").parts[:-1])  # e.g. [wallfollow, run]
    out = []
    for node in ast.walk(ast.parse(f.read_text(encoding="utf-8"))):
        names: list[str] = []
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                base = ".".join([*package[: len(package) - node.level + 1], *([base] if base else [])])
            names = [base] + [f"{base}.{a.name}" for a in node.names]
        for name in names:
            parts = name.split(".")
            if parts[0] == root.name:
                base_path = root.joinpath(*parts[1:])
                candidates = (base_path.with_suffix(".py"), base_path / "__init__.py")
                out += [c.resolve() for c in candidates if c.is_file()]
    return out


def _stamp(path: str) -> tuple[tuple[str, str], ...]:
    """(file name, sha256 of its content) of ``path`` and of every package module it imports."""
    out = []
    for f in _package_files(Path(path)):
        out.append((f.name, hashlib.sha256(f.read_bytes()).hexdigest()))
    return tuple(out)


def _locator(base: Any) -> Any:
    """numba's cache locator ``base`` (where the cache lives) with the stamp of :func:`_stamp`."""
    return type(
        f"Dependent{base.__name__}", (base,), {"get_source_stamp": lambda self: _stamp(self._py_file)}
    )


def _numba_locator(name: str) -> Any:
    return getattr(caching, name, None) or getattr(caching, f"_{name}")  # older numba: _Name


class _Impl(caching.CompileResultCacheImpl):
    _locator_classes = [  # noqa: RUF012 (numba reads this class attribute)
        _locator(_numba_locator(name))
        for name in ("UserProvidedCacheLocator", "InTreeCacheLocator", "UserWideCacheLocator")
    ]


class _DependentCache(caching.FunctionCache):
    _impl_class = _Impl


def _kernel(fn: Any, **options: Any) -> Any:
    """``njit(boundscheck=True)`` with the dependency-keyed on-disk cache, without numba's runtime (the
    kernels here allocate nothing, their scratch is the task's: no reference counts) and without the
    C-callable wrapper numba builds for each function unless told not to (nothing takes its address)."""
    chosen: dict[str, Any] = {"boundscheck": True, "_nrt": False, "no_cfunc_wrapper": True, **options}
    dispatcher = njit(**chosen)(fn)
    if isinstance(dispatcher, Dispatcher):  # not under NUMBA_DISABLE_JIT
        # What njit(cache=True) does, with the cache class swapped (numba has no public hook for it).
        dispatcher._cache = _DependentCache(dispatcher.py_func)  # type: ignore[attr-defined,no-untyped-call]
    return dispatcher


def _inner(fn: Any) -> Any:
    """:func:`_kernel` for a function that only compiled code calls: without the wrapper for calls from
    Python, whose unboxing of every argument costs compile time and nothing else."""
    return _kernel(fn, no_cpython_wrapper=True)


# --- one robot's step by the task's rules ---------------------------------------------------------------
# Compile time: numba compiles every jitted function a kernel calls as a library of its own and then
# optimizes the kernel together with everything it links, so each entry point pays for the simulator's
# code again; inlining at numba's level costs typing instead. The step is inlined into the two loops (the
# faster code), the rules and updates are shared compiled functions, and ``noise is None`` (a noise-free
# laser) is decided when numba compiles, so the noisy branch is not even compiled for the fast path.


@_inner
def _noisy_classes(
    ranges: np.ndarray, noise: np.ndarray, sensing: tuple[Any, ...], out_row: np.ndarray, mins: np.ndarray
) -> None:
    """Region classes of one noisy scan: each beam's range plus its noise, clipped to [0, max range] (as
    ``World.scan`` does), and each region's minimum as LOW / GOOD / HIGH (as ``classify_ranges`` does)."""
    region_of_beam, max_range_m, low_m, high_m = sensing
    mins[:] = math.inf
    for b in range(ranges.shape[0]):
        r = region_of_beam[b]
        if r >= 0:
            reading = min(max(ranges[b] + noise[b], 0.0), max_range_m)
            if reading < mins[r]:
                mins[r] = reading
    for r in range(out_row.shape[0]):
        out_row[r] = 0 if mins[r] < low_m else (2 if mins[r] > high_m else 1)


@njit(inline="always")
def _unpack(task: tuple[Any, ...]) -> tuple[Any, ...]:
    """The arrays and numbers of ``task`` (``WallFollowTasks.kernel_args()``), with the index buffer
    ``one`` of its scratch, as one flat tuple, unpacked once per kernel call, outside the per-state loop:
    the loops write the fast step out on these values instead of reading ``task`` again at every state."""
    free_map, body, beams, sensing, poses, stalled, classes, cycle_s, commands, table, cycles = task[:11]
    rules, tracks, sonar = task[11], task[12], task[13]  # sonar: None without a sonar region
    one = task[14][0]
    free, free_body, res, ox, oy = free_map  # the laser's layer and the body's, on one frame
    footprint, radius_m, substep_m, collide = body
    mount, beam_cos, beam_sin = beams
    region_of_beam, max_range_m, low_m, high_m = sensing
    return (
        free, free_body, res, ox, oy, footprint, radius_m, substep_m, collide, mount, beam_cos, beam_sin,
        region_of_beam, max_range_m, low_m, high_m, poses, stalled, classes, cycle_s, commands, table, cycles,
        rules, tracks, sonar, one,
    )  # fmt: skip


@njit(inline="always")
def _noisy_step(
    task: tuple[Any, ...], n: int, a: int, noise: np.ndarray, scratch: tuple[Any, ...]
) -> tuple[int, float, int]:
    """Robot n holds action a for the state's cycles, senses by a full scan plus the noise row ``noise``
    and goes through the task's rules: (next state, reward, end code). A noise-free laser takes the fast
    path instead (the same move and ``step_and_classify``'s fast classes in place of the scan), written out
    in the loops."""
    free_map, body, beams, sensing, poses, stalled, classes, cycle_s, commands, table, cycles = task[:11]
    free, free_body, res, ox, oy = free_map
    footprint, radius_m, substep_m, collide = body
    mount, beam_cos, beam_sin = beams
    max_range_m = sensing[1]
    ranges, mins = scratch
    commands[n, 0], commands[n, 1] = table[a, 0], table[a, 1]
    row = slice(n, n + 1)
    sim_kernels.move(
        free_body, res, ox, oy, poses[row], commands[row], cycle_s, cycles, footprint, radius_m,
        substep_m, collide, stalled[row],
    )  # fmt: skip
    sim_kernels.scan(free, res, ox, oy, poses[row], mount, beam_cos, beam_sin, max_range_m, ranges)
    _noisy_classes(ranges[0], noise, sensing, classes[n], mins)
    return task_kernels.rule_one(n, a, classes, stalled, poses, task[11], task[12])


@njit(inline="always")
def _scratch(task: tuple[Any, ...]) -> tuple[np.ndarray, np.ndarray]:
    """Scratch arrays of :func:`_noisy_step`: one full scan, the regions' minima (the task's own)."""
    return task[14][1], task[14][2]


# --- training: epsilon-greedy episodes of L learners -----------------------------------------------------


@njit(inline="always")
def _fill_uniforms(rng: Any, block: np.ndarray) -> None:
    """``rng.random(out=block)``: the same values in the same order (C order), drawn in the kernel."""
    for i in range(block.shape[0]):
        for c in range(block.shape[1]):
            block[i, c] = rng.random()


# numba's own binding of the bit generator's next_uint32 (what its Generator.integers draws from); tested
# against numpy's Generator.integers in tests/test_episodes.py.
_next_uint32: Callable[[Any], Any] = generator_core.next_uint32


@njit(inline="always")
def _start_index(rng: Any, k: int) -> np.int64:
    """``int(rng.integers(0, k, size=1)[0])`` for 1 <= k <= 2**32, the same value and the same state after
    (numpy's Lemire rejection on the bit generator's 32-bit draws, which use its buffered half-words):
    the start sampler's draw (``StartSampler.sample``), here without compiling numba's general integers."""
    top = np.uint32(k - 1)  # numpy's "rng": the largest offset
    if top == 0:
        return np.int64(0)  # numpy draws nothing for a range of one
    if top == np.uint32(0xFFFFFFFF):
        return np.int64(_next_uint32(rng.bit_generator))
    span = np.uint64(top) + np.uint64(1)
    m = np.uint64(_next_uint32(rng.bit_generator)) * span
    leftover = m & np.uint64(0xFFFFFFFF)
    if leftover < span:
        threshold = (np.uint64(0xFFFFFFFF) - np.uint64(top)) % span
        while leftover < threshold:
            m = np.uint64(_next_uint32(rng.bit_generator)) * span
            leftover = m & np.uint64(0xFFFFFFFF)
    return np.int64(m >> np.uint64(32))  # one type on every path: numba unifies int64 and uint64 to float


@_kernel
def learn(
    task: tuple[Any, ...],
    learner: tuple[Any, ...],
    behaviour: tuple[Any, ...],
    episode: tuple[Any, ...],
    noise: tuple[Any, ...] | None,
    learners: np.ndarray,
    status: np.ndarray,
    rng: Any = None,
    more: tuple[Any, ...] | None = None,
) -> None:
    """Run learner n = ``learners[j]`` (robot n of the task) until its episode ends or it needs a draw:
    ``status[j]`` = the end code, ``NEED_UNIFORMS`` or ``NEED_NOISE``.

    With ``rng``, the Generator of the one learner of ``learners``, the kernel draws its blocks of uniforms
    from it itself, the same values in the same order (it never returns ``NEED_UNIFORMS``). ``more`` =
    (epsilon of every episode of the curriculum (E,), episode index in it (L,), episodes the learner may
    still begin here (L,), start poses (L, 3), the log of the episodes ended here (L, B, 7): start x, y,
    theta, steps, return, distance, end code; its rows used (L,); the stage's start poses (K, 3)): while the
    learner's count is positive, an ended episode is logged and the next one begun (``_next_episode``)
    from a start pose drawn from ``rng`` as the start sampler draws it, and goes on from there (sensed,
    its first action), as ``train.py`` begins one.

    ``task`` is ``WallFollowTasks.kernel_args()``; ``learner`` = (``Learner.rule``, ``Learner.tables``);
    ``behaviour`` = (uniforms (L, block, 2), pairs used (L,)); ``episode`` = (state, action, epsilon,
    return, phase, and the last step's next state, reward and end code), per
    learner, the phase ``FIRST`` at an episode's start (its first action is due), then ``STEP`` and ``UPDATE``
    (the step is done; its next action and the update are due) in turn;
    ``noise`` = (rows drawn, rows read, noise (L, rows, beams)), None for a noise-free laser.
    """
    rule, (q, e, q_old, visits, live, n_live) = learner
    uniforms, used = behaviour
    s, a, eps, ret, phase, p_state, p_reward, p_end = episode
    (free, free_body, res, ox, oy, footprint, radius_m, substep_m, collide, mount, beam_cos, beam_sin,
     region_of_beam, max_range_m, low_m, high_m, poses, stalled, classes, cycle_s, commands, table, cycles,
     rules, tracks, sonar, one) = _unpack(task)  # fmt: skip
    scratch = _scratch(task)
    region_min = scratch[1]
    for j in range(learners.shape[0]):
        n = learners[j]
        while True:
            if phase[n] == STEP or phase[n] == SENSE:  # the step (its outcome kept while the next action
                if noise is None:  # waits for uniforms), or an episode's first sensing (a step of 0 cycles)
                    # The step of _noisy_step by the fast path, written out here (see _unpack).
                    commands[n, 0], commands[n, 1], one[0] = table[a[n], 0], table[a[n], 1], n
                    held = cycles if phase[n] == STEP else cycles - cycles  # one call site: compiled once
                    if phase[n] == SENSE and more is not None:  # at the start pose the caller drew
                        starts = more[3]
                        poses[n, 0], poses[n, 1] = starts[n, 0], starts[n, 1]
                        poses[n, 2] = sim_kernels.wrap_angle(starts[n, 2])  # as World.set_poses does
                    sim_kernels.step_and_classify(
                        free_body, free, res, ox, oy, poses, commands, cycle_s, held, footprint, radius_m,
                        substep_m, collide, mount, beam_cos, beam_sin, region_of_beam, max_range_m, low_m,
                        high_m, sonar, one, stalled, classes, region_min,
                    )  # fmt: skip
                    if phase[n] == SENSE:
                        s[n] = task_kernels.begin_one(n, classes, poses, rules, tracks)
                        phase[n] = FIRST
                        continue
                    p_state[n], p_reward[n], p_end[n] = task_kernels.rule_one(
                        n, a[n], classes, stalled, poses, rules, tracks
                    )
                else:
                    drawn, read, rows = noise
                    if read[n] >= drawn[n]:
                        status[j] = NEED_NOISE
                        break
                    p_state[n], p_reward[n], p_end[n] = _noisy_step(task, n, a[n], rows[n, read[n]], scratch)
                    read[n] += 1
                phase[n] = UPDATE
            k = used[n]
            if k >= uniforms.shape[1]:
                if rng is None:
                    status[j] = NEED_UNIFORMS
                    break
                _fill_uniforms(rng, uniforms[n])
                k = 0
            used[n] = k + 1
            first = phase[n] == FIRST  # the episode's first action, in its first state
            s2, r, end = (s[n], 0.0, 0) if first else (p_state[n], p_reward[n], p_end[n])
            a2 = agent_kernels.act_one(q, n, s2, eps[n], uniforms[n, k, 0], uniforms[n, k, 1])
            phase[n] = STEP
            if first:
                a[n] = a2
                continue
            terminal = end == task_kernels.STALL or end == task_kernels.LOST_WALL
            agent_kernels.update_by_rule(
                rule, q, e, q_old, visits, live, n_live, n, s[n], a[n], r, s2, a2, terminal, eps[n]
            )
            ret[n] += r
            s[n], a[n] = s2, a2  # easy to overlook
            if end != task_kernels.RUNNING:
                if rng is None or more is None or more[2][n] <= 0:
                    status[j] = end
                    break
                _next_episode(n, end, more, episode, learner[1], behaviour, tracks)
                starts, candidates = more[3], more[6]
                pick = _start_index(rng, candidates.shape[0])
                for c in range(3):
                    starts[n, c] = candidates[pick, c]


@_inner
def _next_episode(
    n: int,
    end: int,
    more: tuple[Any, ...],
    episode: tuple[Any, ...],
    tables: tuple[Any, ...],
    behaviour: tuple[Any, ...],
    tracks: tuple[Any, ...],
) -> None:
    """Learner n's episode that ended with ``end`` logged and its next one begun, as the caller's
    end_episodes and begin do (``learn``'s ``more``): it senses first (``SENSE``) where the caller puts it.
    A function of its own, called once an episode."""
    epsilons, index, budget, starts, log, logged = more[:6]
    eps, ret, phase = episode[2], episode[3], episode[4]
    e, q_old, live, n_live = tables[1], tables[2], tables[4], tables[5]
    row = log[n, logged[n]]
    row[0], row[1], row[2], row[3] = starts[n, 0], starts[n, 1], starts[n, 2], tracks[2][n]
    row[4], row[5], row[6] = ret[n], tracks[5][n], end
    logged[n] += 1
    budget[n] -= 1
    index[n] += 1
    eps[n] = epsilons[index[n]]
    for i in range(n_live[n]):  # Learner.begin_episode: the listed traces are the nonzero ones
        e[n, live[n, i, 0], live[n, i, 1]] = 0.0
    n_live[n] = 0
    q_old[n] = 0.0
    behaviour[1][n] = behaviour[0].shape[1]  # EpsilonGreedyBehaviour.restart
    phase[n] = SENSE  # sensed where it stands, then its first action
    ret[n] = 0.0


# --- greedy rollouts of many robots, each on its own Q table ---------------------------------------------


@_inner
def _greedy_action(row: np.ndarray, pick: int) -> tuple[int, int]:
    """(how many actions tie for the maximum of ``row``, the ``pick``-th of them (the first for 0))."""
    best, ties = row[0], 1
    for b in range(1, row.shape[0]):
        if row[b] > best:
            best, ties = row[b], 1
        elif row[b] == best:
            ties += 1
    for b in range(row.shape[0]):
        if row[b] == best:
            if pick <= 0:
                return ties, b
            pick -= 1
    return ties, row.shape[0] - 1  # not reached


@_kernel
def roll_out(
    task: tuple[Any, ...],
    greedy: tuple[Any, ...],
    noise: tuple[Any, ...] | None,
    record: tuple[Any, ...],
    robots: np.ndarray,
    status: np.ndarray,
) -> None:
    """Run robot n = ``robots[j]`` greedily on its table until its episode ends or it needs a draw:
    ``status[j]`` = the end code, ``NEED_TIE`` (its tied actions' count in ``ties[n]``; put the pick in
    ``picks[n]``) or ``NEED_NOISE``.

    ``greedy`` = (Q tables (M, S, A), table of each robot (N,), tie picks (N,), -1 for none, tie counts
    (N,)); ``record`` = (poses (N, T + 1, 3), states (N, T + 1), actions (N, T), rewards (N, T)), row t
    written after the robot's t-th step (row 0 by the caller). ``task`` and ``noise`` as for :func:`learn`.
    """
    q, table_of, picks, ties_out = greedy
    poses_rec, states_rec, actions_rec, rewards_rec = record
    (free, free_body, res, ox, oy, footprint, radius_m, substep_m, collide, mount, beam_cos, beam_sin,
     region_of_beam, max_range_m, low_m, high_m, poses, stalled, classes, cycle_s, commands, table, cycles,
     rules, tracks, sonar, one) = _unpack(task)  # fmt: skip
    scratch = _scratch(task)
    region_min = scratch[1]
    steps, states = tracks[2], tracks[3]
    for j in range(robots.shape[0]):
        n = robots[j]
        while True:
            ties, a = _greedy_action(q[table_of[n], states[n]], picks[n])
            if ties > 1 and picks[n] < 0:
                ties_out[n] = ties
                status[j] = NEED_TIE
                break
            if noise is None:
                # The step of _noisy_step by the fast path, written out here (see _unpack).
                commands[n, 0], commands[n, 1], one[0] = table[a, 0], table[a, 1], n
                sim_kernels.step_and_classify(
                    free_body, free, res, ox, oy, poses, commands, cycle_s, cycles, footprint, radius_m,
                    substep_m, collide, mount, beam_cos, beam_sin, region_of_beam, max_range_m, low_m, high_m,
                    sonar, one, stalled, classes, region_min,
                )  # fmt: skip
                s2, r, end = task_kernels.rule_one(n, a, classes, stalled, poses, rules, tracks)
            else:
                drawn, read, rows = noise
                if read[n] >= drawn[n]:
                    status[j] = NEED_NOISE
                    break
                s2, r, end = _noisy_step(task, n, a, rows[n, read[n]], scratch)
                read[n] += 1
            picks[n] = -1
            t = steps[n]
            for c in range(3):
                poses_rec[n, t, c] = poses[n, c]
            states_rec[n, t] = s2
            actions_rec[n, t - 1] = a
            rewards_rec[n, t - 1] = r
            if end != task_kernels.RUNNING:
                status[j] = end
                break


def cache_key_files() -> tuple[Path, ...]:
    """The files the compiled episodes' cache is keyed on: this one and every package module it imports."""
    return _package_files(Path(__file__))
