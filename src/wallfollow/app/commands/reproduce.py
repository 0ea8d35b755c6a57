"""``wallfollow reproduce``: the paper's protocol end to end, optionally with the future-work sweeps; the
report as ``report.md`` and as one self-contained ``report.html`` with an animated trajectory per config."""

from __future__ import annotations

import argparse
import time

from wallfollow.app.animations import animate_configs
from wallfollow.app.commands import EXIT_OK
from wallfollow.experiments.beyond import IDEAS
from wallfollow.experiments.report_html import write_report_html
from wallfollow.experiments.reproduce import EvalSpec, reproduce


def run(args: argparse.Namespace) -> int:
    caps = {"small_room": args.cap_small_room, "office": args.cap_office, "hospital": args.cap_hospital}
    configs = [c.strip() for c in args.configs.split(",") if c.strip()]
    beyond: list[str] = []
    if args.beyond is not None:
        beyond = (
            [i.sweep for i in IDEAS] if args.beyond == "all" else [b.strip() for b in args.beyond.split(",")]
        )
    t0 = time.perf_counter()
    report = reproduce(
        args.out,
        args.seeds,
        args.jobs,
        args.set,
        EvalSpec(args.starts, caps, args.eval_seed),
        configs,
        show_progress=not args.quiet,
        beyond=beyond,
        beyond_seeds=args.beyond_seeds,
        force=args.force,
        rule=args.rule,
    )
    animations = {}
    if args.animation_s:  # on --jobs processes, every core by default, as the trials
        animations = animate_configs(args.out, args.animation_s, seed=args.eval_seed, jobs=args.jobs)
    page = write_report_html(args.out, animations)
    print(f"wrote {report} and {page} in {time.perf_counter() - t0:.0f} s")
    return EXIT_OK
