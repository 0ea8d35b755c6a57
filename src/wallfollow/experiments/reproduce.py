"""``wallfollow reproduce``: the paper's protocol end to end for many seeds and both configs, one report.

A trial is (config, seed): train the curriculum into ``OUT/CONFIG/seed-N/`` (Q snapshots every
``snapshot_every`` episodes), then run the greedy policy of two snapshots from K seeded start poses:

* after stage 1 (600 episodes for the paper): small_room (Fig. 2) and office (Fig. 4);
* after stage 2 (648): office (Fig. 5), hospital (Fig. 6), and small_room for the clean-follower test.

Each evaluation writes ``eval/EPISODE-WORLD.json`` (metrics) and ``.npz`` (trajectories) in the run.
Trials run in a process pool; each is a pure function of its inputs, so the results do not depend on
``--jobs``. The report (``OUT/report.md``) and figures (``OUT/figures/``) are built from those files.
"""

from __future__ import annotations

import json
import math
import os
import platform
import sys
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from wallfollow.config import Config, apply_overrides, load_config, to_toml
from wallfollow.errors import WallfollowError

CONFIGS = ("paper", "robust")
DEFAULT_CAPS_S = {"small_room": 120.0, "office": 300.0, "hospital": 300.0}

METRIC_NAMES = (
    "time_in_band", "stalls_per_100m", "mean_survival_s", "coverage", "mean_speed_mps", "distance_m",
    "oscillation_per_m", "states_visited", "zero_q_share",
)  # fmt: skip
EXTRA_NAMES = (
    "top_room_entry_share", "hallway_oscillation_per_m", "hallway_speed_mps", "elsewhere_oscillation_per_m",
    "elsewhere_speed_mps", "door_passage_share", "door_passages",
)  # fmt: skip


@dataclass(frozen=True)
class EvalSpec:
    """How each snapshot is evaluated."""

    starts: int = 10
    caps_s: dict[str, float] = field(default_factory=lambda: dict(DEFAULT_CAPS_S))
    seed: int = 0  # evaluation seed: the same start poses for every training seed


@dataclass(frozen=True)
class Trial:
    config: str
    seed: int
    overrides: tuple[str, ...]
    run_path: Path
    evals: EvalSpec


def resolve_config(name: str, overrides: Sequence[str], seed: int) -> Config:
    return apply_overrides(load_config(name), [*overrides, f"seed={seed}"])


def eval_plan(cfg: Config) -> list[tuple[int, str]]:
    """(snapshot episode, world) of every evaluation of a trial."""
    first = cfg.stages[0].episodes
    total = sum(s.episodes for s in cfg.stages)
    plan = [(first, "small_room"), (first, "office")]
    if total != first:
        plan += [(total, "small_room"), (total, "office"), (total, "hospital")]
    else:
        plan += [(total, "hospital")]
    return plan


def check_plan(cfg: Config) -> None:
    first = cfg.stages[0].episodes
    if first == 0 or first % cfg.snapshot_every != 0:
        raise WallfollowError(
            f"stage 1 ends at episode {first}, which is not a Q snapshot (snapshot_every = "
            f"{cfg.snapshot_every}); choose episodes and snapshot_every so that it is"
        )


# ---------------------------------------------------------------------------------------------------------
# one trial


def run_trial(trial: Trial, queue: Any = None) -> dict[str, Any]:
    """Train, evaluate, write ``eval/*``; returns {"config", "seed", "evals": {"EP-WORLD": metrics}}."""
    from wallfollow.agent.policy import GreedyPolicy
    from wallfollow.run.evaluate import evaluate_policy, save_rollouts
    from wallfollow.run.metrics import (
        clean_follower,
        extra_metrics,
        hospital_doors,
        json_safe,
        rollout_metrics,
        wall_line_points,
    )
    from wallfollow.run.rundir import RunDir, atomic_write_text, load_q
    from wallfollow.run.train import EpisodeLog, train
    from wallfollow.sim.maps import load_map

    cfg = resolve_config(trial.config, trial.overrides, trial.seed)
    meta = {"config": cfg.name, "seed": cfg.seed, "python": platform.python_version(), "by": "reproduce"}
    run = RunDir.create(trial.run_path, force=True, cfg=cfg, meta=meta)
    pending = [0]

    def progress(_log: EpisodeLog, _states: int) -> None:
        pending[0] += 1
        if queue is not None and pending[0] >= 10:
            queue.put(pending[0])
            pending[0] = 0

    result = train(cfg, run, progress)
    if queue is not None and pending[0]:
        queue.put(pending[0])
    doors = hospital_doors()
    evals: dict[str, Any] = {}
    for episode, world in eval_plan(cfg):
        q, _ = load_q(run.q_path(episode))
        rollouts = evaluate_policy(
            cfg, GreedyPolicy(q), world, trial.evals.starts, trial.evals.caps_s[world], trial.evals.seed
        )
        grid = load_map(world).grid
        line = wall_line_points(grid.occupied, grid.resolution_m, grid.origin_m, cfg.encoder.distance_m)
        metrics: dict[str, Any] = dict(rollout_metrics(rollouts, q, line))
        metrics.update(extra_metrics(world, rollouts, doors))
        metrics["clean_follower"] = clean_follower(rollouts)
        key = f"{episode}-{world}"
        record = {"q": str(run.q_path(episode).name), "episode": episode, "world": world,
                  "starts": trial.evals.starts, "max_s": trial.evals.caps_s[world],
                  "eval_seed": trial.evals.seed, "metrics": json_safe(metrics),
                  "ends": [r.end for r in rollouts]}  # fmt: skip
        atomic_write_text(run.path / "eval" / f"{key}.json", json.dumps(record, indent=2) + "\n")
        save_rollouts(run.path / "eval" / f"{key}.npz", rollouts)
        evals[key] = metrics
        if queue is not None:
            queue.put(1)
    return {"config": trial.config, "seed": trial.seed, "evals": evals, "train_wall_s": result.wall_s,
            "states": result.states}  # fmt: skip


# ---------------------------------------------------------------------------------------------------------
# the job


def reproduce(
    out: Path,
    seeds: int = 10,
    jobs: int | None = None,
    overrides: Sequence[str] = (),
    evals: EvalSpec | None = None,
    configs: Sequence[str] = CONFIGS,
    show_progress: bool = True,
    beyond: Sequence[str] = (),
    beyond_seeds: int | None = None,
) -> Path:
    """Every trial, then (``beyond``: names of ideas in ``beyond.IDEAS``) their sweeps, then the report;
    returns the report's path."""
    from tqdm import tqdm

    evals = evals if evals is not None else EvalSpec()
    jobs = jobs if jobs is not None else (os.cpu_count() or 1)
    if beyond:
        from wallfollow.experiments.beyond import IDEA_NAMES

        unknown = [name for name in beyond if name not in IDEA_NAMES]
        if unknown:  # before any training
            raise WallfollowError(f"--beyond: unknown idea {unknown[0]!r}; known: {', '.join(IDEA_NAMES)}")
    cfgs = {name: resolve_config(name, overrides, 0) for name in configs}
    for cfg in cfgs.values():
        check_plan(cfg)
    trials = [Trial(name, seed, tuple(overrides), out / name / f"seed-{seed}", evals)
              for name in configs for seed in range(seeds)]  # fmt: skip
    per_trial = {n: sum(s.episodes for s in c.stages) + len(eval_plan(c)) for n, c in cfgs.items()}
    total = sum(per_trial[t.config] for t in trials) + 1
    results: list[dict[str, Any]] = []
    with tqdm(total=total, unit="step", desc="reproduce", disable=not show_progress, file=sys.stderr,
              mininterval=0.5) as bar:  # fmt: skip
        if jobs == 1:
            for t in trials:
                results.append(run_trial(t, _BarQueue(bar.update)))
        else:
            import multiprocessing

            with multiprocessing.Manager() as manager:
                queue = manager.Queue()
                with ProcessPoolExecutor(max_workers=jobs) as pool:
                    futures = [pool.submit(run_trial, t, queue) for t in trials]
                    remaining = set(futures)
                    while remaining:
                        _drain(queue, bar.update)
                        done = {f for f in remaining if f.done()}
                        for f in done:
                            results.append(f.result())
                        remaining -= done
                        if remaining:
                            _wait_some(remaining)
                    _drain(queue, bar.update)
        results.sort(key=lambda r: (configs.index(r["config"]), r["seed"]))
    extra: list[str] = []
    if beyond:
        from wallfollow.experiments.beyond import beyond_section, run_beyond

        seeds_b = None if beyond_seeds is None else list(range(beyond_seeds))
        cap_s = evals.caps_s["office"]
        swept = run_beyond(
            out / "beyond", beyond, jobs, overrides, seeds_b, evals.starts, cap_s, show_progress
        )
        extra = beyond_section(swept, out / "beyond", out)
    return write_report(out, results, cfgs, evals, list(overrides), extra)


class _BarQueue:
    def __init__(self, update: Callable[[int], Any]) -> None:
        self.update = update

    def put(self, n: int) -> None:
        self.update(n)


def _drain(queue: Any, update: Callable[[int], Any]) -> None:
    import queue as queue_mod

    while True:
        try:
            update(queue.get_nowait())
        except queue_mod.Empty:
            return


def _wait_some(futures: set[Any]) -> None:
    from concurrent.futures import FIRST_COMPLETED, wait

    wait(futures, timeout=0.5, return_when=FIRST_COMPLETED)


_ = as_completed  # the pool is polled instead, so the bar moves while trials run


# ---------------------------------------------------------------------------------------------------------
# the report


def ci(values: Sequence[float]) -> tuple[float, float, int]:
    """(mean, 95% t half-width, n) over the finite values."""
    from wallfollow.experiments.plots import mean_ci

    x = np.array([v for v in values if v is not None and math.isfinite(v)], dtype=np.float64)
    if x.size == 0:
        return math.nan, math.nan, 0
    mean, half = mean_ci(x)
    return float(mean), float(half), int(x.size)


def _fmt(mean: float, half: float, n: int, digits: int) -> str:
    if n == 0 or not math.isfinite(mean):
        return "-"
    return f"{mean:.{digits}f} ± {half:.{digits}f}"


DIGITS = {"time_in_band": 3, "stalls_per_100m": 2, "mean_survival_s": 1, "coverage": 3, "mean_speed_mps": 3,
          "distance_m": 1, "oscillation_per_m": 2, "states_visited": 1, "zero_q_share": 3,
          "top_room_entry_share": 2, "hallway_oscillation_per_m": 2, "hallway_speed_mps": 3,
          "elsewhere_oscillation_per_m": 2, "elsewhere_speed_mps": 3, "door_passage_share": 2,
          "door_passages": 2, "clean_follower": 2}  # fmt: skip


def _values(results: list[dict[str, Any]], config: str, key: str, metric: str) -> list[float]:
    out = []
    for r in results:
        if r["config"] == config and key in r["evals"] and metric in r["evals"][key]:
            out.append(float(r["evals"][key][metric]))
    return out


def representative_seed(results: list[dict[str, Any]], config: str, key: str) -> int:
    """The seed whose time_in_band at ``key`` is the median (the lower median for an even count)."""
    pairs = sorted((r["evals"][key]["time_in_band"], r["seed"]) for r in results if r["config"] == config)
    return int(pairs[(len(pairs) - 1) // 2][1])


def write_report(
    out: Path,
    results: list[dict[str, Any]],
    cfgs: dict[str, Config],
    evals: EvalSpec,
    overrides: list[str],
    extra: Sequence[str] = (),
) -> Path:
    from wallfollow.experiments.claims import claims_section
    from wallfollow.experiments.plots import (
        pick_snapshots,
        plot_learning_curves,
        plot_trajectories,
        plot_value_function,
    )
    from wallfollow.run.evaluate import load_trajectories
    from wallfollow.run.rundir import RunDir, atomic_write_text, load_q
    from wallfollow.sim.maps import load_map

    figures = out / "figures"
    lines = ['# Reproduction of Hoare, "Learning a Wall Following Behavior using Sarsa(λ)"', ""]
    seeds = sorted({r["seed"] for r in results})
    lines += [
        f"Generated by `wallfollow reproduce`: {len(seeds)} training seeds ({seeds[0]}..{seeds[-1]}) per "
        f"config, configs {', '.join(cfgs)}; greedy evaluation from {evals.starts} seeded start poses "
        f"(evaluation seed {evals.seed}, the same starts for every training seed), time caps "
        + ", ".join(f"{w} {s:g} s" for w, s in evals.caps_s.items())
        + ". Every number is mean ± 95% CI over seeds (t interval, n - 1 degrees of freedom)."
        + (f" Overrides applied to every config: `{' '.join(overrides)}`." if overrides else ""),
        "",
    ]
    plans: dict[str, tuple[int, int]] = {}
    for name, cfg in cfgs.items():
        plan = eval_plan(cfg)
        s1, s2 = plan[0][0], plan[-1][0]
        keys = [f"{e}-{w}" for e, w in plan]
        lines += [f"## Config `{name}`", ""]
        clean1 = _values(results, name, f"{s1}-small_room", "clean_follower")
        clean2 = _values(results, name, f"{s2}-small_room", "clean_follower")
        lines += [
            f"Clean wall follower (`metrics.clean_follower` in small_room: no stall in >= 8 runs and "
            f"reward region GOOD >= 70%): **{int(sum(clean1))}/{len(clean1)} seeds after {s1} episodes, "
            f"{int(sum(clean2))}/{len(clean2)} after {s2}**.",
            "",
            "| metric | " + " | ".join(f"{k.replace('-', ' ep, ')}" for k in keys) + " |",
            "|---|" + "---|" * len(keys),
        ]
        for metric in (*METRIC_NAMES, *EXTRA_NAMES):
            cells = [_fmt(*ci(_values(results, name, k, metric)), DIGITS[metric]) for k in keys]
            if all(c == "-" for c in cells):
                continue
            lines.append(f"| {metric} | " + " | ".join(cells) + " |")
        lines.append("")
        plans[name] = (s1, s2)
        # figures for a representative seed
        seed = representative_seed(results, name, f"{s2}-office")
        run = RunDir(out / name / f"seed-{seed}")
        figs = []
        captions = {
            f"{s1}-small_room": f"Fig. 2: small_room after {s1} episodes",
            f"{s1}-office": f"Fig. 4: office after {s1} episodes",
            f"{s2}-office": f"Fig. 5: office after {s2} episodes",
            f"{s2}-hospital": f"Fig. 6: hospital after {s2} episodes",
        }
        for key, caption in captions.items():
            world = key.split("-", 1)[1]
            grid = load_map(world).grid
            m = next(r for r in results if r["config"] == name and r["seed"] == seed)["evals"][key]
            title = (
                f"{name}, seed {seed}: {caption}\n{m['rollouts']} greedy runs, time in band "
                f"{m['time_in_band']:.2f}, {m['stalls']} stalls, coverage {m['coverage']:.2f}"
            )
            trajectories = load_trajectories(run.path / "eval" / f"{key}.npz")
            p = plot_trajectories(
                grid.occupied, grid.bounds_m, trajectories, figures / f"{name}-{key}.png", title
            )
            figs.append((caption, p))
        snaps = run.snapshots()
        chosen = pick_snapshots([e for e, _ in snaps])
        vf = plot_value_function([(e, *load_q(p)) for e, p in snaps if e in chosen],
                                 figures / f"{name}-value-function.png",
                                 f"Fig. 3: {name}, seed {seed}, value function max_a Q(s, a)")  # fmt: skip
        figs.insert(1, ("Fig. 3: value function and greedy action per state", vf))
        lc = plot_learning_curves([out / name / f"seed-{s}" / "episodes.csv" for s in seeds],
                                  figures / f"{name}-learning-curves.png",
                                  f"{name}: {len(seeds)} seeds, mean and 95% band")  # fmt: skip
        figs.append(("Learning curves, all seeds", lc))
        lines += [
            f"Figures for seed {seed}, the seed whose time_in_band in office after {s2} episodes is the "
            "median (a representative seed, not the best):",
            "",
        ]
        for caption, p in figs:
            lines += [f"**{caption}**", "", f"![{caption}]({p.relative_to(out).as_posix()})", ""]
    lines += claims_section(results, plans)
    lines += list(extra)
    lines += _settings(cfgs)
    lines += ["## Runs", "", "| config | seed | training wall time [s] | states |", "|---|---|---|---|"]
    lines += [f"| {r['config']} | {r['seed']} | {r['train_wall_s']:.1f} | {r['states']:,} |" for r in results]
    lines.append("")
    path = out / "report.md"
    atomic_write_text(path, "\n".join(lines))
    atomic_write_text(out / "results.json", json.dumps(results, indent=1) + "\n")
    return path


def _settings(cfgs: dict[str, Config]) -> list[str]:
    lines = ["## Settings", ""]
    lines += [
        "Values the paper leaves open, as marked `ours` in the built-in config files:",
        "",
    ]
    for name in cfgs:
        try:
            text = resources.files("wallfollow").joinpath("configs", f"{name}.toml").read_text("utf-8")
        except (FileNotFoundError, OSError):
            continue
        ours = [ln.strip() for ln in text.splitlines() if "ours" in ln and "=" in ln.split("#")[0]]
        changed = [ln.strip() for ln in text.splitlines() if "CHANGED" in ln]
        lines += [f"`{name}`:", "", "```", *ours, *changed, "```", ""]
    for name, cfg in cfgs.items():
        summary = f"<details><summary>Resolved config `{name}` (seed varies per run)</summary>"
        lines += [summary, "", "```toml", to_toml(cfg).rstrip(), "```", "", "</details>", ""]
    return lines
