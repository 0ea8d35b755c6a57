"""Animated trajectories for the reproduce report: per config, its representative seed's final greedy
policy driving through a world, recorded headless by the viewer as ``OUT/figures/CONFIG-WORLD.gif``."""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from wallfollow.app.viewer import Viewer, record
from wallfollow.experiments.report_html import Animation
from wallfollow.experiments.reproduce_report import representative_seed
from wallfollow.experiments.runner import Report, run_all
from wallfollow.run.runs import load_policy

SPEEDUP = 2  # the GIFs play at twice real time: one frame in two is kept


@dataclass(frozen=True)
class _Recording:
    """One config's animation: its run folder's seed and the evaluation it is the representative of."""

    out: Path
    name: str
    seed: int
    sim_s: float
    world: str
    eval_seed: int


def animate_configs(
    out: Path, sim_s: float = 60.0, world: str = "office", seed: int = 0, jobs: int | None = 1
) -> dict[str, Animation]:
    """One GIF per config of the reproduce output ``out``: the final Q of the seed whose time in band in
    ``world`` is the median (the report's representative seed) for ``sim_s`` simulated seconds from a
    start drawn from ``seed``, episodes following one another; the configs recorded on ``jobs``
    processes (None: every core, as ``runner.run_all``). ``{config: Animation}``, in the configs' order."""
    results: list[dict[str, Any]] = json.loads((Path(out) / "results.json").read_text(encoding="utf-8"))
    recordings = []
    for name in dict.fromkeys(r["config"] for r in results):
        keys = {k for r in results if r["config"] == name for k in r["evals"] if k.endswith(f"-{world}")}
        if not keys:
            continue
        key = max(keys, key=lambda k: int(k.split("-", 1)[0]))  # the last snapshot evaluated there
        chosen = representative_seed(results, name, key)
        recordings.append(_Recording(Path(out), name, chosen, sim_s, world, seed))
    done = dict(run_all(record_config, recordings, jobs))
    return {rec.name: done[rec.name] for rec in recordings}


def record_config(rec: _Recording, report: Report | None = None) -> tuple[str, Animation]:
    """(config name, its animation), the GIF written: a piece of work for ``runner.run_all``."""
    cfg, q, q_path = load_policy(rec.out / rec.name / f"seed-{rec.seed}")
    cap_s = rec.sim_s + cfg.state_s  # the cap after the last frame
    viewer = Viewer(cfg, q, rec.world, rec.eval_seed, max_s=cap_s)
    gif = rec.out / "figures" / f"{rec.name}-{rec.world}.gif"
    record(viewer, gif, max(1, round(rec.sim_s / cfg.state_s)), every=SPEEDUP)
    return rec.name, Animation(
        gif, f"Animated: {rec.name}, seed {rec.seed}, greedy with {q_path.name} in {rec.world}, the first "
        f"{rec.sim_s:g} s at {SPEEDUP}x real time (the viewer's frames: wedges, classes, action, Q row)",
    )  # fmt: skip
