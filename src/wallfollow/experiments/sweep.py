"""``wallfollow sweep SWEEP.toml``: a grid of config variants x training seeds, one table with 95% intervals.

A sweep file (``sweepfile.py``; README "Sweeps" has the format) names base configs, variants, training
seeds and the worlds the final Q is evaluated in. A trial is (base, variant, block of seeds): one
``trial.run_trial`` (its seeds train in lockstep, then each seed's final Q runs greedily from the same
seeded start poses in every world), run by ``runner.run_all`` in this process, on a process pool or on
Ray; it writes each seed's ``result.json``, and a seed whose ``result.json`` was made with the same
resolved config and evaluation is not run again. Results are sorted before they are aggregated, so
``sweep.md`` and ``sweep.json`` do not depend on the backend or the number of jobs.

```
OUT/
  sweep.md  sweep.json  figures/METRIC-WORLD.png
  BASE/VARIANT/seed-N/   the training run directory (eval/ included) plus result.json
```
"""

from __future__ import annotations

import json
import math
import shutil
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

from wallfollow.config import Config
from wallfollow.errors import WallfollowError
from wallfollow.experiments.runner import Report, progress_bar, run_all
from wallfollow.experiments.stats import SEED_SHARES, Interval, over_seeds
from wallfollow.experiments.sweep_report import write_sweep_report
from wallfollow.experiments.sweepfile import Sweep, load_sweep, slugify
from wallfollow.experiments.trial import UNITS, EvalPoint, TrialSpec, run_trial
from wallfollow.run.checkpoint import config_sha256
from wallfollow.run.folders import claim_folder, release_claim
from wallfollow.run.metrics import json_safe
from wallfollow.run.rundir import RunDir, atomic_write_text

__all__ = [
    "SweepResult", "SweepTrial", "aggregate", "load_sweep", "plan_trials", "run_sweep", "run_sweeps",
    "sweep_trial",
]  # fmt: skip


@dataclass(frozen=True)
class SweepTrial:
    """One trial of a sweep: the trial and what each seed's ``result.json`` records besides its metrics."""

    base: str
    variant: str
    overrides: tuple[str, ...]
    evaluation: dict[str, Any]  # Sweep.evaluation
    trial: TrialSpec


def sweep_trial(spec: SweepTrial, report: Report | None = None) -> list[dict[str, Any]]:
    """Run the trial, write each seed's ``result.json``; returns the records as written, in seed order."""
    labels = {p.key: p.label for p in spec.trial.points}
    records = []
    for result in run_trial(spec.trial, report):
        cfg = replace(spec.trial.cfg, seed=result.seed)
        record = {
            "base": spec.base,
            "variant": spec.variant,
            "seed": result.seed,
            "overrides": list(spec.overrides),
            "config_sha256": config_sha256(cfg),
            "evaluation": spec.evaluation,
            "metrics": {labels[k]: json_safe(m) for k, m in result.evals.items()},
            "train_wall_s": result.train_wall_s,
            "states": result.states,
        }
        text = json.dumps(record, indent=2, ensure_ascii=False) + "\n"
        atomic_write_text(spec.trial.run_path(result.seed) / "result.json", text)
        records.append(json.loads(text))  # exactly what a later run reads back
    return records


def _done_record(path: Path, cfg: Config, evaluation: dict[str, Any], force: bool) -> dict[str, Any] | None:
    """The seed's record if ``path`` holds one made with ``cfg`` and ``evaluation``; None to (re)run it."""
    if not path.is_file():
        return None
    try:
        record = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        if force:
            return None
        raise WallfollowError("unreadable result.json; delete it or rerun with --force", str(path)) from None
    if isinstance(record, dict) and record.get("config_sha256") == config_sha256(cfg):
        if record.get("evaluation") == evaluation and isinstance(record.get("metrics"), dict):
            return record
    if force:
        return None
    raise WallfollowError(
        "was made with another config or evaluation than the sweep file now gives (did the sweep file "
        "change?); rerun with --force to replace it, or choose another --out",
        str(path),
    )


def eval_points(sweep: Sweep, cfg: Config) -> tuple[EvalPoint, ...]:
    """The final Q of ``cfg`` in every world of the sweep."""
    final = sum(st.episodes for st in cfg.stages)
    return tuple(EvalPoint(final, label, world, sweep.starts, sweep.cap_s, sweep.eval_seed)
                 for label, world in sweep.worlds)  # fmt: skip


def plan_trials(
    sweep: Sweep, out: Path, force: bool = False
) -> tuple[list[SweepTrial], list[dict[str, Any]]]:
    """(trials still to run, records of the seeds already done); see :func:`run_sweep` for ``force``."""
    specs, done = [], []
    for base in sweep.bases:
        for v in sweep.variants:
            folder = (Path(out) / slugify(base) / v.slug).resolve()
            pending = []
            for seed in sweep.seeds:
                cfg = sweep.config(base, v.name, seed)
                record = _done_record(folder / f"seed-{seed}" / "result.json", cfg, sweep.evaluation, force)
                if record is None:
                    pending.append(seed)
                else:
                    done.append({**record, "base": base, "variant": v.name})
            cfg = sweep.configs[(base, v.name)]
            points = eval_points(sweep, cfg)
            size = sweep.seeds_per_trial or max(len(pending), 1)
            for k in range(0, len(pending), size):
                block = tuple(pending[k : k + size])
                trial = TrialSpec(
                    cfg, block, str(folder), points, "sweep", (("base", base), ("variant", v.name))
                )
                specs.append(SweepTrial(base, v.name, v.overrides, sweep.evaluation, trial))
    return specs, done


@dataclass
class SweepResult:
    """Every seed's record and the aggregate (``sweep.json``'s content) of a sweep."""

    sweep: Sweep
    records: list[dict[str, Any]]  # one per (base, variant, seed), in the sweep file's order
    table: dict[str, Any]  # see :func:`aggregate`
    trained: int = 0  # seeds trained by this call
    skipped: int = 0  # seeds already done
    copied: int = 0  # seeds of this call copied from the same trial of another variant or sweep
    report_path: Path | None = None  # OUT/sweep.md when written

    @property
    def variant_names(self) -> list[str]:
        return self.sweep.variant_names

    @property
    def bases(self) -> list[str]:
        return list(self.sweep.bases)

    def cell(self, base: str, variant: str, world: str, metric: str) -> dict[str, Any]:
        """{"mean", "low", "high", "n", "values"} of one metric (None for what is not finite)."""
        try:
            cell: dict[str, Any] = self.table["results"][base][variant][world][metric]
        except KeyError:
            raise WallfollowError(f"no {metric!r} for ({base!r}, {variant!r}) in {world!r}") from None
        return cell

    def values(self, base: str, variant: str, world: str, metric: str) -> dict[int, float]:
        """{seed: value} of one metric (NaN where it was not finite)."""
        raw = self.cell(base, variant, world, metric)["values"]
        return {int(s): math.nan if v is None else float(v) for s, v in raw.items()}

    def interval(self, base: str, variant: str, world: str, metric: str) -> Interval:
        """The metric's 95% interval over seeds (``stats.over_seeds``)."""
        return over_seeds(metric, self.values(base, variant, world, metric).values())


def run_sweep(
    sweep: Sweep,
    out: Path,
    backend: str = "local",
    jobs: int | None = None,
    show_progress: bool = True,
    force: bool = False,
    report: bool = True,
) -> SweepResult:
    """Run every trial not yet done into ``out``, aggregate, and (``report``) write sweep.md, sweep.json and
    the figures. ``force`` reruns seeds whose result.json was made with another config or evaluation
    (without it they are refused); seeds already done with the same config are never rerun. ``out`` is
    marked as a sweep's and locked by this process while it runs (``run/folders.py``)."""
    one = [(sweep, Path(out))]
    return run_sweeps(one, backend, jobs, show_progress, force, report, f"sweep {sweep.name}")[0]


def run_sweeps(
    sweeps: Sequence[tuple[Sweep, Path]],
    backend: str = "local",
    jobs: int | None = None,
    show_progress: bool = True,
    force: bool = False,
    report: bool = True,
    desc: str = "sweeps",
    extra: Sequence[ExtraWork] = (),
) -> list[SweepResult]:
    """:func:`run_sweep` for several sweeps, each into its own folder, on one pool: no core waits for the
    last trial of one sweep before the next sweep begins, the longest trials start first, and a sweep's
    report is written as soon as its last trial is in. A trial that two sweeps share (the same resolved
    config, seeds and evaluation, such as a base config's own variant) runs once; the other folders get a
    copy of its seeds' runs, with records of their own. ``extra`` work (``reproduce``'s own trials) runs on
    the same pool, each result handed to its ``done``."""
    locks = []
    try:
        for _sweep, out in sweeps:
            locks.append(claim_folder(out, "sweep", "sweep", legacy_files=("sweep.json",)))
        plans = [plan_trials(sweep, out, force) for sweep, out in sweeps]
        specs = [spec for planned, _done in plans for spec in planned]
        owner = [k for k, (planned, _done) in enumerate(plans) for _spec in planned]  # spec -> its sweep
        missing = [len(planned) for planned, _done in plans]
        new: list[list[dict[str, Any]]] = [[] for _ in sweeps]
        copied = [0 for _ in sweeps]
        results: dict[int, SweepResult] = {}

        def finish(k: int) -> None:
            (sweep, out), done = sweeps[k], plans[k][1]
            results[k] = _result(sweep, done, new[k], len(new[k]) - copied[k], copied[k])
            if report:
                results[k].report_path = write_sweep_report(sweep, results[k].table, out)

        for k in range(len(sweeps)):
            if not missing[k]:
                finish(k)
        for i, records, was_copied in _run_once_each(specs, extra, backend, jobs, show_progress, desc):
            k = owner[i]
            new[k] += records
            copied[k] += len(records) if was_copied else 0
            missing[k] -= 1
            if not missing[k]:
                finish(k)
        return [results[k] for k in range(len(sweeps))]
    finally:
        for lock in locks:
            release_claim(lock)


@dataclass(frozen=True)
class ExtraWork:
    """Work of another kind run on a sweep's pool: ``work(item, report)`` (a top-level function, so that it
    pickles), ``units`` of progress, and ``done(result)`` called in this process when it is in."""

    work: Callable[[Any, Report | None], Any]
    item: Any
    units: int
    done: Callable[[Any], None]
    work_s: float = 0.0  # how long it runs, as TrialSpec.work_s: the longest work starts first


def _run_once_each(
    specs: Sequence[SweepTrial],
    extra: Sequence[ExtraWork],
    backend: str,
    jobs: int | None,
    show_progress: bool,
    desc: str,
) -> Iterator[tuple[int, list[dict[str, Any]], bool]]:
    """(index in ``specs``, records, whether they were copied) of every trial as it finishes: each distinct
    trial run, the longest first (among the ``extra`` work too, whose results go to their ``done``), and
    each repeat of one given copies of its runs (:func:`_copy_trial`) as soon as it is done."""
    runs: dict[tuple[Any, ...], int] = {}  # a trial's key -> the index of the spec that runs it
    repeats: dict[int, list[int]] = {}
    for i, spec in enumerate(specs):
        first = runs.setdefault(_trial_key(spec), i)
        if first != i:
            repeats.setdefault(first, []).append(i)
    jobs_list: list[tuple[int, Any, Any]] = [(i, sweep_trial, specs[i]) for i in runs.values()]
    jobs_list += [(-1 - j, x.work, x.item) for j, x in enumerate(extra)]  # negative: extra work
    units = {i: specs[i].trial.units for i in runs.values()} | {-1 - j: x.units for j, x in enumerate(extra)}
    work = {i: specs[i].trial.work_s for i in runs.values()} | {-1 - j: x.work_s for j, x in enumerate(extra)}
    jobs_list.sort(key=lambda job: -work[job[0]])
    with progress_bar(desc, sum(units.values()), UNITS, show_progress) as bar:
        for i, result in run_all(
            _numbered, jobs_list, jobs, backend, bar, lambda j: units[j[0]], show_progress
        ):
            if i < 0:
                extra[-1 - i].done(result)
                continue
            yield i, result, False
            for j in repeats.get(i, []):
                yield j, _copy_trial(specs[i], specs[j], result), True


def _result(
    sweep: Sweep, done: Sequence[dict[str, Any]], new: Sequence[dict[str, Any]], trained: int, copied: int
) -> SweepResult:
    """The sweep's result from the records of seeds done before and of those just run or copied."""
    by_key = {(r["base"], r["variant"], r["seed"]): r for r in [*done, *new]}
    ordered = [by_key[(b, v.name, s)] for b in sweep.bases for v in sweep.variants for s in sweep.seeds]
    table = aggregate(sweep, ordered)
    return SweepResult(sweep, ordered, table, trained=trained, skipped=len(done), copied=copied)


def _numbered(job: tuple[int, Any, Any], report: Report | None = None) -> tuple[int, Any]:
    """``work(item, report)`` of ``job = (number, work, item)``, the number returned with the result."""
    number, work, item = job
    return number, work(item, report)


def _trial_key(spec: SweepTrial) -> tuple[Any, ...]:
    """What makes two trials give the same bytes: the resolved config, the seeds and the evaluation."""
    return (config_sha256(spec.trial.cfg), spec.trial.seeds, spec.trial.points, json.dumps(spec.evaluation))


def _copy_trial(
    done: SweepTrial, copy: SweepTrial, records: Sequence[dict[str, Any]]
) -> list[dict[str, Any]]:
    """Give ``copy``'s folder the runs of ``done`` (the same trial in another sweep) and records of its
    own: each run copied whole, then its ``result.json`` written last, with ``copy``'s base and variant."""
    out = []
    for record in records:
        seed = int(record["seed"])
        src, dst = done.trial.run_path(seed), copy.trial.run_path(seed)
        if dst.exists():
            shutil.rmtree(dst)
        shutil.copytree(src, dst, ignore=shutil.ignore_patterns("result.json"))
        run = RunDir(dst)  # its meta.json names copy's base and variant, not those of done
        run.write_meta({**json.loads(run.meta_path.read_text(encoding="utf-8")), **dict(copy.trial.meta)})
        mine = {**record, "base": copy.base, "variant": copy.variant, "overrides": list(copy.overrides)}
        text = json.dumps(mine, indent=2, ensure_ascii=False) + "\n"
        atomic_write_text(dst / "result.json", text)
        out.append(json.loads(text))
    return out


def _finite(v: Any) -> float | None:
    """A metric value as a float (a bool as 0 / 1), None when missing or not finite."""
    if isinstance(v, bool):
        return float(v)
    if isinstance(v, int | float) and math.isfinite(v):
        return float(v)
    return None


def aggregate(sweep: Sweep, records: Sequence[dict[str, Any]]) -> dict[str, Any]:
    """``sweep.json``: the sweep's settings and, per base / variant / world / metric, the mean, low and high
    of its 95% interval over seeds (``stats.over_seeds``), n and the per-seed values (None for what is not
    finite; low and high None for one seed)."""
    results: dict[str, Any] = {}
    worlds = [w for w, _ in sweep.worlds]
    pooled: dict[str, Any] = {}
    for base in sweep.bases:
        results[base], pooled[base] = {}, {}
        for v in sweep.variants:
            recs = [r for r in records if r["base"] == base and r["variant"] == v.name]
            results[base][v.name] = {world: _cells(recs, world) for world in worlds}
            pooled[base][v.name] = _pooled_cells(recs, worlds)
    return {
        "name": sweep.name,
        "description": sweep.description,
        "bases": list(sweep.bases),
        "variants": [
            {"name": v.name, "overrides": list(v.overrides), "append_stages": list(v.append_stages)}
            for v in sweep.variants
        ],
        "seeds": list(sweep.seeds),
        "worlds": [w for w, _ in sweep.worlds],
        "evaluation": {"starts": sweep.starts, "cap_s": sweep.cap_s, "eval_seed": sweep.eval_seed},
        "results": results,
        **({"all_worlds": pooled} if len(worlds) > 1 else {}),
    }


def _cells(recs: Sequence[dict[str, Any]], world: str) -> dict[str, Any]:
    """{metric: {"mean", "low", "high", "n", "values"}} of one (base, variant) in ``world``."""
    names = sorted({m for r in recs for m, x in r["metrics"][world].items() if not isinstance(x, str)})
    return _intervals({m: {str(r["seed"]): _finite(r["metrics"][world].get(m)) for r in recs} for m in names})


def _pooled_cells(recs: Sequence[dict[str, Any]], worlds: Sequence[str]) -> dict[str, Any]:
    """The cells of one (base, variant) over all ``worlds``: each seed's value is its mean over the worlds
    where the metric is defined (for a share of runs with the same starts everywhere, the share of all its
    runs); for a share of seeds (clean followers) a seed counts when it is one in every world. The interval
    is over seeds as in one world."""
    names = sorted(
        {m for r in recs for w in worlds for m, x in r["metrics"][w].items() if not isinstance(x, str)}
    )
    per_metric = {}
    for metric in names:
        values: dict[str, float | None] = {}
        for r in recs:
            xs = [x for w in worlds if (x := _finite(r["metrics"][w].get(metric))) is not None]
            if not xs:
                values[str(r["seed"])] = None
            elif metric in SEED_SHARES:
                values[str(r["seed"])] = float(all(x > 0 for x in xs))
            else:
                values[str(r["seed"])] = sum(xs) / len(xs)
        per_metric[metric] = values
    return _intervals(per_metric)


def _intervals(per_metric: Mapping[str, Mapping[str, float | None]]) -> dict[str, Any]:
    """{metric: {"mean", "low", "high", "n", "values"}} from each metric's per-seed values."""
    cells = {}
    for metric, values in per_metric.items():
        iv = over_seeds(metric, values.values())
        cells[metric] = {
            "mean": _finite(iv.mean),
            "low": _finite(iv.low),
            "high": _finite(iv.high),
            "n": iv.n,
            "values": values,
        }
    return cells
