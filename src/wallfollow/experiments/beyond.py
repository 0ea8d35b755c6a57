"""``wallfollow reproduce --beyond``: the paper's future-work ideas and other learners, measured.

Each idea is a sweep file shipped in ``configs/sweeps/`` (see ``sweep.py``): its variants applied to the
``paper`` and ``robust`` bases, >= 20 seeds, evaluated in office and hospital. The report section has each
sweep's table and one sentence per idea, computed from per-seed differences against the sweep's first
variant (its baseline) with 95% intervals (``stats.Interval``): a difference is called higher or lower
only when its whole interval is on one side of 0; one seed decides nothing.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

from wallfollow.errors import WallfollowError
from wallfollow.experiments.claims import INCONCLUSIVE, NOT_MEASURED
from wallfollow.experiments.plots import counted
from wallfollow.experiments.stats import Interval
from wallfollow.experiments.sweep import ExtraWork, SweepResult, run_sweeps
from wallfollow.experiments.sweepfile import load_sweep


@dataclass(frozen=True)
class Idea:
    """One sweep and what to read off it: (world, metric, what a lower value means) to compare."""

    sweep: str
    title: str
    measures: tuple[tuple[str, str], ...]  # (world, metric)


def _beside_time_in_band(*measures: tuple[str, str]) -> tuple[tuple[str, str], ...]:
    """``measures`` with the cap share next to every time in band: a run that loses the wall has failed,
    however long it stayed in the band before."""
    out: list[tuple[str, str]] = []
    for world, metric in measures:
        out += [(world, metric), (world, "cap_share")] if metric == "time_in_band" else [(world, metric)]
    return tuple(out)


OFFICE, HOSPITAL = "office", "hospital"
IDEAS = (
    Idea("regions", "Finer front regions", _beside_time_in_band(
        (OFFICE, "hallway_oscillation_per_m"), (OFFICE, "time_in_band"), (HOSPITAL, "stalls_per_100m"))),
    Idea("no_turn_reward", "No reward while turning", _beside_time_in_band(
        (OFFICE, "hallway_oscillation_per_m"), (OFFICE, "oscillation_per_m"), (OFFICE, "time_in_band"))),
    Idea("failure_replay", "Failure-replay starts", _beside_time_in_band(
        (HOSPITAL, "stalls_per_100m"), (HOSPITAL, "time_in_band"), (HOSPITAL, "zero_q_share"))),
    Idea("gamma_lambda", "Discount γ and trace decay λ", _beside_time_in_band(
        (OFFICE, "time_in_band"), (OFFICE, "stalls_per_100m"), (HOSPITAL, "time_in_band"))),
    Idea("algorithms", "Other learners and a hand-written rule", _beside_time_in_band(
        (OFFICE, "time_in_band"), (HOSPITAL, "stalls_per_100m"))),
)  # fmt: skip

IDEA_NAMES = tuple(idea.sweep for idea in IDEAS)
LOWER_IS_BETTER = {"stalls_per_100m", "oscillation_per_m", "hallway_oscillation_per_m", "zero_q_share"}
LABELS = {
    "hallway_oscillation_per_m": "turn switches per m in the top hallway",
    "oscillation_per_m": "turn switches per m",
    "time_in_band": "time in band",
    "cap_share": "share of runs to the time cap",
    "stalls_per_100m": "stalls per 100 m",
    "zero_q_share": "share of visits to all-zero Q rows",
}


def sweep_file(name: str) -> Path:
    """The shipped sweep file ``configs/sweeps/NAME.toml``."""
    return Path(str(resources.files("wallfollow").joinpath("configs", "sweeps", f"{name}.toml")))


def run_beyond(
    out: Path,
    ideas: Sequence[str] = IDEA_NAMES,
    jobs: int | None = None,
    overrides: Sequence[str] = (),
    seeds: Sequence[int] | None = None,
    starts: int | None = None,
    cap_s: float | None = None,
    show_progress: bool = True,
    extra: Sequence[ExtraWork] = (),
) -> list[tuple[Idea, SweepResult]]:
    """Run the sweeps of ``ideas`` (names in ``IDEAS``) into ``out/NAME/`` on one pool (done trials are
    skipped; a trial two sweeps share runs once, ``sweep.run_sweeps``); ``overrides`` apply to the bases,
    and ``seeds``, ``starts``, ``cap_s`` replace the files' own; ``extra`` work shares the pool."""
    unknown = [name for name in ideas if name not in IDEA_NAMES]
    if unknown:
        raise WallfollowError(f"--beyond: unknown idea {unknown[0]!r}; known: {', '.join(IDEA_NAMES)}")
    chosen = [idea for idea in IDEAS if idea.sweep in ideas]
    sweeps = [
        (load_sweep(sweep_file(i.sweep), base_overrides=overrides, seeds=seeds, starts=starts, cap_s=cap_s),
         out / i.sweep)
        for i in chosen
    ]  # fmt: skip
    results = run_sweeps(sweeps, jobs=jobs, show_progress=show_progress, desc="beyond", extra=extra)
    return list(zip(chosen, results, strict=True))


def difference(
    result: SweepResult, base: str, variant: str, baseline: str, world: str, metric: str
) -> Interval:
    """95% interval of the per-seed difference variant - baseline (the same seeds train both)."""
    a = result.values(base, variant, world, metric)
    b = result.values(base, baseline, world, metric)
    return Interval.of_mean([a[s] - b[s] for s in sorted(a.keys() & b.keys()) if math.isfinite(a[s] - b[s])])


def _direction(iv: Interval) -> str:
    """higher / lower / no clear difference; ``not measured`` without seeds, inconclusive with one."""
    if iv.n == 0:
        return NOT_MEASURED
    if not iv.has_interval:
        return INCONCLUSIVE
    if iv.low > 0:
        return "higher"
    if iv.high < 0:
        return "lower"
    return "no clear difference"


def idea_summary(idea: Idea, result: SweepResult) -> str:
    """One sentence: for each variant, on how many (base, measure) pairs it is better or worse than the
    baseline (better: lower stalls, oscillation and all-zero visits; higher time in band and cap share)."""
    baseline = result.variant_names[0]
    parts = []
    for variant in result.variant_names[1:]:
        better = worse = total = 0
        for base in result.bases:
            for world, metric in idea.measures:
                try:
                    d = _direction(difference(result, base, variant, baseline, world, metric))
                except WallfollowError:
                    continue
                if d in (NOT_MEASURED, INCONCLUSIVE):  # nothing to count without an interval
                    continue
                total += 1
                good = "lower" if metric in LOWER_IS_BETTER else "higher"
                better += d == good
                worse += d not in (good, "no clear difference")
        parts.append(f"*{variant}* is better on {better} and worse on {worse} of {total}")
    return (
        f"In short, against *{baseline}* over the {counted(len(result.bases), 'base')} and the measures in "
        "the table: " + "; ".join(parts) + " (the others show no clear difference)."
    )


def idea_sentences(idea: Idea, result: SweepResult) -> list[str]:
    """One sentence per (base, variant) against the sweep's baseline, on the idea's measures."""
    baseline = result.variant_names[0]
    out = []
    for base in result.bases:
        for variant in result.variant_names[1:]:
            parts = []
            for world, metric in idea.measures:
                try:
                    iv = difference(result, base, variant, baseline, world, metric)
                except WallfollowError:  # a metric this world does not have
                    continue
                label = f"{LABELS.get(metric, metric)} in {world}"
                d = _direction(iv)
                parts.append(f"{label} {d}" if d == NOT_MEASURED else f"{label} {d} ({iv.text(3)})")
            if parts:
                out.append(f"*{variant}* against *{baseline}* on `{base}`: " + "; ".join(parts) + ".")
    return out


def beyond_section(results: list[tuple[Idea, SweepResult]], out: Path, report_dir: Path) -> list[str]:
    """The report's "Beyond the paper" lines: per idea, its sweep's description, the sentences and a link
    to its full table (``sweep.md``) and figures."""
    lines = [
        "## Beyond the paper",
        "",
        "Each idea is a sweep (`src/wallfollow/configs/sweeps/`, run with `wallfollow sweep`): its variants "
        "on both the `paper` and the `robust` base, the same seeds for every variant, greedy evaluation in "
        "office and hospital. Differences are per-seed (variant minus the sweep's first variant) with their "
        "95% t interval, `mean [low, high]`; *higher* or *lower* only when the whole interval is on one "
        "side of 0.",
        "",
    ]
    for idea, result in results:
        seeds = result.sweep.seeds
        rel = (out / idea.sweep / "sweep.md").relative_to(report_dir).as_posix()
        lines += [
            f"### {idea.title}",
            "",
            f"{result.sweep.description} {len(seeds)} seeds; full table with every metric: [{rel}]({rel}).",
            "",
        ]
        lines += _summary_table(idea, result)
        lines += [idea_summary(idea, result), ""]
        lines += [f"- {s}" for s in idea_sentences(idea, result)]
        lines.append("")
    return lines


def _summary_table(idea: Idea, result: SweepResult) -> list[str]:
    cols = list(idea.measures)
    head = "| base | variant | " + " | ".join(f"{LABELS.get(m, m)} ({w})" for w, m in cols) + " |"
    lines = [head, "|---|---|" + "---|" * len(cols)]
    for base in result.bases:
        for variant in result.variant_names:
            cells = []
            for world, metric in cols:
                try:
                    cells.append(result.interval(base, variant, world, metric).text(3))
                except WallfollowError:
                    cells.append("-")
            lines.append(f"| {base} | {variant} | " + " | ".join(cells) + " |")
    return [*lines, ""]
