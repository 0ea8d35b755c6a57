"""Learning throughput for ``wallfollow bench``: many learners training in lockstep on one core.

Each round trains ``n_learners`` independent Sarsa(lambda) learners (the paper config, seeds 0..N-1)
through ``episodes`` epsilon-greedy episodes in small_room with ``train_many``: one robot per learner, one
kernel call per state, the learners' rules and updates compiled. The figures are medians over rounds:

* ``learners{N}_robot_states_per_s``: learning steps of all learners per second of wall time;
* ``learners{N}_realtime_factor``: simulated seconds per wall second, per learner (Stage's headline
  figure is 1,000 simple robots at about real time, 1x).
"""

from __future__ import annotations

import dataclasses
import statistics
import time
from typing import Any

from wallfollow.config import apply_overrides, load_config
from wallfollow.errors import WallfollowError
from wallfollow.run.train import train_many


def run_learning_bench(n_learners: int = 1000, rounds: int = 3, episodes: int = 3) -> dict[str, Any]:
    """``{f"learners{N}_robot_states_per_s": ..., f"learners{N}_realtime_factor": ..., "time_s": ...}``."""
    if n_learners < 1 or rounds < 1 or episodes < 1:
        raise WallfollowError(
            f"learners, rounds and episodes must be >= 1, got {n_learners}, {rounds}, {episodes}"
        )
    t0 = time.perf_counter()
    base = apply_overrides(load_config("paper"), [f"stages.0.episodes={episodes}", "stages.1.episodes=0"])
    train_many([base])  # compile before timing
    cfgs = [dataclasses.replace(base, seed=i) for i in range(n_learners)]
    rates, factors = [], []
    for _ in range(rounds):
        start = time.perf_counter()
        results = train_many(cfgs)
        wall_s = time.perf_counter() - start
        rates.append(sum(r.states for r in results) / wall_s)
        factors.append(sum(r.sim_s for r in results) / n_learners / wall_s)
    n = n_learners
    return {
        f"learners{n}_robot_states_per_s": statistics.median(rates),
        f"learners{n}_realtime_factor": statistics.median(factors),
        "rounds": rounds,
        "episodes_per_learner": episodes,
        "time_s": time.perf_counter() - t0,
    }
