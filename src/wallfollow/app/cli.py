"""The ``wallfollow`` command line: it parses and dispatches; each command's work is ``app/commands/NAME.py``.

To add a command NAME, write ``_add_NAME(subparsers)`` here, which builds its parser with
``_command(subparsers, "NAME", ...)``, append it to ``_SUBCOMMANDS``, and write ``app/commands/NAME.py``
with ``run(args) -> exit code``. Only the module of the command being run is imported, by name (as
console scripts and Gymnasium's registry do), so ``wallfollow --help`` imports nothing but this file and
stays fast. Bad input raises ``WallfollowError``, printed here as one line with exit code 2; so is an
``OSError`` (read-only destination, disk full, ...), naming the path and the cause, once the writer has
removed its temporary files. A closed stdout (``wallfollow evaluate ... | head``) ends quietly.
"""

from __future__ import annotations

import argparse
import contextlib
import errno
import importlib
import math
import os
import sys
from collections.abc import Callable
from pathlib import Path
from typing import NoReturn, TypeAlias

from wallfollow.app.commands import EXIT_ERROR, EXIT_INTERRUPTED, EXIT_PIPE
from wallfollow.errors import WallfollowError
from wallfollow.version import __version__

Handler = Callable[[argparse.Namespace], int]
Subparsers: TypeAlias = "argparse._SubParsersAction[argparse.ArgumentParser]"

COMMANDS_PACKAGE = "wallfollow.app.commands"


def _command(subparsers: Subparsers, name: str, help: str, description: str) -> argparse.ArgumentParser:
    """The parser of command ``name``, whose handler is ``run`` of ``app/commands/NAME.py``."""
    parser = subparsers.add_parser(name, help=help, description=description)
    parser.set_defaults(command_module=f"{COMMANDS_PACKAGE}.{name}")
    return parser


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
        help="inspect a world: extent, grid, robots, lasers, start poses, warnings",
        description="Load a built-in world or a Stage .world file and describe the map wallfollow builds.",
    )
    p.add_argument("world", metavar="NAME_OR_PATH", help="built-in world name or path to a .world file")
    p.add_argument("--json", action="store_true", help="print one JSON object instead of text")
    p.add_argument("--png", metavar="OUT", type=Path, help="draw the map and robots to this PNG file")
    p.add_argument(
        "--stage4-obstacle-return",
        action="store_true",
        help="honour 'obstacle_return 0' on floorplans as Stage 4 does (robots pass through walls)",
    )
    _add_resolution(p)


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


def _positive_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not an integer: {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be at least 1, got {value}")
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
    p.add_argument("--config", default=None, help="built-in config (paper, robust) or a TOML file")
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
        description="Greedy rollouts of a run's final Q (or a Q .npz) in a world, from seeded start poses.",
    )
    p.add_argument("source", metavar="RUN_OR_NPZ", type=Path, help="a run directory or a Q snapshot .npz")
    p.add_argument("--world", required=True, metavar="NAME_OR_PATH", help="built-in world or .world file")
    p.add_argument("--episodes", type=_positive_int, default=10, help="start poses (default 10)")
    p.add_argument("--max-s", type=_duration_s, default=120.0, help="simulated seconds cap (default 120)")
    p.add_argument("--seed", type=int, default=0, help="evaluation seed (default 0), independent of training")
    p.add_argument("--config", default=None, help="config for a bare .npz (default: the run's, else paper)")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    _add_resolution(p)


# ---------------------------------------------------------------------------------------------------------
# view


def _add_view(subparsers: Subparsers) -> None:
    p = _command(
        subparsers,
        "view",
        help="watch a learned policy live in a pygame window, or record it to a GIF / MP4",
        description=(
            "Drive the robot greedily with a run's final Q (or a Q .npz) in a world. Keys: space pause, "
            "n / right single-step, + / - speed, b beams, r restart the episode, q / esc quit. "
            "--record writes a video headless instead. "
            "Needs the viewer extra: pip install 'wallfollow[viewer]'."
        ),
    )
    p.add_argument("source", metavar="RUN_OR_NPZ", type=Path, help="a run directory or a Q snapshot .npz")
    p.add_argument("--world", default=None, metavar="NAME_OR_PATH", help="world (default: the last stage's)")
    p.add_argument("--seed", type=int, default=0, help="seed of the start poses and tie-breaks (default 0)")
    p.add_argument("--config", default=None, help="config for a bare .npz (default: the run's, else paper)")
    p.add_argument("--max-s", type=_duration_s, default=120.0, help="episode time cap [s] (default 120)")
    p.add_argument(
        "--record", metavar="OUT", type=Path, default=None, help="write OUT.gif or OUT.mp4, no window"
    )
    p.add_argument(
        "--steps", type=_positive_int, default=None, help="policy steps to record or watch (default: --max-s)"
    )
    _add_resolution(p)


# ---------------------------------------------------------------------------------------------------------
# plot


def _add_plot(subparsers: Subparsers) -> None:
    p = _command(
        subparsers,
        "plot",
        help="draw a run's figures: learning curve, value function per snapshot, evaluated trajectories",
        description="Write RUN/figures/*.png (or --out DIR) from a run directory's episodes.csv, q/*.npz "
        "and eval/*.npz (written by `wallfollow reproduce`).",
    )
    p.add_argument("run", metavar="RUN", type=Path, help="a run directory")
    p.add_argument("--out", type=Path, default=None, help="folder for the PNGs (default RUN/figures)")


# ---------------------------------------------------------------------------------------------------------
# reproduce


def _add_reproduce(subparsers: Subparsers) -> None:
    p = _command(
        subparsers,
        "reproduce",
        help="the paper's protocol end to end for N seeds and both configs: train, evaluate, report",
        description="Train the paper and robust configs for N seeds each (in parallel), evaluate the "
        "snapshots after stage 1 and stage 2 in small_room, office and hospital, and write DIR/report.md "
        "with the metrics (mean [95% interval] over seeds), the figures and a verdict per paper claim.",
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
    p.add_argument("sweep", metavar="SWEEP.toml", type=Path, help="the sweep file (see README, Sweeps)")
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
# entry point

_SUBCOMMANDS: list[Callable[[Subparsers], None]] = [
    _add_world,
    _add_bench,
    _add_train,
    _add_evaluate,
    _add_view,
    _add_plot,
    _add_reproduce,
    _add_sweep,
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
