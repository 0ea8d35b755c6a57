"""Simulator throughput on the built-in worlds, and in the same run the protocols' training and evaluation
throughput, as one JSON-ready dict (``wallfollow bench``).

Every simulator figure is a rate (work units per second of wall-clock time on one core), the median over
``rounds`` rounds; each round times repeated calls for about ``duration_s``. Rounds interleave the
measurements so that a slow moment of the machine does not hit one figure only. The learning figures
(``bench_learning.py``) follow in the same process. Their ratio to the simulator's
(``train_*_vs_fast_near_wall``: one learner's states per second over the office's fast states near a wall)
pairs the two within each round: every training round is followed at once by a measurement of the
office's near-wall rate, and the figure is the median of the rounds' ratios, so that it compares numbers
taken on the same machine at the same time (a slow spell of these machines can last seconds and slow one
side of a ratio of two medians taken a minute apart by a third).
"""

from __future__ import annotations

import math
import platform
import statistics
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from importlib import metadata
from typing import Any

import numpy as np
from numpy.typing import NDArray

from wallfollow.app.bench_learning import (
    PROTOCOLS,
    Progress,
    jit_compile_cold_s,
    protocol_steps,
    run_protocol_bench,
)
from wallfollow.errors import WallfollowError
from wallfollow.sim.grid import OccupancyGrid
from wallfollow.sim.laser import RangeRegions
from wallfollow.sim.maps import load_map
from wallfollow.sim.starts import StartSampler
from wallfollow.sim.world import World

FloatArray = NDArray[np.float64]

BENCH_WORLDS = ("office", "hospital")
REGIONS = RangeRegions((-45.0, -15.0, 15.0, 75.0, 135.0), 0.5, 1.0)  # the paper's four regions, classes
FORWARD_CMD = (0.3, 0.0)  # (v [m/s], omega [rad/s])
ACTION_CMDS = np.array([[0.3, 0.0], [0.05, 0.6], [0.05, -0.6]])  # forward, turn left, turn right
CYCLES_PER_STATE = 5  # control cycles per learning step (0.25 s of simulated time)
MIN_CLEARANCE_M = 0.4  # random free poses keep this far from any obstacle (the body fits)
CYCLES_PER_RESET = 100  # step benchmarks put robots back at their starts every 5 s simulated ...
STATES_PER_RESET = 20  # ... so that they measure driving, not sitting stalled against a wall

# Documented per-world keys, in table order, with their units.
METRICS: tuple[tuple[str, str], ...] = (
    ("full_scans_per_s", "full 181-beam 8 m scans / s (N poses per call)"),
    ("fast_states_per_s", "fast states / s, random free poses"),
    ("fast_states_near_wall_per_s", "fast states / s, start poses (0.75 m from a wall)"),
    ("cycles_per_s", "control cycles / s, one robot, one call per cycle"),
    ("cycles_per_s_kernel", "robot-cycles / s, N robots in one call"),
    ("batch1000_robot_states_per_s", "robot-states / s, N robots, step_classify"),
    ("single_robot_states_per_s", "states / s, one robot, step_classify"),
)


def random_free_poses(
    grid: OccupancyGrid, rng: np.random.Generator, n: int, min_clearance_m: float = MIN_CLEARANCE_M
) -> FloatArray:
    """``n`` poses (n, 3): uniform points in free cells at least ``min_clearance_m`` from any obstacle,
    uniform headings [rad]."""
    iy, ix = np.nonzero(~grid.occupied & (grid.clearance_m >= min_clearance_m))
    if iy.size == 0:
        raise WallfollowError(f"no free cell with {min_clearance_m} m clearance to place robots in", "map")
    pick = rng.integers(0, iy.size, size=n)
    x0, y0 = grid.origin_m
    res = grid.resolution_m
    x = x0 + (ix[pick] + rng.random(n)) * res
    y = y0 + (iy[pick] + rng.random(n)) * res
    theta = rng.uniform(-math.pi, math.pi, size=n)
    return np.stack([x, y, theta], axis=1)


def _rate(work: Callable[[], int], duration_s: float) -> float:
    """Work units per second: calls ``work`` (which returns the units it did) for about ``duration_s``."""
    done = 0
    t0 = time.perf_counter()
    while True:
        done += work()
        elapsed = time.perf_counter() - t0
        if elapsed >= duration_s:
            return done / elapsed


@dataclass
class _WorldBench:
    """Poses, commands and worlds for one map, built before any timing starts; one method per figure,
    each returning the work units it did."""

    name: str
    n: int
    at_free: World  # n robots at random free poses
    at_starts: World  # n robots at start poses
    mover_n: World
    mover_1: World
    starts: FloatArray
    one_start: FloatArray
    cmds_n: FloatArray  # (STATES_PER_RESET, n, 2): one of the three actions per robot and state
    cmds_1: FloatArray
    forward_n: FloatArray
    forward_1: FloatArray

    @property
    def measurements(self) -> dict[str, Callable[[], int]]:
        return {
            "full_scans_per_s": self.full_scans,
            "fast_states_per_s": self.fast_states,
            "fast_states_near_wall_per_s": self.fast_states_near_wall,
            "cycles_per_s": self.cycles_single,
            "cycles_per_s_kernel": self.cycles_kernel,
            "batch1000_robot_states_per_s": self.states_batch,
            "single_robot_states_per_s": self.states_single,
        }

    def full_scans(self) -> int:
        self.at_free.scan()
        return self.n

    def fast_states(self) -> int:
        self.at_free.classify(REGIONS)
        return self.n

    def fast_states_near_wall(self) -> int:
        self.at_starts.classify(REGIONS)
        return self.n

    def cycles_single(self) -> int:
        self.mover_1.set_poses(self.one_start)
        for _ in range(CYCLES_PER_RESET):
            self.mover_1.step(self.forward_1, 1)
        return CYCLES_PER_RESET

    def cycles_kernel(self) -> int:
        self.mover_n.set_poses(self.starts)
        self.mover_n.step(self.forward_n, CYCLES_PER_RESET)
        return CYCLES_PER_RESET * self.n

    def states_batch(self) -> int:
        self.mover_n.set_poses(self.starts)
        for k in range(STATES_PER_RESET):
            self.mover_n.step_classify(self.cmds_n[k], CYCLES_PER_STATE, REGIONS)
        return STATES_PER_RESET * self.n

    def states_single(self) -> int:
        self.mover_1.set_poses(self.one_start)
        for k in range(STATES_PER_RESET):
            self.mover_1.step_classify(self.cmds_1[k], CYCLES_PER_STATE, REGIONS)
        return STATES_PER_RESET


def _prepare(name: str, n_poses: int, rng: np.random.Generator) -> _WorldBench:
    loaded = load_map(name)
    grid = loaded.grid
    free = random_free_poses(grid, rng, n_poses)
    starts = StartSampler(grid, where=str(loaded.spec.path)).sample(rng, n_poses)
    cmds_n = np.ascontiguousarray(
        ACTION_CMDS[rng.integers(0, len(ACTION_CMDS), size=(STATES_PER_RESET, n_poses))]
    )
    forward_n = np.tile(np.asarray(FORWARD_CMD), (n_poses, 1))

    def world(n: int, poses: FloatArray | None = None) -> World:
        out = World(grid, n_robots=n, collisions=loaded.collisions)
        if poses is not None:
            out.set_poses(poses)
        return out

    bench = _WorldBench(
        name, n_poses, world(n_poses, free), world(n_poses, starts), world(n_poses), world(1), starts,
        starts[:1].copy(), cmds_n, np.ascontiguousarray(cmds_n[:, :1, :]), forward_n, forward_n[:1].copy(),
    )  # fmt: skip
    # Warm the JIT (compiles, or loads numba's cache) with one tiny call of each kernel.
    warm = world(1, bench.one_start)
    warm.scan()
    warm.classify(REGIONS)
    warm.step(bench.forward_1, 1)
    warm.step_classify(bench.cmds_1[0], CYCLES_PER_STATE, REGIONS)
    return bench


def bench_steps(worlds: int, rounds: int, learning: bool = True) -> int:
    """How often ``run_bench`` calls ``progress``: per world its setup and every measurement of every
    round; with ``learning``, the protocol bench's steps and the cold compile."""
    return worlds * (1 + rounds * len(METRICS)) + (protocol_steps(rounds) + 1 if learning else 0)


def _cpu_name() -> str:
    try:
        with open("/proc/cpuinfo", encoding="utf-8") as fh:
            for line in fh:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def run_bench(
    worlds: Sequence[str] = BENCH_WORLDS,
    rounds: int = 5,
    seed: int = 0,
    n_poses: int = 1000,
    duration_s: float = 0.4,
    learning: bool = True,
    progress: Progress | None = None,
) -> dict[str, Any]:
    """Benchmark the simulator on each world; returns ``{world: {metric: rate}, "meta": {...}}`` and, with
    ``learning``, the protocol figures of ``bench_learning`` (single numbers, top level).

    Args:
        worlds: built-in world names or world files.
        rounds: rounds per measurement; each figure is the median over them.
        seed: seed of the random poses and commands.
        n_poses: robots (poses) per batched kernel call, N.
        duration_s: wall-clock time [s] each measurement runs for in each round.
        learning: also time the protocols, evaluation and a cold compile (``bench_learning``).
        progress: called with what was just done, after each world is set up, each measurement, each
            protocol round and the cold compile (``bench_steps`` calls in all).
    """
    if rounds < 1:
        raise WallfollowError(f"rounds must be at least 1, got {rounds}")
    if n_poses < 1:
        raise WallfollowError(f"n_poses must be at least 1, got {n_poses}")
    t0 = time.perf_counter()
    rng = np.random.default_rng(seed)
    report = progress if progress is not None else (lambda _done: None)
    benches = []
    for name in worlds:
        benches.append(_prepare(name, n_poses, rng))
        report(f"{name}: set up")
    samples: dict[str, dict[str, list[float]]] = {b.name: {k: [] for k in b.measurements} for b in benches}
    for r in range(rounds):
        for b in benches:
            for key, work in b.measurements.items():
                samples[b.name][key].append(_rate(work, duration_s))
                report(f"{b.name}: {key}, round {r + 1}/{rounds}")
    result: dict[str, Any] = {
        name: {key: statistics.median(vals) for key, vals in per.items()} for name, per in samples.items()
    }
    if learning:
        office = next((b for b in benches if b.name == "office"), None)
        reference = None if office is None else (lambda: _rate(office.fast_states_near_wall, duration_s))
        learned = run_protocol_bench(rounds, progress=report, reference=reference)
        for name in PROTOCOLS:  # each round's training over the office's near-wall rate just after it
            paired = learned.pop(f"train_{name}_vs_reference", None)
            if paired is not None:
                learned[f"train_{name}_vs_fast_near_wall"] = paired
        result.update(learned)
        result["jit_compile_cold_s"] = jit_compile_cold_s()
        report("cold compile")
    result["meta"] = {
        "rounds": rounds,
        "n_poses": n_poses,
        "duration_s": duration_s,
        "seed": seed,
        "python": sys.version.split()[0],
        "numba": metadata.version("numba"),
        "numpy": np.__version__,
        "cpu": _cpu_name(),
        "time_s": time.perf_counter() - t0,
    }
    return result


def format_bench(result: dict[str, Any]) -> str:
    """A readable table of :func:`run_bench`'s result: one row per metric, one column per world."""
    names = [k for k in result if k != "meta" and isinstance(result[k], dict)]
    keys = list(dict.fromkeys(k for n in names for k in result[n]))  # documented order, then extras
    label_width = max(len(k) for k in keys) if keys else 10
    head = f"{'':<{label_width}}" + "".join(f"{n:>16}" for n in names)
    lines = [head, "-" * len(head)]
    for key in keys:
        cells = "".join(f"{result[n][key]:>16,.0f}" if key in result[n] else f"{'-':>16}" for n in names)
        lines.append(f"{key:<{label_width}}{cells}")
    for key, value in result.items():  # single figures added by other benchmarks (learning)
        if key != "meta" and not isinstance(value, dict):
            lines.append(f"{key:<{label_width}}{value:>16,.1f}")
    meta = result.get("meta", {})
    if meta:
        lines.append("")
        lines.append(
            f"median of {meta.get('rounds')} rounds, N={meta.get('n_poses')}; python {meta.get('python')}, "
            f"numba {meta.get('numba')}, numpy {meta.get('numpy')}; {meta.get('cpu')}; "
            f"{meta.get('time_s', 0.0):.1f} s"
        )
    return "\n".join(lines)
