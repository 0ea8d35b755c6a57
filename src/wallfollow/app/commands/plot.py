"""``wallfollow plot``: a run directory's figures."""

from __future__ import annotations

import argparse

from wallfollow.app.commands import EXIT_OK
from wallfollow.errors import WallfollowError
from wallfollow.experiments.plots import plot_run


def run(args: argparse.Namespace) -> int:
    if not (args.run / "config.toml").is_file():
        raise WallfollowError("not a run directory (no config.toml)", str(args.run))
    for path in plot_run(args.run, args.out):
        print(f"wrote {path}")
    return EXIT_OK
