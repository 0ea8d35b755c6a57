"""``wallfollow sweep``: a grid of config variants x seeds, one table with 95% CIs."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from wallfollow.app.catalog import builtin_sweep_path
from wallfollow.app.commands import EXIT_OK
from wallfollow.experiments.sweep import load_sweep, run_sweep


def run(args: argparse.Namespace) -> int:
    shipped = None if Path(args.sweep).is_file() else builtin_sweep_path(str(args.sweep))
    sweep = load_sweep(shipped if shipped is not None else args.sweep)
    out = args.out if args.out is not None else Path("runs") / "sweeps" / sweep.name
    result = run_sweep(sweep, out, args.backend, args.jobs, show_progress=not args.quiet, force=args.force)
    if not args.quiet:
        copied = f", {result.copied} copied from an identical variant" if result.copied else ""
        print(f"{result.trained} seeds trained{copied}, {result.skipped} already done", file=sys.stderr)
    print(f"wrote {result.report_path}")
    return EXIT_OK
