# PYTHON_ARGCOMPLETE_OK  (shell completion: README, Shell completion)
"""The ``wallfollow`` command line: it parses and dispatches; each command's work is ``app/commands/NAME.py``.

To add a command NAME, write ``_add_NAME(subparsers)`` here, which builds its parser with
``_command(subparsers, "NAME", ...)``, append it to ``_SUBCOMMANDS``, and write ``app/commands/NAME.py``
with ``run(args) -> exit code`` (command ``a-b`` is module ``a_b``). Only the module of the command being
run is imported, by name (as console scripts and Gymnasium's registry do), so ``wallfollow --help``
imports nothing but this file and stays fast. Bad input raises ``WallfollowError``, printed here as one
line with exit code 2; so is an
``OSError`` (read-only destination, disk full, ...), naming the path and the cause, once the writer has
removed its temporary files. A closed stdout (``wallfollow evaluate ... | head``) ends quietly.

Shell completion is argcomplete's: a shell asking for completions runs ``main`` with ``_ARGCOMPLETE`` set,
and argcomplete answers from the parser (commands, flags, built-in names and files) and exits.
"""

from __future__ import annotations

import argparse
import contextlib
import errno
import glob
import importlib
import math
import os
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any, NoReturn, TypeAlias

from wallfollow.app.commands import EXIT_ERROR, EXIT_INTERRUPTED, EXIT_PIPE
from wallfollow.errors import WallfollowError
from wallfollow.version import __version__

Handler = Callable[[argparse.Namespace], int]
Subparsers: TypeAlias = "argparse._SubParsersAction[argparse.ArgumentParser]"

COMMANDS_PACKAGE = "wallfollow.app.commands"


def _command(
    subparsers: Subparsers, name: str, help: str, description: str, **kwargs: Any
) -> argparse.ArgumentParser:
    """The parser of command ``name``, whose handler is ``run`` of ``app/commands/NAME.py``."""
    parser = subparsers.add_parser(name, help=help, description=description, **kwargs)
    parser.set_defaults(command_module=f"{COMMANDS_PACKAGE}.{name.replace('-', '_')}")
    return parser


# The built-in names the shell completes (tests/test_cli_more.py checks them against the package's own).
WORLD_NAMES = ("small_room", "office", "hospital")
CONFIG_NAMES = ("paper", "robust")
SWEEP_NAMES = ("algorithms", "failure_replay", "gamma_lambda", "no_turn_reward", "regions")


def names_or_files(*names: str) -> Callable[..., list[str]]:
    """An argcomplete completer: the built-in ``names`` and the files that start with the prefix."""

    def complete(prefix: str, **_kwargs: Any) -> list[str]:
        files = [p + ("/" if os.path.isdir(p) else "") for p in sorted(glob.glob(glob.escape(prefix) + "*"))]
        return [n for n in names if n.startswith(prefix)] + files

    return complete


def _completes(action: argparse.Action, *names: str) -> None:
    action.completer = names_or_files(*names)  # type: ignore[attr-defined]  # read by argcomplete


def handler(module: str) -> Handler:
    """A command module's ``run``, imported now (and only now)."""
    run: Handler = importlib.import_module(module).run
    return run


# ---------------------------------------------------------------------------------------------------------
# world


def _add_world(subparsers: Subparsers) -> None:
    p = _command(
        subparsers,
        "world",
        help="inspect a world: extent, grid, robots, lasers, models, start poses, warnings",
        description="Load a built-in world, a Stage .world file or a ROS map_server .yaml and describe the "
        "map wallfollow builds: what the laser sees, what the robot's body hits, per model kind.",
    )
    _completes(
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
    _add_resolution(p)


# ---------------------------------------------------------------------------------------------------------
# generate


def _add_generate(subparsers: Subparsers) -> None:
    p = _command(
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


def _add_bench(subparsers: Subparsers) -> None:
    p = _command(
        subparsers,
        "bench",
        help="benchmark the simulator and learning: scans, states and learners per second",
        description="Time the simulator's kernels on the built-in office and hospital worlds, then N "
        "learners training in lockstep (learnersN_realtime_factor: simulated seconds per wall second per "
        "learner), all on one core.",
    )
    p.add_argument("--json", action="store_true", help="print one JSON object instead of a table")
    p.add_argument(
        "--rounds", type=_positive_int, default=5, help="rounds per measurement (median; default 5)"
    )
    p.add_argument("--seed", type=int, default=0, help="seed of the random poses and commands (default 0)")
    p.add_argument(
        "--n-poses", type=_positive_int, default=1000, help="robots per batched call, N (default 1000)"
    )
    p.add_argument(
        "--duration-s",
        type=_positive_float,
        default=0.4,
        help="seconds per measurement per round (default 0.4)",
    )
    p.add_argument(
        "--learners", type=_positive_int, default=1000, help="learners trained in lockstep (default 1000)"
    )
    p.add_argument(
        "--learning-rounds", type=_positive_int, default=3, help="rounds of the learning bench (default 3)"
    )
    p.add_argument("--quiet", action="store_true", help="no progress on stderr")


def _positive_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not an integer: {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be at least 1, got {value}")
    return value


def _non_negative_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
    if not (value >= 0 and math.isfinite(value)):
        raise argparse.ArgumentTypeError(f"must be a number >= 0, got {text}")
    return value


def _positive_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
    if not (value > 0 and math.isfinite(value)):
        raise argparse.ArgumentTypeError(f"must be a positive number, got {text}")
    return value


MAX_DURATION_S = 86_400.0  # an episode's time cap: a day of simulated time (config.MAX_EPISODE_S)


def _duration_s(text: str) -> float:
    value = _positive_float(text)
    if value > MAX_DURATION_S:
        raise argparse.ArgumentTypeError(
            f"at most {MAX_DURATION_S:g} s (a day of simulated time), got {text}"
        )
    return value


def _add_resolution(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--resolution",
        type=_positive_float,
        default=None,
        metavar="M",
        help="cell size [m] of the map(s) instead of the world file's (a large floor loads at, e.g., 0.1)",
    )


# ---------------------------------------------------------------------------------------------------------
# train


def _add_train(subparsers: Subparsers) -> None:
    p = _command(
        subparsers,
        "train",
        help="train a wall follower (Sarsa(lambda) by default) through a config's curriculum into a run dir",
        description="Train a learner through every stage of a config (the paper's: small room, office); "
        "with --seeds, one learner per seed in lockstep, each into OUT/seed-N/ and each byte-identical to "
        "training that seed alone. Ctrl-C or SIGTERM stops after the current episode with a checkpoint; "
        "--resume continues a stopped or killed run (or every seed-N/ of a --seeds run) and ends with the "
        "same files as an uninterrupted run.",
    )
    _completes(
        p.add_argument("--config", default=None, help="built-in config (paper, robust) or a TOML file"),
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
    _add_resolution(p)
    p.add_argument("--quiet", action="store_true", help="no progress bar")


# ---------------------------------------------------------------------------------------------------------
# evaluate


def _add_evaluate(subparsers: Subparsers) -> None:
    p = _command(
        subparsers,
        "evaluate",
        help="run a learned policy greedily from seeded start poses and report how each episode ended",
        description="Greedy rollouts of a run's final Q (or a Q .npz) in a world, from seeded start poses: "
        "a table with one row per start and a summary line (or --json). A run's snapshot is measured in "
        "full and kept as RUN/eval/EPISODE-WORLD.json (metrics, how each rollout ended) and .npz "
        "(trajectories, drawn by `wallfollow plot RUN`) unless --no-save.",
    )
    p.add_argument("source", metavar="RUN_OR_NPZ", type=Path, help="a run directory or a Q snapshot .npz")
    _completes(
        p.add_argument(
            "--world",
            required=True,
            metavar="NAME_OR_PATH",
            help="built-in world, .world file or map_server .yaml",
        ),
        *WORLD_NAMES,
    )
    p.add_argument("--episodes", type=_positive_int, default=10, help="start poses (default 10)")
    p.add_argument("--max-s", type=_duration_s, default=120.0, help="simulated seconds cap (default 120)")
    p.add_argument("--seed", type=int, default=0, help="evaluation seed (default 0), independent of training")
    _completes(
        p.add_argument(
            "--config", default=None, help="config for a bare .npz (default: the run's, else paper)"
        ),
        *CONFIG_NAMES,
    )
    p.add_argument("--json", action="store_true", help="print one JSON object")
    _add_resolution(p)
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


def _add_view(subparsers: Subparsers) -> None:
    p = _command(
        subparsers,
        "view",
        help="watch a learned policy live in a pygame window, or record it to a GIF / MP4",
        description=VIEW_DESCRIPTION,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("source", metavar="RUN_OR_NPZ", type=Path, help="a run directory or a Q snapshot .npz")
    _completes(
        p.add_argument(
            "--world", default=None, metavar="NAME_OR_PATH", help="world (default: the last stage's)"
        ),
        *WORLD_NAMES,
    )
    p.add_argument("--seed", type=int, default=0, help="seed of the start poses and tie-breaks (default 0)")
    _completes(
        p.add_argument(
            "--config", default=None, help="config for a bare .npz (default: the run's, else paper)"
        ),
        *CONFIG_NAMES,
    )
    p.add_argument("--max-s", type=_duration_s, default=120.0, help="episode time cap [s] (default 120)")
    p.add_argument(
        "--record", metavar="OUT", type=Path, default=None, help="write OUT.gif or OUT.mp4, no window"
    )
    p.add_argument(
        "--steps", type=_positive_int, default=None, help="policy steps to record or watch (default: --max-s)"
    )
    _add_resolution(p)
    p.add_argument(
        "--bag",
        type=Path,
        default=None,
        metavar="DIR",
        help="also write the episodes shown as a ROS 2 bag (MCAP) in the new folder DIR, when the view ends",
    )


# ---------------------------------------------------------------------------------------------------------
# plot


def _add_plot(subparsers: Subparsers) -> None:
    p = _command(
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


# ---------------------------------------------------------------------------------------------------------
# reproduce


def _add_reproduce(subparsers: Subparsers) -> None:
    p = _command(
        subparsers,
        "reproduce",
        help="the paper's protocol end to end for N seeds and both configs: train, evaluate, report",
        description="Train the paper and robust configs for N seeds each (in parallel), evaluate the "
        "snapshots after stage 1 and stage 2 in small_room, office and hospital, and write DIR/report.md "
        "with the metrics (mean [95% interval] over seeds), the figures and a verdict per paper claim, and "
        "the same as one self-contained DIR/report.html with an animated trajectory per config.",
    )
    p.add_argument("--seeds", type=_positive_int, default=10, help="training seeds per config (default 10)")
    p.add_argument("--out", type=Path, default=Path("runs/reproduce"), help="output folder")
    p.add_argument(
        "--force",
        action="store_true",
        help="replace an existing output folder wallfollow made, whole, once the new one is complete",
    )
    p.add_argument("--jobs", type=_positive_int, default=None, help="processes (default: CPU count)")
    p.add_argument("--configs", default="paper,robust", help="comma-separated configs (default both)")
    p.add_argument(
        "--set", action="append", default=[], metavar="KEY=VALUE", help="config override for every config"
    )
    p.add_argument("--starts", type=_positive_int, default=10, help="evaluation start poses, K (default 10)")
    p.add_argument("--eval-seed", type=int, default=0, help="evaluation seed (default 0)")
    p.add_argument("--cap-small-room", type=_duration_s, default=120.0, help="eval cap [s] (120)")
    p.add_argument("--cap-office", type=_duration_s, default=300.0, help="eval cap [s] (300)")
    p.add_argument("--cap-hospital", type=_duration_s, default=300.0, help="eval cap [s] (300)")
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
        type=_positive_int,
        default=None,
        help="seeds of each sweep (default: the file's, 20)",
    )
    p.add_argument(
        "--animation-s",
        type=_non_negative_float,
        default=60.0,
        metavar="S",
        help="simulated seconds of each config's animated trajectory in report.html (0: none; default 60)",
    )
    p.add_argument("--quiet", action="store_true", help="no progress bar")


# ---------------------------------------------------------------------------------------------------------
# sweep


def _add_sweep(subparsers: Subparsers) -> None:
    p = _command(
        subparsers,
        "sweep",
        help="a grid of config variants x seeds on a process pool or Ray: one table with 95%% CIs",
        description="Train every (base config, variant) of SWEEP.toml for its seeds (in lockstep), evaluate "
        "each final Q in the sweep's worlds, and write OUT/sweep.md, OUT/sweep.json and OUT/figures/: every "
        "metric as mean [95% interval] over seeds. Seeds done with the same config are not run again.",
    )
    _completes(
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
        "--jobs", type=_positive_int, default=None, help="processes / Ray CPUs (default: CPU count)"
    )
    p.add_argument(
        "--force", action="store_true", help="rerun seeds whose result.json was made with another config"
    )
    p.add_argument("--quiet", action="store_true", help="no progress bar")


# ---------------------------------------------------------------------------------------------------------
# list, config


def _add_list(subparsers: Subparsers) -> None:
    p = _command(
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


def _add_config(subparsers: Subparsers) -> None:
    p = _command(
        subparsers,
        "config",
        help="print a config resolved: every default filled in, overrides applied (TOML)",
        description="`config show NAME_OR_FILE [--set KEY=VALUE ...]` prints the config as TOML, exactly "
        "what `train` would write as the run's config.toml: a starting point for a config file.",
    )
    actions = p.add_subparsers(dest="action", metavar="ACTION", required=True)
    show = actions.add_parser("show", help="print the resolved config as TOML")
    _completes(
        show.add_argument(
            "config", metavar="NAME_OR_FILE", help="built-in config (paper, robust) or a TOML file"
        ),
        *CONFIG_NAMES,
    )
    show.add_argument(
        "--set", action="append", default=[], metavar="KEY=VALUE", help="override a key, as train --set"
    )


# ---------------------------------------------------------------------------------------------------------
# replay-bag


def _add_replay_bag(subparsers: Subparsers) -> None:
    p = _command(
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
        type=_finite_float,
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


def _finite_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"must be a finite number, got {text}")
    return value


# ---------------------------------------------------------------------------------------------------------
# entry point

_SUBCOMMANDS: list[Callable[[Subparsers], None]] = [
    _add_world,
    _add_generate,
    _add_bench,
    _add_train,
    _add_evaluate,
    _add_view,
    _add_plot,
    _add_reproduce,
    _add_sweep,
    _add_list,
    _add_config,
    _add_replay_bag,
]


class _Parser(argparse.ArgumentParser):
    """argparse's parser with a usage error in one line, as every other error: what is wrong and where
    the help is."""

    def error(self, message: str) -> NoReturn:
        self.exit(EXIT_ERROR, f"wallfollow: error: {message} (usage: {self.prog} --help)\n")


def build_parser() -> argparse.ArgumentParser:
    """The top-level parser with every subcommand."""
    parser: argparse.ArgumentParser = _Parser(
        prog="wallfollow",
        description="Hoare's Sarsa(λ) wall follower, reproduced on a fast Stage-compatible simulator.",
    )
    parser.add_argument("--version", action="version", version=f"%(prog)s {__version__}")
    subparsers = parser.add_subparsers(dest="command", metavar="COMMAND", title="commands")
    for add in _SUBCOMMANDS:
        add(subparsers)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Run the command line; returns the exit code (0 ok, 2 bad input, 130 interrupted)."""
    parser = build_parser()
    if "_ARGCOMPLETE" in os.environ:  # a shell asking for completions: argcomplete answers and exits
        import argcomplete

        argcomplete.autocomplete(parser)
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # --help, --version, usage errors: argparse has printed its message
        return exc.code if isinstance(exc.code, int) else EXIT_ERROR
    module: str | None = getattr(args, "command_module", None)
    if module is None:
        parser.print_help(sys.stderr)
        return EXIT_ERROR
    try:
        code = handler(module)(args)
        if sys.stdout is not None:  # (None when started with stdout closed: print does nothing)
            sys.stdout.flush()  # a closed pipe shows here, not at the interpreter's exit
        return code
    except WallfollowError as exc:
        return _error(str(exc))
    except BrokenPipeError:
        return _stdout_closed()
    except OSError as exc:
        return _error(os_error_message(exc))
    except KeyboardInterrupt:
        print("wallfollow: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED


def _error(message: str) -> int:
    print(f"wallfollow: error: {' '.join(message.splitlines())}", file=sys.stderr)
    return EXIT_ERROR


def _stdout_closed() -> int:
    """The reader of stdout went away: stop quietly, as Unix tools do (output to it is dropped)."""
    with contextlib.suppress(OSError, ValueError):
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
    return EXIT_PIPE


_OS_CAUSES = {
    errno.ENOSPC: "no space left on device; free some space and run it again (train: --resume continues)",
    errno.EDQUOT: "disk quota exceeded; free some space and run it again (train: --resume continues)",
    errno.EROFS: "read-only file system; write somewhere else, or remount it read-write",
    errno.EACCES: "permission denied; write somewhere else, or change the folder's permissions",
    errno.EPERM: "operation not permitted; write somewhere else, or change the folder's permissions",
    errno.ENOENT: "no such file or directory",
    errno.EISDIR: "is a directory, where a file was expected",
    errno.ENOTDIR: "a part of the path is a file, not a directory",
    errno.ENAMETOOLONG: "file name too long",
    errno.EMFILE: "too many open files",
    errno.EIO: "input/output error (a failing disk or a lost network mount?)",
}


def os_error_message(exc: OSError) -> str:
    """An ``OSError`` as ``PATH: cause[; what to do]``."""
    cause = _OS_CAUSES.get(exc.errno or -1) or (exc.strerror or str(exc)).lower()
    where = [str(name) for name in (exc.filename, exc.filename2) if name is not None]
    return f"{' -> '.join(where)}: {cause}" if where else cause


if __name__ == "__main__":
    raise SystemExit(main())
