"""``wallfollow list [worlds|configs|sweeps|runs [DIR]]``: the built-in worlds, configs and sweep files
with what each is, or the run directories under a folder with what made them."""

from __future__ import annotations

import argparse
import json
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from wallfollow.app import catalog
from wallfollow.app.commands import EXIT_OK
from wallfollow.errors import WallfollowError
from wallfollow.run.runs import RUNS_ROOT

HEADINGS = {
    "worlds": "worlds (--world NAME, or any Stage .world file)",
    "configs": "configs (--config NAME, or a TOML file; see `wallfollow config show NAME`)",
    "sweeps": "sweeps (`wallfollow sweep NAME`, or a sweep file of your own)",
}
RUN_COLUMNS = ("run", "config", "seed", "episodes", "status", "wallfollow", "evaluations")


def run(args: argparse.Namespace) -> int:
    if args.where is not None and args.kind != "runs":
        raise WallfollowError(f"a folder is listed with `wallfollow list runs {args.where}`")
    if args.kind == "runs":
        root = Path(args.where) if args.where is not None else RUNS_ROOT
        if not root.is_dir():
            raise WallfollowError("no such folder of runs", str(root))
        found = catalog.runs(root)
        print(json.dumps(found, indent=2) if args.json else format_runs(root, found))
        return EXIT_OK
    kinds = [args.kind] if args.kind is not None else list(HEADINGS)
    lists = {"worlds": catalog.worlds, "configs": catalog.configs, "sweeps": catalog.sweeps}
    entries = {kind: lists[kind]() for kind in kinds}
    if args.json:
        print(json.dumps({k: [{"name": e.name, "about": e.about, "path": str(e.path)} for e in v]
                          for k, v in entries.items()}, indent=2))  # fmt: skip
        return EXIT_OK
    blocks = []
    for kind, found_entries in entries.items():
        width = max(len(e.name) for e in found_entries)
        blocks.append(
            "\n".join([HEADINGS[kind], *(f"  {e.name:<{width}}  {e.about}" for e in found_entries)])
        )
    print("\n\n".join(blocks))
    return EXIT_OK


def format_runs(root: Path, found: Sequence[dict[str, Any]]) -> str:
    """A table of run directories, or a line saying there are none."""
    if not found:
        return f"no run directories under {root}"
    rows = [[_cell(r[c]) for c in RUN_COLUMNS] for r in found]
    widths = [max(len(x) for x in col) for col in zip(RUN_COLUMNS, *rows, strict=True)]
    return "\n".join(
        "  ".join(f"{x:<{w}}" for x, w in zip(row, widths, strict=True)).rstrip()
        for row in [list(RUN_COLUMNS), *rows]
    )


def _cell(value: Any) -> str:
    if isinstance(value, list):
        return ", ".join(value) if value else "-"
    return str(value)
