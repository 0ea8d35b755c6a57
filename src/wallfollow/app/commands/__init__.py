"""The handlers of the ``wallfollow`` subcommands: module ``NAME`` runs ``wallfollow NAME``.

Each module has ``run(args: argparse.Namespace) -> int`` (the exit code) and imports what its command needs
at its top. ``cli.py`` builds every parser without importing any of these, then imports the one module of
the command being run, by name, so that ``wallfollow --help`` loads no simulator, numba or matplotlib.
"""

from __future__ import annotations

EXIT_OK = 0
EXIT_ERROR = 2  # bad input, as argparse uses for usage errors
EXIT_INTERRUPTED = 130  # 128 + SIGINT, the shell's convention (143 = 128 + SIGTERM for train)
EXIT_PIPE = 141  # 128 + SIGPIPE: stdout's reader went away, as a Unix tool killed by SIGPIPE exits
