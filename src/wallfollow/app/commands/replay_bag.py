"""``wallfollow replay-bag``: a learned table on a recorded bag's laser scans: the states it would see, the
actions it would take (CSV, optionally a copy of the bag with them added) and the share of scans per state."""

from __future__ import annotations

import argparse
from pathlib import Path

from wallfollow.app.commands import EXIT_OK
from wallfollow.run.bag_replay import Replay, replay_bag, replay_csv, write_replay_bag
from wallfollow.run.rundir import atomic_write_text
from wallfollow.run.runs import load_policy
from wallfollow.task.encoding import CLASS_NAMES, StateEncoder


def default_csv(bag: Path) -> Path:
    """``NAME-replay.csv`` beside the bag ``NAME`` (a folder, ``NAME.mcap`` or ``NAME.bag``)."""
    bag = Path(bag)
    stem = bag.stem if bag.suffix in (".mcap", ".bag", ".db3") else bag.name
    return bag.resolve().parent / f"{stem}-replay.csv"


def run(args: argparse.Namespace) -> int:
    cfg, q, q_path = load_policy(args.q, args.config)
    replay = replay_bag(cfg, q, args.bag_in, args.scan_topic, args.laser_yaw_deg, args.seed)
    csv_path = args.out if args.out is not None else default_csv(args.bag_in)
    atomic_write_text(csv_path, replay_csv(replay))
    print(describe(replay, str(q_path)))
    print(format_shares(replay, StateEncoder(cfg.encoder)))
    written = [str(csv_path)]
    if args.bag is not None:
        written.append(str(write_replay_bag(replay, args.bag, cfg).path))
    print(f"wrote {', '.join(written)}")
    return EXIT_OK


def describe(replay: Replay, q_name: str) -> str:
    """One line: how many scans of which topic and geometry, how the laser's yaw was found, which Q."""
    g = replay.geometry
    lo, hi = g.span_deg()
    m = replay.mount
    flipped = " upside down" if m.flipped else ""
    return (
        f"{replay.bag}: {replay.states.size} scans on {replay.topic} (frame {replay.frame!r}, {g.beams} "
        f"beams from {lo:.4g} to {hi:.4g} deg; laser yaw {m.yaw_deg:.4g} deg{flipped}, {m.source}), "
        f"greedy in {q_name}"
    )


def format_shares(replay: Replay, encoder: StateEncoder) -> str:
    """A header and one row per state met, most frequent first: its regions' classes, scans and share."""
    regions = [f"R{i + 1}" for i in range(encoder.n_regions)]
    lines = ["state  " + "  ".join(f"{r:4s}" for r in regions) + "  scans   share"]
    for state, count, share in replay.shares():
        classes = "  ".join(f"{CLASS_NAMES[c]:4s}" for c in encoder.decode(state))
        lines.append(f"{state:5d}  {classes}  {count:5d}  {share:6.1%}")
    return "\n".join(lines)
