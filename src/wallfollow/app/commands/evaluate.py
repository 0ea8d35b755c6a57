"""``wallfollow evaluate``: greedy rollouts of a run's final Q (or a Q ``.npz``) from seeded start poses,
kept in the run's ``eval/`` (unless ``--no-save``) and printed as a table or JSON."""

from __future__ import annotations

import argparse
import json
import math
import sys
from typing import Any

from wallfollow.app.commands import EXIT_OK
from wallfollow.run.bag_writer import check_new_bag, write_rollout_bag
from wallfollow.run.evaluations import EvaluationResult, evaluate_q
from wallfollow.run.runs import load_policy
from wallfollow.task.task import END_LOST_WALL, END_STALL, END_TIME


def run(args: argparse.Namespace) -> int:
    cfg, q, q_path = load_policy(args.source, args.config)
    cfg = cfg.at_resolution(args.resolution)
    if args.bag is not None:
        check_new_bag(args.bag)  # before the rollouts, not after
    result = evaluate_q(
        cfg, q, q_path, args.world, args.episodes, args.max_s, args.seed, save=not args.no_save
    )
    episodes = [{"sim_s": r.sim_s, "distance_m": r.distance_m, "end": r.end} for r in result.rollouts]
    if args.json:
        print(json.dumps({"q": str(q_path), "world": args.world, "episodes": episodes}, indent=2))
    else:
        print(
            f"{q_path} in {args.world}: {len(episodes)} greedy episodes of at most {args.max_s:g} s "
            f"(evaluation seed {args.seed})"
        )
        print(format_table(result, args.max_s))
    if result.written:
        where = ", ".join(str(p) for p in result.written)
        print(f"wrote {where}", file=sys.stderr if args.json else sys.stdout)
    elif not args.no_save:
        print(f"not saved: {q_path} is not a snapshot in a run directory's q/", file=sys.stderr)
    if args.bag is not None:
        bag = write_rollout_bag(args.bag, cfg, args.world, result.rollouts)
        print(f"wrote {bag.path}: {bag.describe()}", file=sys.stderr if args.json else sys.stdout)
    return EXIT_OK


HEADER = ("start", "x [m]", "y [m]", "θ [°]", "time [s]", "distance [m]", "in band", "end")


def format_table(result: EvaluationResult, max_s: float) -> str:
    """A header, one row per start (its pose, time, distance, share of states in the band, end) and a
    summary line: time in band, how many ran to the time cap beside it (a stall and a lost wall both
    fail), and stalls per 100 m."""
    rows: list[tuple[Any, ...]] = []
    for i, r in enumerate(result.rollouts):
        x, y, theta = (float(v) for v in r.poses[0])
        in_band = float(r.reward_region_good.mean()) if r.reward_region_good.size else 0.0
        rows.append((i, f"{x:.2f}", f"{y:.2f}", f"{math.degrees(theta):.0f}", f"{r.sim_s:.2f}",
                     f"{r.distance_m:.2f}", f"{in_band:.2f}", r.end))  # fmt: skip
    widths = [max(len(str(c)) for c in col) for col in zip(HEADER, *rows, strict=True)]
    lines = ["  ".join(f"{c!s:>{w}}" for c, w in zip(HEADER, widths, strict=True))]
    lines += ["  ".join(f"{c!s:>{w}}" for c, w in zip(row, widths, strict=True)) for row in rows]
    n = len(result.rollouts)
    capped = sum(r.end == END_TIME for r in result.rollouts)
    stalls = sum(r.end == END_STALL for r in result.rollouts)
    lost = sum(r.end == END_LOST_WALL for r in result.rollouts)
    m = result.metrics
    lines.append(
        f"time in band {m['time_in_band']:.2f}, {capped}/{n} ({capped / max(n, 1):.0%}) reached the "
        f"{max_s:g} s cap ({stalls} {'stall' if stalls == 1 else 'stalls'}, {lost} lost "
        f"{'wall' if lost == 1 else 'walls'}), {m['stalls_per_100m']:.2f} stalls per 100 m"
    )
    return "\n".join(lines)
