"""``wallfollow view``: a greedy policy live in a pygame window, or recorded to a GIF / MP4."""

from __future__ import annotations

import argparse

from wallfollow.app.commands import EXIT_OK
from wallfollow.app.viewer import Viewer, record, run_window
from wallfollow.run.bag_writer import check_new_bag, write_rollout_bag
from wallfollow.run.runs import load_policy


def run(args: argparse.Namespace) -> int:
    cfg, q, q_path = load_policy(args.source, args.config)
    cfg = cfg.at_resolution(args.resolution)
    world = args.world if args.world is not None else cfg.stages[-1].world
    if args.bag is not None:
        check_new_bag(args.bag)
    viewer = Viewer(cfg, q, world, args.seed, args.max_s)
    if args.record is not None:
        steps = args.steps if args.steps is not None else max(1, round(args.max_s / cfg.state_s))
        frames = record(viewer, args.record, steps)
        print(f"wrote {args.record}: {frames} frames of {q_path} in {world}")
    else:
        run_window(viewer, args.steps)
    if args.bag is not None:  # the episodes shown, the one running when the view ended included
        bag = write_rollout_bag(args.bag, cfg, world, viewer.recorder.rollouts())
        print(f"wrote {bag.path}: {bag.describe()}")
    return EXIT_OK
