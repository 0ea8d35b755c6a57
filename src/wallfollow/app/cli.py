# PYTHON_ARGCOMPLETE_OK  (shell completion: README, Shell completion)
"""The ``wallfollow`` command line: it parses and dispatches; each command's work is ``app/commands/NAME.py``.

To add a command NAME, write ``add_NAME(subparsers)`` in ``app/parsers.py`` (or
``app/parsers_experiments.py``), which builds its parser with ``cli_args.command(subparsers, "NAME", ...)``,
append it to ``_SUBCOMMANDS``, and write ``app/commands/NAME.py`` with ``run(args) -> exit code`` (command
``a-b`` is module ``a_b``). Only the module of the command being run is imported, by name (as console
scripts and Gymnasium's registry do), so ``wallfollow --help`` imports nothing but the parsers and stays
fast. Bad input raises ``WallfollowError``, printed here as one line with exit code 2; so is an
``OSError`` (read-only destination, disk full, ...), naming the path and the cause, once the writer has
removed its temporary files. A closed stdout (``wallfollow evaluate ... | head``) ends quietly.

Shell completion is argcomplete's: a shell asking for completions runs ``main`` with ``_ARGCOMPLETE`` set,
and argcomplete answers from the parser (commands, flags, built-in names and files) and exits.
"""

from __future__ import annotations

import argparse
import contextlib
import errno
import os
import sys
from collections.abc import Callable
from typing import NoReturn

from wallfollow.app.cli_args import Subparsers, handler
from wallfollow.app.commands import EXIT_ERROR, EXIT_INTERRUPTED, EXIT_PIPE
from wallfollow.app.parsers import (
    add_bench,
    add_evaluate,
    add_generate,
    add_plot,
    add_train,
    add_view,
    add_world,
)
from wallfollow.app.parsers_experiments import add_config, add_list, add_replay_bag, add_reproduce, add_sweep
from wallfollow.errors import WallfollowError
from wallfollow.version import __version__

# ---------------------------------------------------------------------------------------------------------
# entry point

_SUBCOMMANDS: list[Callable[[Subparsers], None]] = [
    add_world,
    add_generate,
    add_bench,
    add_train,
    add_evaluate,
    add_view,
    add_plot,
    add_reproduce,
    add_sweep,
    add_list,
    add_config,
    add_replay_bag,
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
