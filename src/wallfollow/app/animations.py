"""Animated trajectories for the reproduce report: per config, its representative seed's final greedy
policy driving through a world, recorded headless by the viewer as ``OUT/figures/CONFIG-WORLD.gif``."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from wallfollow.app.viewer import Viewer, record
from wallfollow.experiments.report_html import Animation
from wallfollow.experiments.reproduce_report import representative_seed
from wallfollow.run.runs import load_policy

SPEEDUP = 2  # the GIFs play at twice real time: one frame in two is kept


def animate_configs(
    out: Path, sim_s: float = 60.0, world: str = "office", seed: int = 0
) -> dict[str, Animation]:
    """One GIF per config of the reproduce output ``out``: the final Q of the seed whose time in band in
    ``world`` is the median (the report's representative seed) for ``sim_s`` simulated seconds from a
    start drawn from ``seed``, episodes following one another. ``{config: Animation}``."""
    results: list[dict[str, Any]] = json.loads((Path(out) / "results.json").read_text(encoding="utf-8"))
    animations = {}
    for name in dict.fromkeys(r["config"] for r in results):
        keys = {k for r in results if r["config"] == name for k in r["evals"] if k.endswith(f"-{world}")}
        if not keys:
            continue
        key = max(keys, key=lambda k: int(k.split("-", 1)[0]))  # the last snapshot evaluated there
        chosen = representative_seed(results, name, key)
        cfg, q, q_path = load_policy(Path(out) / name / f"seed-{chosen}")
        viewer = Viewer(cfg, q, world, seed, max_s=sim_s + cfg.state_s)  # the cap after the last frame
        gif = Path(out) / "figures" / f"{name}-{world}.gif"
        record(viewer, gif, max(1, round(sim_s / cfg.state_s)), every=SPEEDUP)
        animations[name] = Animation(
            gif, f"Animated: {name}, seed {chosen}, greedy with {q_path.name} in {world}, the first "
            f"{sim_s:g} s at {SPEEDUP}x real time (the viewer's frames: wedges, classes, action, Q row)",
        )  # fmt: skip
    return animations
