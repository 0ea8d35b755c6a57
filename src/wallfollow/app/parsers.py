"""The parsers of the commands that look at worlds and runs: world, generate, bench, train, evaluate, view,
plot (each command's work is ``app/commands/NAME.py``)."""

from __future__ import annotations

import argparse
from pathlib import Path

from wallfollow.app.cli_args import (
    CONFIG_NAMES,
    WORLD_NAMES,
    Subparsers,
    add_resolution,
    command,
    completes,
    duration_s,
    positive_float,
    positive_int,
)

# ---------------------------------------------------------------------------------------------------------
# world


def add_world(subparsers: Subparsers) -> None:
    p = command(
        subparsers,
        "world",
        help="inspect a world: extent, grid, robots, lasers, models, start poses, warnings",
        description="Load a built-in world, a Stage .world file or a ROS map_server .yaml and describe the "
        "map wallfollow builds: what the laser sees, what the sonar sees, what the robot's body hits, per "
        "model kind.",
    )
    completes(
        p.add_argument(
            "world", metavar="NAME_OR_PATH", help="built-in world name, .world file or map_server .yaml"
        ),
        *WORLD_NAMES,
    )
    p.add_argument("--json", action="store_true", help="print one JSON object instead of text")
    p.add_argument("--png", metavar="OUT", type=Path, help="draw the map and robots to this PNG file")
    p.add_argument(
        "--stage4-obstacle-return",
        action="store_true",
        help="honour 'obstacle_return 0' on floorplans as Stage 4 does (robots pass through walls)",
    )
    add_resolution(p)


# ---------------------------------------------------------------------------------------------------------
# generate


def add_generate(subparsers: Subparsers) -> None:
    p = command(
        subparsers,
        "generate",
        help="write procedurally generated floor plans as Stage worlds",
        description="Generate buildings (rooms on corridors, 0.8-1.6 m doors, thin partitions, wall ends, "
        "pillars, alcoves, furniture) from seeds; each is DIR/gen-SEED.world, .png and .doors.json.",
    )
    which = p.add_mutually_exclusive_group()
    which.add_argument(
        "--seeds", default="0", metavar="SPEC", help="generator seeds: 0-9 or 0,3,7 (default 0)"
    )
    which.add_argument("--test-set", action="store_true", help="the fixed test set (seeds 1000000-1000009)")
    p.add_argument(
        "--out", type=Path, default=Path("runs") / "maps", help="output directory (default runs/maps)"
    )


# ---------------------------------------------------------------------------------------------------------
# bench


def add_bench(subparsers: Subparsers) -> None:
    p = command(
        subparsers,
        "bench",
        help="benchmark the simulator and learning: scans, states and learners per second",
        description="Time the simulator's kernels on the built-in office and hospital worlds, then N "
        "learners training in lockstep (learnersN_realtime_factor: simulated seconds per wall second per "
        "learner), all on one core.",
    )
    p.add_argument("--json", action="store_true", help="print one JSON object instead of a table")
    p.add_argument(
        "--rounds", type=positive_int, default=5, help="rounds per measurement (median; default 5)"
    )
    p.add_argument("--seed", type=int, default=0, help="seed of the random poses and commands (default 0)")
    p.add_argument(
        "--n-poses", type=positive_int, default=1000, help="robots per batched call, N (default 1000)"
    )
    p.add_argument(
        "--duration-s",
        type=positive_float,
        default=0.4,
        help="seconds per measurement per round (default 0.4)",
    )
    p.add_argument(
        "--learners", type=positive_int, default=1000, help="learners trained in lockstep (default 1000)"
    )
    p.add_argument(
        "--learning-rounds", type=positive_int, default=3, help="rounds of the learning bench (default 3)"
    )
    p.add_argument("--quiet", action="store_true", help="no progress on stderr")


# ---------------------------------------------------------------------------------------------------------
# train


def add_train(subparsers: Subparsers) -> None:
    p = command(
        subparsers,
        "train",
        help="train a wall follower (Sarsa(lambda) by default) through a config's curriculum into a run dir",
        description="Train a learner through every stage of a config (the paper's: small room, office); "
        "with --seeds, one learner per seed in lockstep, each into OUT/seed-N/ and each byte-identical to "
        "training that seed alone. Ctrl-C or SIGTERM stops after the current episode with a checkpoint; "
        "--resume continues a stopped or killed run (or every seed-N/ of a --seeds run) and ends with the "
        "same files as an uninterrupted run.",
    )
    completes(
        p.add_argument("--config", default=None, help="built-in (paper, robust, generalist) or a TOML file"),
        *CONFIG_NAMES,
    )
    seeds = p.add_mutually_exclusive_group()
    seeds.add_argument("--seed", type=int, default=None, help="the run's seed (default: the config's)")
    seeds.add_argument(
        "--seeds", default=None, metavar="SPEC", help="many seeds in lockstep, e.g. 0-99 or 0,3,10-19"
    )
    p.add_argument(
        "--out",
        type=Path,
        default=None,
        help="run directory (default runs/CONFIG-seedN or runs/CONFIG-seeds)",
    )
    p.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="override any config key, e.g. --set agent.gamma=0.9 --set stages.0.episodes=100",
    )
    p.add_argument(
        "--force",
        action="store_true",
        help="replace an existing run directory wallfollow made (whole, once the new one is built)",
    )
    p.add_argument(
        "--resume", type=Path, default=None, metavar="RUN", help="continue RUN from its checkpoint.npz"
    )
    add_resolution(p)
    p.add_argument("--quiet", action="store_true", help="no progress bar")


# ---------------------------------------------------------------------------------------------------------
# evaluate


def add_evaluate(subparsers: Subparsers) -> None:
    p = command(
        subparsers,
        "evaluate",
        help="run a learned policy greedily from seeded start poses and report how each episode ended",
        description="Greedy rollouts of a run's final Q (or a Q .npz) in a world, from seeded start poses: "
        "a table with one row per start and a summary line (or --json). A run's snapshot is measured in "
        "full and kept as RUN/eval/EPISODE-WORLD.json (metrics, how each rollout ended) and .npz "
        "(trajectories, drawn by `wallfollow plot RUN`) unless --no-save.",
    )
    p.add_argument("source", metavar="RUN_OR_NPZ", type=Path, help="a run directory or a Q snapshot .npz")
    completes(
        p.add_argument(
            "--world",
            required=True,
            metavar="NAME_OR_PATH",
            help="built-in world, .world file or map_server .yaml",
        ),
        *WORLD_NAMES,
    )
    p.add_argument("--episodes", type=positive_int, default=10, help="start poses (default 10)")
    p.add_argument("--max-s", type=duration_s, default=120.0, help="simulated seconds cap (default 120)")
    p.add_argument("--seed", type=int, default=0, help="evaluation seed (default 0), independent of training")
    completes(
        p.add_argument(
            "--config", default=None, help="config for a bare .npz (default: the run's, else paper)"
        ),
        *CONFIG_NAMES,
    )
    p.add_argument("--json", action="store_true", help="print one JSON object")
    add_resolution(p)
    p.add_argument("--no-save", action="store_true", help="write nothing into the run's eval/")
    p.add_argument(
        "--bag",
        type=Path,
        default=None,
        metavar="DIR",
        help="also write the rollouts as a ROS 2 bag (MCAP) in the new folder DIR, for Foxglove or RViz",
    )


# ---------------------------------------------------------------------------------------------------------
# view


VIEW_DESCRIPTION = """\
Drive the robot greedily with a run's final Q (or a Q .npz) in a world, one episode after another.
--record writes a GIF or MP4 of the same frames headless instead of opening a window.
Needs the viewer extra: pip install 'wallfollow[viewer]'.

keys in the window:
  space        pause / resume
  n, right     one step (while paused)
  + / -        faster / slower (1/4x to 32x real time)
  b            beams on / off
  r            restart the episode from its start pose
  q, escape    quit

what the window shows:
  the map, the robot (orange) with its heading, its trail (blue), the laser beams coloured by region
  (R1 pink, R2 purple, R3 cyan, R4 green), and each region's wedge (grey bounds, the GOOD band's two
  arcs) labelled with its class: L LOW (red), G GOOD (green), H HIGH (grey). The panel below: each
  region's class, the state, the last step's action (lit) and reward (bar: green right, red left, length
  reward / 10), the current state's Q row (the greedy value, the next action, lit) and a legend.
"""


def add_view(subparsers: Subparsers) -> None:
    p = command(
        subparsers,
        "view",
        help="watch a learned policy live in a pygame window, or record it to a GIF / MP4",
        description=VIEW_DESCRIPTION,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("source", metavar="RUN_OR_NPZ", type=Path, help="a run directory or a Q snapshot .npz")
    completes(
        p.add_argument(
            "--world", default=None, metavar="NAME_OR_PATH", help="world (default: the last stage's)"
        ),
        *WORLD_NAMES,
    )
    p.add_argument("--seed", type=int, default=0, help="seed of the start poses and tie-breaks (default 0)")
    completes(
        p.add_argument(
            "--config", default=None, help="config for a bare .npz (default: the run's, else paper)"
        ),
        *CONFIG_NAMES,
    )
    p.add_argument("--max-s", type=duration_s, default=120.0, help="episode time cap [s] (default 120)")
    p.add_argument(
        "--record", metavar="OUT", type=Path, default=None, help="write OUT.gif or OUT.mp4, no window"
    )
    p.add_argument(
        "--steps", type=positive_int, default=None, help="policy steps to record or watch (default: --max-s)"
    )
    add_resolution(p)
    p.add_argument(
        "--bag",
        type=Path,
        default=None,
        metavar="DIR",
        help="also write the episodes shown as a ROS 2 bag (MCAP) in the new folder DIR, when the view ends",
    )


# ---------------------------------------------------------------------------------------------------------
# plot


def add_plot(subparsers: Subparsers) -> None:
    p = command(
        subparsers,
        "plot",
        help="draw a run's figures: learning curve, value function per snapshot, evaluated trajectories",
        description="Write RUN/figures/*.png (or --out DIR) from a run directory's episodes.csv, q/*.npz "
        "and eval/*.npz (written by `wallfollow evaluate` and `reproduce`). A run without eval/ is "
        "first evaluated: its final Q greedily from 10 seeded starts in its last stage's world, 120 s cap.",
    )
    p.add_argument("run", metavar="RUN", type=Path, help="a run directory")
    p.add_argument("--out", type=Path, default=None, help="folder for the PNGs (default RUN/figures)")
    p.add_argument("--no-evaluate", action="store_true", help="draw no trajectories for a run without eval/")
