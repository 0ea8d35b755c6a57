"""``wallfollow config show NAME_OR_FILE [--set KEY=VALUE ...]``: a config resolved, as TOML.

Every default filled in and the overrides applied, exactly what ``train`` would write to the run's
``config.toml``; so a user can see what a name means and start a config file of their own from it.
"""

from __future__ import annotations

import argparse

from wallfollow.app.commands import EXIT_OK
from wallfollow.config_io import apply_overrides, load_config, to_toml


def run(args: argparse.Namespace) -> int:
    cfg = apply_overrides(load_config(args.config), args.set)
    print(to_toml(cfg), end="")
    return EXIT_OK
