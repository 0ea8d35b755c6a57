"""``wallfollow sweep SWEEP.toml``: a grid of config variants x training seeds, one table with 95% CIs.

A sweep file names base configs, variants (``--set`` style overrides, optionally extra curriculum
stages, optionally crossed with a ``[grid]`` of values), training seeds, and the worlds the final Q is
evaluated in (README "Sweeps" has the format). A *trial* is (base, variant, block of seeds): its seeds
train in lockstep with one ``train_many`` call, then each seed's final Q runs greedily from the same
seeded start poses in every world. The trial function :func:`run_trial` is the same under the local
process pool and under Ray; it writes each seed's ``result.json``, and a seed whose ``result.json`` was
made with the same resolved config and evaluation is not run again. Results are sorted before they are
aggregated, so ``sweep.md`` and ``sweep.json`` do not depend on the backend or the number of jobs.

```
OUT/
  sweep.md  sweep.json  figures/METRIC-WORLD.png
  BASE/VARIANT/seed-N/   the training run directory plus result.json
```
"""

from __future__ import annotations

import dataclasses
import itertools
import json
import math
import os
import re
import sys
import tomllib
import unicodedata
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import tomli_w

from wallfollow.config import (
    BUILTIN_CONFIGS,
    Config,
    _from_dict,
    apply_overrides,
    load_config,
    to_dict,
    validate,
)
from wallfollow.errors import WallfollowError
from wallfollow.experiments.claims import Interval
from wallfollow.run.checkpoint import config_sha256
from wallfollow.run.rundir import atomic_write_text
from wallfollow.run.train import train_many
from wallfollow.sim.maps import BUILTIN_WORLDS, resolve_world

BACKENDS = ("local", "ray")
RAY_MISSING = "--backend ray needs the ray extra: pip install 'wallfollow[ray]'"
# The table's columns: (metric in result.json, column header, axis label with units, digits)
TABLE_METRICS = (
    ("time_in_band", "time_in_band", "time in band [share of states]", 3),
    ("stalls_per_100m", "stalls_per_100m", "stalls per 100 m travelled", 2),
    ("mean_survival_s", "mean_survival_s", "mean survival [s]", 1),
    ("coverage", "coverage", "coverage [share of the wall line]", 3),
    ("mean_speed_mps", "mean_speed_mps", "mean speed [m/s]", 3),
    ("oscillation_per_m", "oscillation_per_m", "left-right turn switches per m", 2),
    ("zero_q_share", "zero_q_share", "visits to all-zero Q states [share]", 3),
    ("clean_follower", "clean share", "clean followers [share of seeds]", 2),
)
_TOP_KEYS = {"name", "description", "bases", "seeds", "worlds", "starts", "cap_s", "eval_seed",
             "seeds_per_trial", "variants", "grid"}  # fmt: skip
_VARIANT_KEYS = {"name", "set", "append_stages"}
_GREEK = {"α": "alpha", "β": "beta", "γ": "gamma", "δ": "delta", "ε": "epsilon", "λ": "lambda", "μ": "mu",
          "σ": "sigma", "ω": "omega"}  # fmt: skip


# ---------------------------------------------------------------------------------------------------------
# the sweep file


@dataclass(frozen=True)
class Variant:
    """One variant: overrides (its ``set``, then its grid point) on top of a base, extra stages first."""

    name: str
    slug: str  # its folder name
    overrides: tuple[str, ...] = ()
    append_stages: tuple[dict[str, Any], ...] = ()  # StageConfig fields, validated by the config loader


@dataclass(frozen=True)
class Sweep:
    """A parsed, validated sweep file; ``configs`` holds every (base, variant) config resolved, seed 0."""

    path: Path
    name: str
    description: str
    bases: tuple[str, ...]  # labels: a built-in name or a config file's stem
    seeds: tuple[int, ...]
    worlds: tuple[tuple[str, str], ...]  # (label, built-in name or absolute path)
    starts: int
    cap_s: float
    eval_seed: int
    seeds_per_trial: int  # 0: all seeds of a (base, variant) in one trial
    variants: tuple[Variant, ...]
    configs: Mapping[tuple[str, str], Config] = field(repr=False, compare=False)

    @property
    def variant_names(self) -> list[str]:
        return [v.name for v in self.variants]

    @property
    def evaluation(self) -> dict[str, Any]:
        """What a seed's result depends on besides its config; stored in and checked against result.json."""
        return {
            "worlds": dict(self.worlds),
            "starts": self.starts,
            "cap_s": self.cap_s,
            "eval_seed": self.eval_seed,
        }

    def config(self, base: str, variant: str, seed: int) -> Config:
        """The resolved config of one seed of (base, variant)."""
        return dataclasses.replace(self.configs[(base, variant)], seed=seed)


def slugify(text: str) -> str:
    """A readable ASCII folder name: ``"γ 0.1 (paper)"`` -> ``"gamma-0.1-paper"``."""
    text = "".join(_GREEK.get(c, c) for c in text)
    text = unicodedata.normalize("NFKD", text).encode("ascii", "ignore").decode("ascii")
    return re.sub(r"[^A-Za-z0-9._]+", "-", text).strip("-.").lower()


def _fail(where: str, key: str, message: str) -> WallfollowError:
    return WallfollowError(message, f"{where}: {key}" if key else where)


def _check_keys(table: Mapping[str, Any], known: set[str], where: str, prefix: str) -> None:
    for k in table:
        if k not in known:
            key = f"{prefix}.{k}" if prefix else k
            raise _fail(where, key, f"unknown key; known keys here: {', '.join(sorted(known))}")


def _get(
    data: Mapping[str, Any],
    key: str,
    tp: type | tuple[type, ...],
    where: str,
    what: str,
    default: Any = None,
    prefix: str = "",
) -> Any:
    """``data[key]`` checked to be a ``tp`` (bool is never an int here), or ``default`` when absent."""
    full = f"{prefix}.{key}" if prefix else key
    if key not in data:
        if default is None:
            raise _fail(where, full, f"missing; it must be {what}")
        return default
    value = data[key]
    if isinstance(value, bool) and bool not in (tp if isinstance(tp, tuple) else (tp,)):
        raise _fail(where, full, f"must be {what}, got {value!r}")
    if not isinstance(value, tp):
        raise _fail(where, full, f"must be {what}, got {value!r}")
    return value


def _str_list(
    data: Mapping[str, Any], key: str, where: str, prefix: str = "", required: bool = True
) -> list[str]:
    full = f"{prefix}.{key}" if prefix else key
    value = _get(data, key, list, where, "a list of strings", None if required else [], prefix)
    for i, v in enumerate(value):
        if not isinstance(v, str):
            raise _fail(where, f"{full}.{i}", f"must be a string, got {v!r}")
    return list(value)


def _toml_value(value: Any) -> str:
    """A TOML value as an override's right-hand side (``0.1``, ``"office"``, ``[1.0, 2.0]``)."""
    return tomli_w.dumps({"v": value}).split("=", 1)[1].strip()


def _short_value(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return f"{value:g}"
    if isinstance(value, list):
        return "[" + ",".join(_short_value(v) for v in value) + "]"
    return str(value)


def _flat(table: Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
    """``[grid]`` with unquoted dotted keys (nested tables) as dotted keys: ``agent.gamma``."""
    out: dict[str, Any] = {}
    for k, v in table.items():
        key = f"{prefix}.{k}" if prefix else k
        out.update(_flat(v, key) if isinstance(v, dict) else {key: v})
    return out


def _grid_points(grid: Mapping[str, Any], where: str) -> list[tuple[str, tuple[str, ...]]]:
    """(name suffix, overrides) of every point of the cartesian product, keys in file order."""
    keys = list(grid)
    for k in keys:
        values = grid[k]
        if not isinstance(values, list) or not values:
            raise _fail(where, f"grid.{k}", f"must be a non-empty list of values, got {values!r}")
    shorts = [k.rsplit(".", 1)[-1] for k in keys]
    labels = [s if shorts.count(s) == 1 else k for s, k in zip(shorts, keys, strict=True)]
    points = []
    for combo in itertools.product(*(grid[k] for k in keys)):
        name = ", ".join(f"{lab}={_short_value(v)}" for lab, v in zip(labels, combo, strict=True))
        points.append((name, tuple(f"{k}={_toml_value(v)}" for k, v in zip(keys, combo, strict=True))))
    return points


def _absolute_world(value: Any, base_dir: Path) -> Any:
    """A relative world path is relative to the sweep file, as in config files."""
    if (
        isinstance(value, str)
        and value not in BUILTIN_WORLDS
        and "\x00" not in value
        and not Path(value).is_absolute()
    ):
        return str((base_dir / value).resolve())
    return value


def _override_paths(item: str, base_dir: Path) -> str:
    """``stages.N.world=PATH`` with a relative PATH that exists next to the sweep file -> absolute."""
    key, sep, raw = item.partition("=")
    value = raw.strip().strip('"')
    if (
        sep
        and key.strip().endswith(".world")
        and value not in BUILTIN_WORLDS
        and (base_dir / value).is_file()
    ):
        return f"{key}={_toml_value(str((base_dir / value).resolve()))}"
    return item


def with_stages(cfg: Config, stages: Sequence[Mapping[str, Any]], base_dir: Path) -> Config:
    """``cfg`` with ``stages`` (StageConfig fields as TOML tables) appended to its curriculum, validated by
    the config loader; an error names ``append_stages.K.FIELD``."""
    data = to_dict(cfg)
    n = len(data["stages"])
    extra = []
    for st in stages:
        st = dict(st)
        if "world" in st:
            st["world"] = _absolute_world(st["world"], base_dir)
        extra.append(st)
    data["stages"] = [*data["stages"], *extra]
    try:
        out: Config = validate(_from_dict(Config, data))
        return out
    except WallfollowError as exc:
        where = exc.where or "stages"
        m = re.match(r"stages\.(\d+)(.*)", where)
        if m and int(m.group(1)) >= n:
            raise WallfollowError(exc.message, f"append_stages.{int(m.group(1)) - n}{m.group(2)}") from None
        raise WallfollowError(exc.message, f"append_stages: {where}") from None


def _variant(
    table: Any, i: int, where: str, base_dir: Path
) -> tuple[str, tuple[str, ...], tuple[dict[str, Any], ...]]:
    prefix = f"variants.{i}"
    if not isinstance(table, dict):
        raise _fail(where, prefix, "must be a table ([[variants]])")
    _check_keys(table, _VARIANT_KEYS, where, prefix)
    name = _get(table, "name", str, where, "a non-empty string", prefix=prefix).strip()
    if not name:
        raise _fail(where, f"{prefix}.name", "must be a non-empty string")
    overrides = _str_list(table, "set", where, prefix, required=False)
    for j, item in enumerate(overrides):
        if item.partition("=")[0].strip() == "seed":
            raise _fail(where, f"{prefix}.set.{j}", "the sweep chooses the seeds (`seeds`); drop seed=")
    stages = _get(table, "append_stages", list, where, "a list of stage tables", [], prefix)
    for j, st in enumerate(stages):
        if not isinstance(st, dict):
            raise _fail(where, f"{prefix}.append_stages.{j}", f"must be a table, got {st!r}")
    return name, tuple(_override_paths(o, base_dir) for o in overrides), tuple(dict(s) for s in stages)


def _resolve(base: Config, v: Variant, sets: int, i: int, where: str, base_dir: Path) -> Config:
    """Base, then the variant's appended stages, its first ``sets`` overrides (its ``set``), its grid."""
    cfg = base
    if v.append_stages:
        try:
            cfg = with_stages(cfg, v.append_stages, base_dir)
        except WallfollowError as exc:
            raise _fail(where, f"variants.{i}.{exc.where}", exc.message) from None
    for items, key in ((v.overrides[:sets], f"variants.{i}.set"), (v.overrides[sets:], "grid")):
        try:
            cfg = apply_overrides(cfg, list(items))
        except WallfollowError as exc:
            raise _fail(where, f"{key}: {exc.where}" if exc.where else key, exc.message) from None
    return cfg


def load_sweep(
    path: str | Path,
    base_overrides: Sequence[str] = (),
    seeds: Sequence[int] | None = None,
    starts: int | None = None,
    cap_s: float | None = None,
) -> Sweep:
    """Parse and validate a sweep file; every (base, variant) config is resolved here, so a bad key fails
    before anything runs. Errors name the file and the key: ``gamma.toml: variants.2.set: agent.gama``.

    ``base_overrides`` (``key=value``) apply to every base before its variants; ``seeds``, ``starts`` and
    ``cap_s`` replace the file's own (quick runs and tests).
    """
    from wallfollow.config import parse_seeds

    path = Path(path)
    where = str(path)
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise WallfollowError("no such sweep file", where) from None
    except (OSError, UnicodeDecodeError) as exc:
        raise WallfollowError(f"cannot read sweep file: {exc}", where) from None
    except tomllib.TOMLDecodeError as exc:
        raise WallfollowError(f"not valid TOML: {exc}", where) from None
    base_dir = path.resolve().parent
    _check_keys(data, _TOP_KEYS, where, "")
    name = _get(data, "name", str, where, "a folder name (letters, digits, . _ -)")
    if not re.fullmatch(r"[A-Za-z0-9_][A-Za-z0-9_.-]*", name):
        raise _fail(where, "name", f"must be a folder name of letters, digits and . _ -, got {name!r}")
    description = _get(data, "description", str, where, "a string", "")
    seeds_spec = _get(data, "seeds", str, where, 'a seed spec like "0-19" or "0,3,10-19"')
    try:
        file_seeds = tuple(parse_seeds(seeds_spec))
    except WallfollowError:
        raise _fail(where, "seeds", f"{seeds_spec!r} is not a list of seeds like 0-19 or 0,3,10-19") from None
    file_starts = _get(data, "starts", int, where, "a positive integer", 10)
    file_cap_s = float(_get(data, "cap_s", (int, float), where, "a positive number [s]", 300.0))
    seeds = file_seeds if seeds is None else tuple(sorted(set(seeds)))
    starts = file_starts if starts is None else starts
    cap_s = file_cap_s if cap_s is None else float(cap_s)
    if not seeds or any(isinstance(x, bool) or not isinstance(x, int) or x < 0 for x in seeds):
        raise WallfollowError(f"seeds must be integers >= 0, got {list(seeds)}")
    eval_seed = _get(data, "eval_seed", int, where, "an integer >= 0", 0)
    per_trial = _get(data, "seeds_per_trial", int, where, "an integer >= 0", 0)
    for key, ok in (
        ("starts", starts >= 1),
        ("cap_s", cap_s > 0 and math.isfinite(cap_s)),
        ("eval_seed", eval_seed >= 0),
        ("seeds_per_trial", per_trial >= 0),
    ):
        if not ok:
            value = {"starts": starts, "cap_s": cap_s, "eval_seed": eval_seed, "seeds_per_trial": per_trial}[
                key
            ]
            raise _fail(where, key, f"out of range: {value!r}")

    bases: dict[str, Config] = {}
    for i, b in enumerate(_str_list(data, "bases", where)):
        source: str | Path = b if b in BUILTIN_CONFIGS else base_dir / b
        label = b if b in BUILTIN_CONFIGS else Path(b).stem
        if not slugify(label) or label in bases:
            raise _fail(where, f"bases.{i}", f"{b!r} repeats or cannot name a folder; rename the file")
        try:
            base = load_config(source)
        except WallfollowError as exc:
            raise _fail(where, f"bases.{i}", str(exc)) from None
        bases[label] = apply_overrides(base, list(base_overrides)) if base_overrides else base
    if not bases:
        raise _fail(where, "bases", "must name at least one config")

    worlds: list[tuple[str, str]] = []
    for i, w in enumerate(_str_list(data, "worlds", where)):
        source = w if w in BUILTIN_WORLDS else str((base_dir / w).resolve())
        label = w if w in BUILTIN_WORLDS else Path(w).stem
        if label in dict(worlds):
            raise _fail(where, f"worlds.{i}", f"{w!r}: a world named {label!r} is already listed")
        try:
            resolve_world(source)
        except WallfollowError as exc:
            raise _fail(where, f"worlds.{i}", exc.message) from None
        worlds.append((label, source))
    if not worlds:
        raise _fail(where, "worlds", "must name at least one world")

    grid = _flat(_get(data, "grid", dict, where, "a table of key = [values]", {}))
    points = _grid_points(grid, where) if grid else [("", ())]
    raw_variants = _get(data, "variants", list, where, "a list of [[variants]] tables", [] if grid else None)
    if not raw_variants and not grid:
        raise _fail(where, "variants", "at least one [[variants]] table is needed")
    parsed = [_variant(t, i, where, base_dir) for i, t in enumerate(raw_variants)] or [("", (), ())]

    variants: list[Variant] = []
    configs: dict[tuple[str, str], Config] = {}
    for i, (vname, sets, stages) in enumerate(parsed):
        for suffix, grid_sets in points:
            full = ", ".join(p for p in (vname, suffix) if p)
            v = Variant(full, slugify(full), (*sets, *grid_sets), stages)
            clash = next((u for u in variants if u.name == v.name or u.slug == v.slug), None)
            if clash is not None and clash.name == v.name:
                raise _fail(
                    where, f"variants.{i}.name", f"{full!r} is used twice; variant names must be unique"
                )
            if clash is not None:
                message = f"{full!r} and {clash.name!r} would share the folder {v.slug!r}; rename one"
                raise _fail(where, f"variants.{i}.name", message)
            if not v.slug:
                raise _fail(where, f"variants.{i}.name", f"{full!r} cannot name a folder")
            for label, base in bases.items():
                configs[(label, v.name)] = _resolve(base, v, len(sets), i, where, base_dir)
            variants.append(v)
    return Sweep(path, name, description, tuple(bases), seeds, tuple(worlds), starts, cap_s, eval_seed,
                 per_trial, tuple(variants), configs)  # fmt: skip


# ---------------------------------------------------------------------------------------------------------
# one trial


@dataclass(frozen=True)
class TrialSpec:
    """One trial as plain data, so that it pickles for a process pool and for Ray."""

    base: str
    variant: str
    cfg: Config  # resolved; each seed replaces only ``seed``
    overrides: tuple[str, ...]
    seeds: tuple[int, ...]
    folder: str  # absolute path of OUT/BASE/VARIANT; seed N trains into folder/seed-N
    worlds: tuple[tuple[str, str], ...]  # (label, built-in name or absolute path)
    starts: int
    cap_s: float
    eval_seed: int

    @property
    def evaluation(self) -> dict[str, Any]:
        return {
            "worlds": dict(self.worlds),
            "starts": self.starts,
            "cap_s": self.cap_s,
            "eval_seed": self.eval_seed,
        }


def run_trial(spec: TrialSpec) -> list[dict[str, Any]]:
    """Train the trial's seeds in lockstep (one ``train_many``), evaluate each final Q greedily in every
    world, write each seed's ``result.json``; returns the records as written, in seed order."""
    import platform

    from wallfollow.agent.policy import GreedyPolicy
    from wallfollow.run.evaluate import evaluate_policy
    from wallfollow.run.metrics import (
        clean_follower,
        extra_metrics,
        hospital_doors,
        json_safe,
        rollout_metrics,
        wall_line_points,
    )
    from wallfollow.run.rundir import RunDir
    from wallfollow.sim.maps import load_map
    from wallfollow.version import __version__

    cfgs = [dataclasses.replace(spec.cfg, seed=s) for s in spec.seeds]
    metas = [
        {
            "wallfollow": __version__,
            "python": platform.python_version(),
            "by": "sweep",
            "base": spec.base,
            "variant": spec.variant,
            "config": c.name,
            "seed": c.seed,
            "trained_with_seeds": list(spec.seeds),
        }
        for c in cfgs
    ]
    runs = [
        RunDir.create(Path(spec.folder) / f"seed-{c.seed}", force=True, cfg=c, meta=m)
        for c, m in zip(cfgs, metas, strict=True)
    ]
    results = train_many(cfgs, runs)
    lines = {}
    for label, world in spec.worlds:
        grid = load_map(world).grid
        lines[label] = wall_line_points(
            grid.occupied, grid.resolution_m, grid.origin_m, spec.cfg.encoder.distance_m
        )
    doors = hospital_doors()
    records = []
    for cfg, run, meta, result in zip(cfgs, runs, metas, results, strict=True):
        run.write_meta(
            {**meta, "episodes": len(result.episodes), "states": result.states, "wall_s": result.wall_s}
        )
        metrics: dict[str, Any] = {}
        for label, world in spec.worlds:
            policy = GreedyPolicy(result.q)
            rollouts = evaluate_policy(cfg, policy, world, spec.starts, spec.cap_s, spec.eval_seed)
            m: dict[str, Any] = dict(rollout_metrics(rollouts, result.q, lines[label]))
            m.update(extra_metrics(world, rollouts, doors))
            m["clean_follower"] = clean_follower(rollouts)
            metrics[label] = json_safe(m)
        record = {
            "base": spec.base,
            "variant": spec.variant,
            "seed": cfg.seed,
            "overrides": list(spec.overrides),
            "config_sha256": config_sha256(cfg),
            "evaluation": spec.evaluation,
            "metrics": metrics,
            "train_wall_s": result.wall_s,
            "states": result.states,
        }
        text = json.dumps(record, indent=2, ensure_ascii=False) + "\n"
        atomic_write_text(run.path / "result.json", text)
        records.append(json.loads(text))  # exactly what a later run reads back
    return records


# ---------------------------------------------------------------------------------------------------------
# running a sweep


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


def plan_trials(sweep: Sweep, out: Path, force: bool = False) -> tuple[list[TrialSpec], list[dict[str, Any]]]:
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
            size = sweep.seeds_per_trial or max(len(pending), 1)
            for k in range(0, len(pending), size):
                specs.append(
                    TrialSpec(
                        base,
                        v.name,
                        sweep.configs[(base, v.name)],
                        v.overrides,
                        tuple(pending[k : k + size]),
                        str(folder),
                        sweep.worlds,
                        sweep.starts,
                        sweep.cap_s,
                        sweep.eval_seed,
                    )
                )
    return specs, done


def _local(specs: Sequence[TrialSpec], jobs: int | None) -> Iterator[list[dict[str, Any]]]:
    """Trials on a process pool of ``jobs`` workers (in this process for one job or one trial)."""
    from concurrent.futures import ProcessPoolExecutor, as_completed

    jobs = jobs if jobs is not None else (os.cpu_count() or 1)
    if jobs == 1 or len(specs) <= 1:
        for spec in specs:
            yield run_trial(spec)
        return
    with ProcessPoolExecutor(max_workers=min(jobs, len(specs))) as pool:
        for future in as_completed([pool.submit(run_trial, spec) for spec in specs]):
            yield future.result()


def _import_ray() -> Any:
    try:
        import ray
    except ImportError:
        raise WallfollowError(RAY_MISSING) from None
    return ray


def _ray(specs: Sequence[TrialSpec], jobs: int | None, verbose: bool) -> Iterator[list[dict[str, Any]]]:
    """Trials as Ray tasks: on the cluster at ``RAY_ADDRESS`` when set, else on a local Ray of ``jobs``
    CPUs (shut down at the end when started here). A cluster's nodes must share OUT's filesystem."""
    import logging

    ray = _import_ray()
    started = not ray.is_initialized()
    opts: dict[str, Any] = {"ignore_reinit_error": True}
    if not verbose:
        opts["logging_level"] = logging.WARNING
    address = os.environ.get("RAY_ADDRESS")
    if address:
        ray.init(address=address, **opts)
    else:
        ray.init(num_cpus=jobs, include_dashboard=False, **opts)
    try:
        remote = ray.remote(run_trial)
        pending = [remote.remote(spec) for spec in specs]
        while pending:
            ready, pending = ray.wait(pending, num_returns=1)
            try:
                records: list[dict[str, Any]] = ray.get(ready[0])
            except ray.exceptions.RayTaskError as exc:
                cause = getattr(exc, "cause", None)
                if isinstance(cause, WallfollowError):
                    raise WallfollowError(cause.message, cause.where) from None
                raise
            yield records
    finally:
        if started:
            ray.shutdown()


@dataclass
class SweepResult:
    """Every seed's record and the aggregate (``sweep.json``'s content) of a sweep."""

    sweep: Sweep
    records: list[dict[str, Any]]  # one per (base, variant, seed), in the sweep file's order
    table: dict[str, Any]  # see :func:`aggregate`
    trained: int = 0  # seeds trained by this call
    skipped: int = 0  # seeds already done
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
        """The 95% t interval of the mean over seeds, as ``claims.Interval``."""
        return Interval.of_mean(list(self.values(base, variant, world, metric).values()))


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
    (without it they are refused); seeds already done with the same config are never rerun."""
    from tqdm import tqdm

    if backend not in BACKENDS:
        raise WallfollowError(f"--backend must be one of {', '.join(BACKENDS)}, got {backend!r}")
    if backend == "ray":
        _import_ray()  # a missing extra fails before anything runs
    out = Path(out)
    specs, done = plan_trials(sweep, out, force)
    by_key = {(r["base"], r["variant"], r["seed"]): r for r in done}
    total = sum(len(s.seeds) for s in specs)
    bar_opts: dict[str, Any] = {"unit": "seed", "file": sys.stderr, "mininterval": 0.5}
    with tqdm(
        total=total, desc=f"sweep {sweep.name}", disable=not show_progress or not total, **bar_opts
    ) as bar:
        batches = _ray(specs, jobs, show_progress) if backend == "ray" and specs else _local(specs, jobs)
        for records in batches:
            for r in records:
                by_key[(r["base"], r["variant"], r["seed"])] = r
            bar.update(len(records))
    ordered = [by_key[(b, v.name, s)] for b in sweep.bases for v in sweep.variants for s in sweep.seeds]
    result = SweepResult(sweep, ordered, aggregate(sweep, ordered), trained=total, skipped=len(done))
    if report:
        result.report_path = write_sweep_report(sweep, result.table, out)
    return result


# ---------------------------------------------------------------------------------------------------------
# aggregate and report


def _finite(v: Any) -> float | None:
    """A metric value as a float (a bool as 0 / 1), None when missing or not finite."""
    if isinstance(v, bool):
        return float(v)
    if isinstance(v, int | float) and math.isfinite(v):
        return float(v)
    return None


def aggregate(sweep: Sweep, records: Sequence[dict[str, Any]]) -> dict[str, Any]:
    """``sweep.json``: the sweep's settings and, per base / variant / world / metric, the mean, low and high
    of the 95% t interval over seeds, n and the per-seed values (None for what is not finite)."""
    results: dict[str, Any] = {}
    for base in sweep.bases:
        results[base] = {}
        for v in sweep.variants:
            recs = [r for r in records if r["base"] == base and r["variant"] == v.name]
            per_world: dict[str, Any] = {}
            for world, _ in sweep.worlds:
                names = sorted(
                    {m for r in recs for m, x in r["metrics"][world].items() if not isinstance(x, str)}
                )
                cells = {}
                for metric in names:
                    values = {str(r["seed"]): _finite(r["metrics"][world].get(metric)) for r in recs}
                    iv = Interval.of_mean([x for x in values.values() if x is not None])
                    cells[metric] = {
                        "mean": _finite(iv.mean),
                        "low": _finite(iv.low),
                        "high": _finite(iv.high),
                        "n": iv.n,
                        "values": values,
                    }
                per_world[world] = cells
            results[base][v.name] = per_world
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
    }


def seed_ranges(seeds: Sequence[int]) -> str:
    """``[0, 1, 2, 5]`` -> ``"0-2,5"`` (the ``seeds`` spec back)."""
    parts: list[str] = []
    for _, group in itertools.groupby(enumerate(sorted(seeds)), lambda p: p[1] - p[0]):
        run = [s for _, s in group]
        parts.append(str(run[0]) if len(run) == 1 else f"{run[0]}-{run[-1]}")
    return ",".join(parts)


def _cell_text(cell: Mapping[str, Any] | None, digits: int, n_row: int) -> str:
    """``mean ± half-width`` of the 95% interval; a cell over fewer seeds than its row says so."""
    if cell is None or cell["n"] == 0 or cell["mean"] is None:
        return "-"
    text = f"{cell['mean']:.{digits}f}"
    if cell["high"] is not None:
        text += f" ± {cell['high'] - cell['mean']:.{digits}f}"
    if cell["n"] != n_row:
        text += f" (n={cell['n']})"
    return text


def _md(text: str) -> str:
    return text.replace("|", "\\|")


def _changes(v: Mapping[str, Any]) -> str:
    parts = [f"`{o}`" for o in v["overrides"]]
    for st in v["append_stages"]:
        parts.append("appended stage (" + ", ".join(f"{k}={_short_value(x)}" for k, x in st.items()) + ")")
    return _md(", ".join(parts)) if parts else "none (the base as it is)"


def write_sweep_report(sweep: Sweep, table: Mapping[str, Any], out: Path, figures: bool = True) -> Path:
    """``OUT/sweep.md`` (a table per world), ``OUT/sweep.json`` (``table``) and, with ``figures``, the
    comparison plots ``OUT/figures/METRIC-WORLD.png``; returns sweep.md's path. Nothing in sweep.md or
    sweep.json depends on timing, paths, the backend or the number of jobs."""
    from wallfollow.experiments.sweep_plots import plot_comparison

    out = Path(out)
    worlds = [w for w, _ in sweep.worlds]
    n = len(sweep.seeds)
    lines = [f"# Sweep `{sweep.name}`", ""]
    if sweep.description.strip():
        lines += [sweep.description.strip(), ""]
    lines += [
        f"Generated by `wallfollow sweep`: base configs {', '.join(f'`{b}`' for b in sweep.bases)}; {n} "
        f"training seeds ({seed_ranges(sweep.seeds)}) per (base, variant), trained in lockstep; each seed's "
        f"final Q run greedily in {', '.join(f'`{w}`' for w in worlds)} from {sweep.starts} seeded start "
        f"poses (evaluation seed {sweep.eval_seed}, the same starts for every seed), time cap "
        f"{sweep.cap_s:g} s. Each cell is the mean ± the half-width of the 95% t interval over seeds "
        "(n - 1 degrees of freedom); a cell over fewer seeds than its row names its n. *clean share*: the "
        "share of seeds whose final policy is a clean wall follower in that world (`metrics.clean_follower`:"
        " no stall in at least 8 runs and the reward region GOOD at least 70% of the time).",
        "",
        "## Variants",
        "",
        "| variant | changes to the base |",
        "|---|---|",
    ]
    lines += [f"| {_md(v['name'])} | {_changes(v)} |" for v in table["variants"]]
    lines.append("")
    header = " | ".join(h for _, h, _, _ in TABLE_METRICS)
    for world in worlds:
        lines += [
            f"## World `{world}`",
            "",
            f"| base | variant | n | {header} |",
            "|---|---|---|" + "---|" * len(TABLE_METRICS),
        ]
        for base in sweep.bases:
            for v in sweep.variants:
                cells = table["results"][base][v.name][world]
                texts = [_cell_text(cells.get(m), d, n) for m, _, _, d in TABLE_METRICS]
                lines.append(f"| {_md(base)} | {_md(v.name)} | {n} | " + " | ".join(texts) + " |")
        links = [f"[{h}](figures/{m}-{slugify(world)}.png)" for m, h, _, _ in TABLE_METRICS]
        lines += ["", "Figures: " + " · ".join(links), ""]
    lines += ["Every metric, with each seed's value, is in `sweep.json`.", ""]
    path = out / "sweep.md"
    atomic_write_text(path, "\n".join(lines))
    atomic_write_text(out / "sweep.json", json.dumps(table, indent=1, ensure_ascii=False) + "\n")
    if figures:
        plot_comparison(table, [(m, label) for m, _, label, _ in TABLE_METRICS], out / "figures")
    return path
