"""The sweep file: its format parsed and validated, every (base, variant) config resolved before anything
runs (README "Sweeps" has the format). Errors name the file and the key:
``gamma.toml: variants.2.set: agent.gama: unknown key``.
"""

from __future__ import annotations

import dataclasses
import itertools
import math
import re
import tomllib
import unicodedata
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import tomli_w

from wallfollow.config import BUILTIN_CONFIGS, Config, parse_seeds
from wallfollow.config_io import apply_overrides, from_dict, load_config, to_dict
from wallfollow.errors import WallfollowError
from wallfollow.experiments.testset import world_paths
from wallfollow.sim.maps import BUILTIN_WORLDS, GENERATED_PREFIX, resolve_world

_TOP_KEYS = {"name", "description", "bases", "seeds", "worlds", "starts", "cap_s", "eval_seed",
             "seeds_per_trial", "variants", "grid"}  # fmt: skip
_VARIANT_KEYS = {"name", "set", "append_stages"}
_GREEK = {"α": "alpha", "β": "beta", "γ": "gamma", "δ": "delta", "ε": "epsilon", "λ": "lambda", "μ": "mu",
          "σ": "sigma", "ω": "omega"}  # fmt: skip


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


def short_value(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return f"{value:g}"
    if isinstance(value, list):
        return "[" + ",".join(short_value(v) for v in value) + "]"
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
        name = ", ".join(f"{lab}={short_value(v)}" for lab, v in zip(labels, combo, strict=True))
        points.append((name, tuple(f"{k}={_toml_value(v)}" for k, v in zip(keys, combo, strict=True))))
    return points


def _absolute_world(value: Any, base_dir: Path) -> Any:
    """A relative world path is relative to the sweep file, as in config files (``generated:`` names
    are no paths)."""
    if (
        isinstance(value, str)
        and value not in BUILTIN_WORLDS
        and not value.startswith(GENERATED_PREFIX)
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
        out: Config = from_dict(data)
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


def seed_ranges(seeds: Sequence[int]) -> str:
    """``[0, 1, 2, 5]`` -> ``"0-2,5"`` (the ``seeds`` spec back)."""
    parts: list[str] = []
    for _, group in itertools.groupby(enumerate(sorted(seeds)), lambda p: p[1] - p[0]):
        run = [s for _, s in group]
        parts.append(str(run[0]) if len(run) == 1 else f"{run[0]}-{run[-1]}")
    return ",".join(parts)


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
    path = Path(path)
    where = str(path)
    data = _read(path)
    base_dir = path.resolve().parent
    _check_keys(data, _TOP_KEYS, where, "")
    name = _get(data, "name", str, where, "a folder name (letters, digits, . _ -)")
    if not re.fullmatch(r"[A-Za-z0-9_][A-Za-z0-9_.-]*", name):
        raise _fail(where, "name", f"must be a folder name of letters, digits and . _ -, got {name!r}")
    description = _get(data, "description", str, where, "a string", "")
    seeds, starts, cap_s, eval_seed, per_trial = _evaluation(data, where, seeds, starts, cap_s)
    bases = _bases(data, where, base_dir, base_overrides)
    worlds = _worlds(data, where, base_dir)
    variants, configs = _variants(data, where, base_dir, bases)
    return Sweep(path, name, description, tuple(bases), seeds, tuple(worlds), starts, cap_s, eval_seed,
                 per_trial, tuple(variants), configs)  # fmt: skip


def _read(path: Path) -> dict[str, Any]:
    try:
        return tomllib.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise WallfollowError("no such sweep file", str(path)) from None
    except (OSError, UnicodeDecodeError) as exc:
        raise WallfollowError(f"cannot read sweep file: {exc}", str(path)) from None
    except tomllib.TOMLDecodeError as exc:
        raise WallfollowError(f"not valid TOML: {exc}", str(path)) from None


def _evaluation(
    data: Mapping[str, Any], where: str, seeds: Sequence[int] | None, starts: int | None, cap_s: float | None
) -> tuple[tuple[int, ...], int, float, int, int]:
    """(seeds, starts, cap_s, eval_seed, seeds_per_trial): the file's, or the caller's where given."""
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
    values = {"starts": starts, "cap_s": cap_s, "eval_seed": eval_seed, "seeds_per_trial": per_trial}
    for key, ok in (
        ("starts", starts >= 1),
        ("cap_s", cap_s > 0 and math.isfinite(cap_s)),
        ("eval_seed", eval_seed >= 0),
        ("seeds_per_trial", per_trial >= 0),
    ):
        if not ok:
            raise _fail(where, key, f"out of range: {values[key]!r}")
    return tuple(seeds), starts, cap_s, eval_seed, per_trial


def _bases(
    data: Mapping[str, Any], where: str, base_dir: Path, base_overrides: Sequence[str]
) -> dict[str, Config]:
    """{label: config} of ``bases``: a built-in name or a config file's stem."""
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
    return bases


TEST_SET = "test-set"  # in ``worlds``: the ten buildings of the fixed test set (``testset.py``)
_GLOB_CHARS = frozenset("*?[")


def _worlds(data: Mapping[str, Any], where: str, base_dir: Path) -> list[tuple[str, str]]:
    """(label, built-in name or absolute path) of ``worlds``, each checked to load. An entry is a built-in
    name, ``test-set``, a world path, or a glob of world paths (relative to the sweep file; at least one
    match, in sorted order)."""
    worlds: list[tuple[str, str]] = []
    for i, w in enumerate(_str_list(data, "worlds", where)):
        for source in _expand_world(w, where, f"worlds.{i}", base_dir):
            label = source if source in BUILTIN_WORLDS else Path(source).stem
            if label in dict(worlds):
                raise _fail(where, f"worlds.{i}", f"{w!r}: a world named {label!r} is already listed")
            try:
                resolve_world(source)
            except WallfollowError as exc:
                raise _fail(where, f"worlds.{i}", exc.message) from None
            worlds.append((label, source))
    if not worlds:
        raise _fail(where, "worlds", "must name at least one world")
    return worlds


def _expand_world(entry: str, where: str, key: str, base_dir: Path) -> list[str]:
    """The worlds one ``worlds`` entry names."""
    if entry in BUILTIN_WORLDS:
        return [entry]
    if entry == TEST_SET:
        try:
            return [str(p) for p in world_paths()]
        except WallfollowError as exc:
            raise _fail(where, key, exc.message) from None
    if _GLOB_CHARS & set(entry):
        pattern = Path(entry)
        if pattern.is_absolute():  # Path.glob takes relative patterns only
            root, rest = Path(pattern.anchor), str(pattern.relative_to(pattern.anchor))
        else:
            root, rest = base_dir, entry
        matches = sorted(str(p.resolve()) for p in root.glob(rest) if p.is_file())
        if not matches:
            raise _fail(where, key, f"{entry!r} matches no file")
        return matches
    return [str((base_dir / entry).resolve())]


def _variants(
    data: Mapping[str, Any], where: str, base_dir: Path, bases: Mapping[str, Config]
) -> tuple[list[Variant], dict[tuple[str, str], Config]]:
    """Every variant (each ``[[variants]]`` table crossed with the ``[grid]``) and every (base, variant)
    config resolved."""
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
            _check_unique(v, variants, where, i)
            for label, base in bases.items():
                configs[(label, v.name)] = _resolve(base, v, len(sets), i, where, base_dir)
            variants.append(v)
    return variants, configs


def _check_unique(v: Variant, variants: Sequence[Variant], where: str, i: int) -> None:
    """A variant's name and folder must differ from every variant's before it."""
    clash = next((u for u in variants if u.name == v.name or u.slug == v.slug), None)
    if clash is not None and clash.name == v.name:
        raise _fail(where, f"variants.{i}.name", f"{v.name!r} is used twice; variant names must be unique")
    if clash is not None:
        message = f"{v.name!r} and {clash.name!r} would share the folder {v.slug!r}; rename one"
        raise _fail(where, f"variants.{i}.name", message)
    if not v.slug:
        raise _fail(where, f"variants.{i}.name", f"{v.name!r} cannot name a folder")
