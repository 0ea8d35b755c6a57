"""Configs in and out: TOML files and text, plain dicts, the built-in configs by name, and ``key=value``
overrides; everything read is validated (``config.validate``) and every error names the file and key."""

from __future__ import annotations

import dataclasses
import math
import tomllib
import types
import typing
from importlib import resources
from pathlib import Path
from typing import Any

import tomli_w

from wallfollow.config import BUILTIN_CONFIGS, Config, validate
from wallfollow.errors import WallfollowError
from wallfollow.sim.maps import is_world_file


def _convert(value: Any, tp: Any, key: str) -> Any:
    """``value`` from TOML as type ``tp``, or WallfollowError naming ``key``."""
    origin = typing.get_origin(tp)
    if dataclasses.is_dataclass(tp) and isinstance(tp, type):
        if not isinstance(value, dict):
            raise WallfollowError(f"must be a table, got {type(value).__name__}", key)
        return _from_dict(tp, value, key)
    if origin is tuple:
        args = typing.get_args(tp)
        if not isinstance(value, list | tuple):
            raise WallfollowError(f"must be a list, got {type(value).__name__}", key)
        return tuple(_convert(v, args[0], f"{key}.{i}") for i, v in enumerate(value))
    if tp is bool:
        if not isinstance(value, bool):
            raise WallfollowError(f"must be true or false, got {value!r}", key)
        return value
    if tp is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise WallfollowError(f"must be an integer, got {value!r}", key)
        return value
    if tp is float:
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise WallfollowError(f"must be a number, got {value!r}", key)
        if not math.isfinite(value):
            raise WallfollowError(f"must be finite, got {value!r}", key)
        return float(value)
    if tp is str:
        if not isinstance(value, str):
            raise WallfollowError(f"must be a string, got {value!r}", key)
        return value
    if isinstance(tp, types.UnionType):  # an optional field: None (absent from TOML) or its type
        kinds = [t for t in typing.get_args(tp) if t is not type(None)]
        return None if value is None else _convert(value, kinds[0], key)
    raise WallfollowError(f"unsupported field type {tp!r}", key)  # pragma: no cover


def _from_dict(cls: type[Any], data: dict[str, Any], prefix: str = "") -> Any:
    hints = typing.get_type_hints(cls)
    names = {f.name for f in dataclasses.fields(cls)}
    kwargs: dict[str, Any] = {}
    for k, v in data.items():
        key = f"{prefix}.{k}" if prefix else k
        if k not in names:
            raise WallfollowError(f"unknown key; known keys here: {', '.join(sorted(names))}", key)
        kwargs[k] = _convert(v, hints[k], key)
    return cls(**kwargs)


def from_dict(data: dict[str, Any]) -> Config:
    """A validated config from a plain dict of its fields (what ``to_dict`` gives); errors name the key."""
    out: Config = validate(_from_dict(Config, data))
    return out


def to_dict(cfg: Config, keep_none: bool = False) -> dict[str, Any]:
    """Plain dict of every field (tuples as lists), ready for TOML: optional fields left unset (None) are
    left out unless ``keep_none``."""

    def plain(v: Any) -> Any:
        if dataclasses.is_dataclass(v) and not isinstance(v, type):
            fields = ((f.name, getattr(v, f.name)) for f in dataclasses.fields(v))
            return {name: plain(x) for name, x in fields if keep_none or x is not None}
        if isinstance(v, tuple | list):
            return [plain(x) for x in v]
        return v

    out: dict[str, Any] = plain(cfg)
    return out


def to_toml(cfg: Config) -> str:
    """The resolved config as TOML, every default filled in."""
    return tomli_w.dumps(to_dict(cfg))


def from_toml_text(text: str, where: str, base_dir: Path | None = None) -> Config:
    """Parse and validate a config from TOML text; ``where`` names the file in errors.

    World paths in stages are taken relative to ``base_dir`` (the config file's folder) when given.
    """
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise WallfollowError(f"not valid TOML: {exc}", where) from None
    if base_dir is not None and isinstance(data.get("stages"), list):
        for st in data["stages"]:
            w = st.get("world") if isinstance(st, dict) else None
            if isinstance(w, str) and is_world_file(w) and "\x00" not in w and not Path(w).is_absolute():
                st["world"] = str((base_dir / w).resolve())  # (a NUL byte is left for validate to refuse)
    try:
        return validate(_from_dict(Config, data))
    except WallfollowError as exc:
        raise WallfollowError(exc.message, f"{where}: {exc.where}" if exc.where else where) from None


def builtin_config_path(name: str) -> Path:
    """Path of a config shipped in the package."""
    return Path(str(resources.files("wallfollow").joinpath("configs", f"{name}.toml")))


def load_config(name_or_path: str | Path) -> Config:
    """A built-in config by name (``paper``, ``robust``, ``generalist``) or a TOML file."""
    if isinstance(name_or_path, str) and name_or_path in BUILTIN_CONFIGS:
        path = builtin_config_path(name_or_path)
    else:
        path = Path(name_or_path)
        if not path.is_file():
            raise WallfollowError(
                f"no such config: neither a built-in ({', '.join(BUILTIN_CONFIGS)}) nor a file", str(path)
            )
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise WallfollowError(f"cannot read config: {exc}", str(path)) from None
    return from_toml_text(text, str(path), base_dir=path.parent)


def _parse_value(raw: str) -> Any:
    """A TOML value (number, bool, string, list); a bare word is taken as a string."""
    try:
        return tomllib.loads(f"v = {raw}")["v"]
    except tomllib.TOMLDecodeError:
        return raw


def apply_overrides(cfg: Config, overrides: list[str]) -> Config:
    """Apply ``key=value`` overrides (dotted keys; list items by index: ``stages.1.world=hospital``)."""
    data = to_dict(cfg, keep_none=True)
    for item in overrides:
        if "=" not in item:
            raise WallfollowError("an override must look like key=value", item)
        key, raw = item.split("=", 1)
        key = key.strip()
        parts = key.split(".")
        node: Any = data
        for i, part in enumerate(parts[:-1]):
            here = ".".join(parts[: i + 1])
            if isinstance(node, list):
                if not part.isdigit() or int(part) >= len(node):
                    raise WallfollowError(f"no list item {part!r} (there are {len(node)})", here)
                node = node[int(part)]
            elif isinstance(node, dict) and part in node:
                node = node[part]
            else:
                raise WallfollowError("unknown key", here)
        last = parts[-1]
        if isinstance(node, list):
            raise WallfollowError("set a field of a list item, e.g. stages.0.episodes=10", key)
        if not isinstance(node, dict) or last not in node:
            raise WallfollowError("unknown key", key)
        node[last] = _parse_value(raw.strip())
    for st in data["stages"]:  # a relative world path is relative to where the user typed it
        w = st.get("world") if isinstance(st, dict) else None
        if isinstance(w, str) and is_world_file(w) and Path(w).is_file() and not Path(w).is_absolute():
            st["world"] = str(Path(w).resolve())
    return validate(_from_dict(Config, data))
