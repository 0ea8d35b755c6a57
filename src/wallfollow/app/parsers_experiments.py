"""The parsers of the commands that run experiments and list what there is: reproduce, sweep, list, config,
replay-bag (each command's work is ``app/commands/NAME.py``)."""

from __future__ import annotations

from pathlib import Path

from wallfollow.app.cli_args import (
    CONFIG_NAMES,
    SWEEP_NAMES,
    Subparsers,
    command,
    completes,
    duration_s,
    finite_float,
    non_negative_float,
    positive_int,
)

# ---------------------------------------------------------------------------------------------------------
# reproduce


def add_reproduce(subparsers: Subparsers) -> None:
    p = command(
        subparsers,
        "reproduce",
        help="the paper's protocol end to end for N seeds of each config: train, evaluate, report",
        description="Train the configs (paper, robust and generalist by default) for N seeds each (in "
        "parallel), evaluate the snapshots after stage 1 and after the last stage in small_room, office and "
        "hospital beside the hand-written rule, and write DIR/report.md with a summary (cap share, time in "
        "band, stalls), the metrics (mean [95% interval] over seeds), Figs. 2-6 per config and a verdict "
        "per paper claim, and the same as one self-contained DIR/report.html with an animated trajectory "
        "per config.",
    )
    p.add_argument("--seeds", type=positive_int, default=10, help="training seeds per config (default 10)")
    p.add_argument("--out", type=Path, default=Path("runs/reproduce"), help="output folder")
    p.add_argument(
        "--force",
        action="store_true",
        help="replace an existing output folder wallfollow made, whole, once the new one is complete",
    )
    p.add_argument("--jobs", type=positive_int, default=None, help="processes (default: CPU count)")
    p.add_argument(
        "--configs",
        default="paper,robust,generalist",
        metavar="LIST",
        help="comma-separated built-in configs or TOML files, each reported under its `name` "
        "(default paper,robust,generalist)",
    )
    p.add_argument(
        "--no-rule",
        dest="rule",
        action="store_false",
        help="leave out the hand-written rule (the reference line, on robust's body)",
    )
    p.add_argument(
        "--set", action="append", default=[], metavar="KEY=VALUE", help="config override for every config"
    )
    p.add_argument("--starts", type=positive_int, default=10, help="evaluation start poses, K (default 10)")
    p.add_argument("--eval-seed", type=int, default=0, help="evaluation seed (default 0)")
    p.add_argument("--cap-small-room", type=duration_s, default=120.0, help="eval cap [s] (120)")
    p.add_argument("--cap-office", type=duration_s, default=300.0, help="eval cap [s] (300)")
    p.add_argument("--cap-hospital", type=duration_s, default=300.0, help="eval cap [s] (300)")
    p.add_argument(
        "--beyond",
        nargs="?",
        const="all",
        default=None,
        metavar="IDEAS",
        help="also run the future-work sweeps (all, or comma-separated: regions, no_turn_reward, "
        "failure_replay, gamma_lambda, algorithms) and add 'Beyond the paper' to the report",
    )
    p.add_argument(
        "--beyond-seeds",
        type=positive_int,
        default=None,
        help="seeds of each sweep (default: the file's, 20)",
    )
    p.add_argument(
        "--animation-s",
        type=non_negative_float,
        default=60.0,
        metavar="S",
        help="simulated seconds of each config's animated trajectory in report.html (0: none; default 60)",
    )
    p.add_argument("--quiet", action="store_true", help="no progress bar")


# ---------------------------------------------------------------------------------------------------------
# sweep


def add_sweep(subparsers: Subparsers) -> None:
    p = command(
        subparsers,
        "sweep",
        help="a grid of config variants x seeds on a process pool or Ray: one table with 95%% CIs",
        description="Train every (base config, variant) of SWEEP.toml for its seeds (in lockstep), evaluate "
        "each final Q in the sweep's worlds, and write OUT/sweep.md, OUT/sweep.json and OUT/figures/: every "
        "metric as mean [95% interval] over seeds. Seeds done with the same config are not run again.",
    )
    completes(
        p.add_argument(
            "sweep",
            metavar="SWEEP",
            help="a sweep file (see README, Sweeps) or a shipped one's name (`wallfollow list sweeps`)",
        ),
        *SWEEP_NAMES,
    )
    p.add_argument("--out", type=Path, default=None, help="output folder (default runs/sweeps/NAME)")
    p.add_argument(
        "--backend",
        choices=("local", "ray"),
        default="local",
        help="local process pool (default) or Ray (RAY_ADDRESS when set, else a local Ray)",
    )
    p.add_argument(
        "--jobs", type=positive_int, default=None, help="processes / Ray CPUs (default: CPU count)"
    )
    p.add_argument(
        "--force", action="store_true", help="rerun seeds whose result.json was made with another config"
    )
    p.add_argument("--quiet", action="store_true", help="no progress bar")


# ---------------------------------------------------------------------------------------------------------
# list, config


def add_list(subparsers: Subparsers) -> None:
    p = command(
        subparsers,
        "list",
        help="list the built-in worlds, configs and sweep files, or the run directories under a folder",
        description="Without KIND: the built-in worlds, configs and sweep files, one line each saying what "
        "it is. `list runs [DIR]`: every run directory under DIR (default runs/) with its config, seed, "
        "episodes, whether it finished, the wallfollow version that made it (from meta.json) and its "
        "saved evaluations.",
    )
    p.add_argument("kind", nargs="?", choices=("worlds", "configs", "sweeps", "runs"), help="what to list")
    p.add_argument("where", nargs="?", metavar="DIR", help="with runs: the folder to search (default runs)")
    p.add_argument("--json", action="store_true", help="print JSON instead of text")


def add_config(subparsers: Subparsers) -> None:
    p = command(
        subparsers,
        "config",
        help="print a config resolved: every default filled in, overrides applied (TOML)",
        description="`config show NAME_OR_FILE [--set KEY=VALUE ...]` prints the config as TOML, exactly "
        "what `train` would write as the run's config.toml: a starting point for a config file.",
    )
    actions = p.add_subparsers(dest="action", metavar="ACTION", required=True)
    show = actions.add_parser("show", help="print the resolved config as TOML")
    completes(
        show.add_argument(
            "config", metavar="NAME_OR_FILE", help="built-in (paper, robust, generalist) or a TOML file"
        ),
        *CONFIG_NAMES,
    )
    show.add_argument(
        "--set", action="append", default=[], metavar="KEY=VALUE", help="override a key, as train --set"
    )


# ---------------------------------------------------------------------------------------------------------
# replay-bag


def add_replay_bag(subparsers: Subparsers) -> None:
    p = command(
        subparsers,
        "replay-bag",
        help="run a learned policy on a recorded bag's laser scans: the states and actions it would take",
        description="Read every sensor_msgs/msg/LaserScan on a topic of a ROS 2 bag (any beam count and "
        "field of view), resample it onto the config's laser regions (refused if the scans do not cover "
        "them), encode the state and pick the greedy action in Q, as the learner would on the robot. "
        "Writes one CSV row per scan (times, region classes, state, action), prints the share of scans "
        "per state, and with --bag OUT a copy of the bag with /wallfollow/state and /cmd_vel added.",
    )
    p.add_argument("bag_in", metavar="BAG", type=Path, help="a rosbag2 folder or an .mcap file")
    p.add_argument("--q", required=True, metavar="RUN_OR_NPZ", type=Path, help="a run directory or a Q .npz")
    p.add_argument("--config", default=None, help="config for a bare .npz (default: the run's, else paper)")
    p.add_argument(
        "--scan-topic", default="/scan", metavar="TOPIC", help="the LaserScan topic (default /scan)"
    )
    p.add_argument(
        "--laser-yaw-deg",
        type=finite_float,
        metavar="DEG",
        default=None,
        help="the scans' frame yaw from the robot's heading, counter-clockwise (default: from /tf_static, "
        "base_link -> the scans' frame; 0 if the bag has no such transform)",
    )
    p.add_argument("--seed", type=int, default=0, help="seed of the greedy policy's tie-breaks (default 0)")
    p.add_argument(
        "--out", type=Path, default=None, metavar="CSV", help="the CSV (default BAG-replay.csv beside BAG)"
    )
    p.add_argument(
        "--bag",
        type=Path,
        default=None,
        metavar="OUT",
        help="also write a copy of BAG with /wallfollow/state and /cmd_vel added, as a new bag folder OUT",
    )
