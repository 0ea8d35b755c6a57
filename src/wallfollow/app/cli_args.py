"""What every command's parser is built from: the command's parser, shell completion of built-in names and
files, and the argument types that check numbers, so bad input is a one-line usage error."""

from __future__ import annotations

import argparse
import glob
import importlib
import math
import os
from collections.abc import Callable
from typing import Any, TypeAlias

Subparsers: TypeAlias = "argparse._SubParsersAction[argparse.ArgumentParser]"
Handler = Callable[[argparse.Namespace], int]

COMMANDS_PACKAGE = "wallfollow.app.commands"


def command(
    subparsers: Subparsers, name: str, help: str, description: str, **kwargs: Any
) -> argparse.ArgumentParser:
    """The parser of command ``name``, whose handler is ``run`` of ``app/commands/NAME.py``."""
    parser = subparsers.add_parser(name, help=help, description=description, **kwargs)
    parser.set_defaults(command_module=f"{COMMANDS_PACKAGE}.{name.replace('-', '_')}")
    return parser


# The built-in names the shell completes (tests/test_cli_more.py checks them against the package's own).
WORLD_NAMES = ("small_room", "office", "hospital")
CONFIG_NAMES = ("paper", "robust", "generalist")
SWEEP_NAMES = (
    "algorithms", "failure_replay", "gamma_lambda", "no_turn_reward", "regions", "unseen_arc",
    "unseen_combined", "unseen_epsilon", "unseen_gamma", "unseen_generalist", "unseen_generated",
    "unseen_sonar", "unseen_turns",
)  # fmt: skip


def names_or_files(*names: str) -> Callable[..., list[str]]:
    """An argcomplete completer: the built-in ``names`` and the files that start with the prefix."""

    def complete(prefix: str, **_kwargs: Any) -> list[str]:
        files = [p + ("/" if os.path.isdir(p) else "") for p in sorted(glob.glob(glob.escape(prefix) + "*"))]
        return [n for n in names if n.startswith(prefix)] + files

    return complete


def completes(action: argparse.Action, *names: str) -> None:
    action.completer = names_or_files(*names)  # type: ignore[attr-defined]  # read by argcomplete


def handler(module: str) -> Handler:
    """A command module's ``run``, imported now (and only now)."""
    run: Handler = importlib.import_module(module).run
    return run


def positive_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not an integer: {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be at least 1, got {value}")
    return value


def non_negative_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
    if not (value >= 0 and math.isfinite(value)):
        raise argparse.ArgumentTypeError(f"must be a number >= 0, got {text}")
    return value


def positive_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
    if not (value > 0 and math.isfinite(value)):
        raise argparse.ArgumentTypeError(f"must be a positive number, got {text}")
    return value


MAX_DURATION_S = 86_400.0  # an episode's time cap: a day of simulated time (config.MAX_EPISODE_S)


def duration_s(text: str) -> float:
    value = positive_float(text)
    if value > MAX_DURATION_S:
        raise argparse.ArgumentTypeError(
            f"at most {MAX_DURATION_S:g} s (a day of simulated time), got {text}"
        )
    return value


def add_resolution(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--resolution",
        type=positive_float,
        default=None,
        metavar="M",
        help="cell size [m] of the map(s) instead of the world file's (a large floor loads at, e.g., 0.1)",
    )


def finite_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"must be a finite number, got {text}")
    return value
