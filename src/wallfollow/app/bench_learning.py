"""Learning throughput for ``wallfollow bench``: the protocols one learner trains through, greedy evaluation,
many learners in lockstep, and how long a cold cache takes to compile it all.

* ``train_{paper,robust}_states_per_s`` and ``train_{paper,robust}_s``: one learner (seed 0) through the
  whole protocol of the built-in config, 648 episodes in two worlds, warm (compiled before timing);
* ``evaluate_states_per_s``: robust's learned table, greedy, from 10 starts in the office (120 s cap), the
  starts in one batch;
* ``jit_compile_cold_s``: what a fresh process with an empty numba cache spends compiling every kernel a
  short training and evaluation needs (that run in a new cache directory, less the same run again warm);
* ``learners{N}_robot_states_per_s`` and ``learners{N}_realtime_factor``: N Sarsa(lambda) learners (the
  paper config, seeds 0..N-1) through ``episodes`` epsilon-greedy episodes in small_room with
  ``train_many``: learning steps of all learners per second, and simulated seconds per wall second per
  learner (Stage's headline figure is 1,000 simple robots at about real time, 1x).

Figures are medians over rounds.
"""

from __future__ import annotations

import dataclasses
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable, Sequence
from typing import Any

from wallfollow.config import Config
from wallfollow.config_io import apply_overrides, load_config
from wallfollow.errors import WallfollowError
from wallfollow.run.evaluate import evaluate_many
from wallfollow.run.train import train, train_many

PROTOCOLS = ("paper", "robust")
Progress = Callable[[str], None]  # told what was just done
EVAL_WORLD, EVAL_STARTS, EVAL_CAP_S = "office", 10, 120.0

# A short training and evaluation that needs every kernel a full one does; run in a fresh process.
COMPILE_SCRIPT = """
import json, time
from wallfollow.config_io import apply_overrides, load_config
from wallfollow.run.evaluate import evaluate_many
from wallfollow.run.train import train
cfg = apply_overrides(load_config("paper"), ["stages.0.episodes=1", "stages.1.episodes=1",
                                              "stages.1.max_episode_s=2"])
start = time.perf_counter()
evaluate_many(cfg, [train(cfg).q], "small_room", 1, 2.0)
print(json.dumps(time.perf_counter() - start))
"""


def run_learning_bench(
    n_learners: int = 1000, rounds: int = 3, episodes: int = 3, progress: Progress | None = None
) -> dict[str, Any]:
    """``{f"learners{N}_robot_states_per_s": ..., f"learners{N}_realtime_factor": ..., "time_s": ...}``;
    ``progress`` is told when the learners are compiled and after each round (1 + ``rounds`` calls)."""
    report = progress if progress is not None else (lambda _done: None)
    if n_learners < 1 or rounds < 1 or episodes < 1:
        raise WallfollowError(
            f"learners, rounds and episodes must be >= 1, got {n_learners}, {rounds}, {episodes}"
        )
    t0 = time.perf_counter()
    base = apply_overrides(load_config("paper"), [f"stages.0.episodes={episodes}", "stages.1.episodes=0"])
    train_many([base])  # compile before timing
    report("learning: compiled")
    cfgs = [dataclasses.replace(base, seed=i) for i in range(n_learners)]
    rates, factors = [], []
    for _ in range(rounds):
        start = time.perf_counter()
        results = train_many(cfgs)
        wall_s = time.perf_counter() - start
        rates.append(sum(r.states for r in results) / wall_s)
        factors.append(sum(r.sim_s for r in results) / n_learners / wall_s)
        report(f"learning: {n_learners} learners, round {len(rates)}/{rounds}")
    n = n_learners
    return {
        f"learners{n}_robot_states_per_s": statistics.median(rates),
        f"learners{n}_realtime_factor": statistics.median(factors),
        "rounds": rounds,
        "episodes_per_learner": episodes,
        "time_s": time.perf_counter() - t0,
    }


def protocol_steps(rounds: int, configs: int = len(PROTOCOLS)) -> int:
    """How often ``run_protocol_bench`` calls ``progress``: per config and for the evaluation, the
    compile and every round."""
    return (configs + 1) * (1 + rounds)


def run_protocol_bench(
    rounds: int = 3,
    configs: Sequence[Config] | None = None,
    progress: Progress | None = None,
    reference: Callable[[], float] | None = None,
) -> dict[str, float]:
    """One learner through each protocol, then greedy evaluation of the last one's table: ``{"train_NAME_
    states_per_s", "train_NAME_s" for each config, "evaluate_states_per_s"}`` (medians of ``rounds``);
    ``progress`` is told after each compile and round (``protocol_steps`` calls).

    With ``reference`` (a rate [1/s] of the simulator, measured when called), each training round is
    followed at once by a measurement of it, and ``"train_NAME_vs_reference"`` is the median of the
    rounds' ratios: each round's training rate over the reference taken just after it, so that a slow
    spell of the machine, which can last several seconds, slows both sides of a ratio and not one."""
    report = progress if progress is not None else (lambda _done: None)
    if rounds < 1:
        raise WallfollowError(f"rounds must be at least 1, got {rounds}")
    cfgs = list(configs) if configs is not None else [load_config(name) for name in PROTOCOLS]
    out: dict[str, float] = {}
    q = None
    for cfg in cfgs:
        q = train(cfg).q  # compile, or load the cache, before timing
        report(f"protocol {cfg.name}: compiled")
        rates, walls, ratios = [], [], []
        for r in range(rounds):
            start = time.perf_counter()
            result = train(cfg)
            walls.append(time.perf_counter() - start)
            rates.append(result.states / walls[-1])
            if reference is not None:
                ratios.append(rates[-1] / reference())
            report(f"protocol {cfg.name}, round {r + 1}/{rounds}")
        out[f"train_{cfg.name}_states_per_s"] = statistics.median(rates)
        out[f"train_{cfg.name}_s"] = statistics.median(walls)
        if ratios:
            out[f"train_{cfg.name}_vs_reference"] = statistics.median(ratios)
    if q is not None:
        cfg = cfgs[-1]
        evaluate_many(cfg, [q], EVAL_WORLD, EVAL_STARTS, EVAL_CAP_S)
        report("evaluation: compiled")
        rates = []
        for r in range(rounds):
            start = time.perf_counter()
            (rollouts,) = evaluate_many(cfg, [q], EVAL_WORLD, EVAL_STARTS, EVAL_CAP_S)
            rates.append(sum(ro.actions.size for ro in rollouts) / (time.perf_counter() - start))
            report(f"evaluation, round {r + 1}/{rounds}")
        out["evaluate_states_per_s"] = statistics.median(rates)
    return out


def jit_compile_cold_s(script: str = COMPILE_SCRIPT) -> float:
    """Seconds of compiling with an empty cache: ``script`` (which prints the seconds its work took) run
    in a fresh process with a new numba cache directory, less the same run again with that cache warm."""
    with tempfile.TemporaryDirectory(prefix="wallfollow-numba-") as cache:
        env = {**os.environ, "NUMBA_CACHE_DIR": cache}
        cold = _seconds(script, env)
        warm = _seconds(script, env)
    return cold - warm


def _seconds(script: str, env: dict[str, str]) -> float:
    proc = subprocess.run(
        [sys.executable, "-c", script], capture_output=True, text=True, env=env, check=False, timeout=600
    )
    if proc.returncode != 0:
        raise WallfollowError(f"the compile benchmark failed: {proc.stderr.strip().splitlines()[-1:]}")
    return float(json.loads(proc.stdout.strip().splitlines()[-1]))
