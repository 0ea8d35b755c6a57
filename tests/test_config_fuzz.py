"""Fuzzing the config loader: whatever text, TOML or bytes it is given, it returns a validated Config or
raises WallfollowError, never anything else (about 6,000 generated inputs in all)."""

from __future__ import annotations

import atexit
import shutil
import tempfile
from pathlib import Path
from typing import Any

import tomli_w
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from wallfollow.config import Config
from wallfollow.config_io import builtin_config_path, from_toml_text, load_config, to_dict
from wallfollow.errors import WallfollowError

PAPER = builtin_config_path("paper").read_text(encoding="utf-8")
PAPER_BYTES = PAPER.encode("utf-8")
FUZZ = settings(deadline=None, database=None, suppress_health_check=[HealthCheck.too_slow])
_DIR = Path(tempfile.mkdtemp(prefix="wallfollow-config-fuzz-"))
atexit.register(shutil.rmtree, _DIR, True)


def _loads_or_project_error(text: str) -> None:
    try:
        cfg = from_toml_text(text, "fuzz.toml", base_dir=_DIR)
    except WallfollowError as exc:
        assert str(exc).startswith("fuzz.toml")  # the error names the file
        assert "\n" not in exc.message or exc.message.strip()
        return
    assert isinstance(cfg, Config)


def _file_loads_or_project_error(data: bytes) -> None:
    path = _DIR / "fuzz.toml"
    path.write_bytes(data)
    try:
        cfg = load_config(path)
    except WallfollowError as exc:
        assert str(path) in str(exc)
        return
    assert isinstance(cfg, Config)


def _keys(d: dict[str, Any], prefix: str = "") -> list[str]:
    out = []
    for k, v in d.items():
        out.append(prefix + k)
        if isinstance(v, dict):
            out.extend(_keys(v, f"{prefix}{k}."))
    return out


KNOWN = _keys(to_dict(Config())) + [f"stages.{i}.{f}" for i in (0, 1) for f in to_dict(Config())["stages"][0]]
SCALARS = (
    st.none().map(lambda _: "x")
    | st.booleans()
    | st.integers(min_value=-(2**70), max_value=2**70)
    | st.floats(allow_nan=True, allow_infinity=True)
    | st.text(max_size=12)
    | st.sampled_from(["small_room", "office", "hospital", "../nowhere.world", "\x00", "", "/"])
)
WORLDS = st.sampled_from(
    ["small_room", "hospital", "../nowhere.world", "\x00", "a\x00b", "", "/", "."]
) | st.text(max_size=10)
VALUES = st.recursive(
    SCALARS,
    lambda inner: st.lists(inner, max_size=4) | st.dictionaries(st.text(max_size=8), inner, max_size=4),
    max_leaves=8,
)


@st.composite
def mutated_configs(draw: st.DrawFn) -> dict[str, Any]:
    """The paper config with some keys set to random values (known keys, unknown keys, wrong types)."""
    data = to_dict(Config())
    if draw(st.booleans()):  # world names reach the file system: the likeliest place for a stray error
        data["stages"][draw(st.integers(0, 1))]["world"] = draw(WORLDS)
    for _ in range(draw(st.integers(0, 4))):
        key = draw(st.sampled_from([*KNOWN, "stages", "stages.0", "nope", "agent.nope"]))
        node: Any = data
        parts = key.split(".")
        for part in parts[:-1]:  # walk down; an earlier mutation may have replaced the path
            if isinstance(node, list):
                node = node[int(part)] if int(part) < len(node) else None
            elif isinstance(node, dict):
                node = node.setdefault(part, {})
            else:
                break
        if isinstance(node, dict):
            node[parts[-1]] = draw(VALUES)
        elif isinstance(node, list) and parts[-1].isdigit() and int(parts[-1]) < len(node):
            node[int(parts[-1])] = draw(VALUES)
    return data


@settings(FUZZ, max_examples=1500)
@given(st.text(max_size=300))
def test_random_text(text: str) -> None:
    _loads_or_project_error(text)


@settings(FUZZ, max_examples=800)
@given(st.integers(0, len(PAPER)))
def test_truncated_paper_toml(cut: int) -> None:
    _loads_or_project_error(PAPER[:cut])


@settings(FUZZ, max_examples=800)
@given(st.lists(st.tuples(st.integers(0, len(PAPER)), st.text(max_size=6)), min_size=1, max_size=4))
def test_spliced_paper_toml(edits: list[tuple[int, str]]) -> None:
    """Random text inserted at random places of the paper config."""
    text = PAPER
    for at, piece in edits:
        text = text[:at] + piece + text[at:]
    _loads_or_project_error(text)


@settings(FUZZ, max_examples=1500)
@given(mutated_configs())
def test_mutated_values(data: dict[str, Any]) -> None:
    """Well-formed TOML with wrong types, out-of-range numbers, unknown keys and odd world names."""
    try:
        text = tomli_w.dumps(data)
    except (TypeError, ValueError):  # not representable in TOML (e.g. a list of mixed tables)
        return
    _loads_or_project_error(text)


@settings(FUZZ, max_examples=700)
@given(st.binary(max_size=300))
def test_random_bytes_file(data: bytes) -> None:
    _file_loads_or_project_error(data)


@settings(FUZZ, max_examples=700)
@given(st.integers(0, len(PAPER_BYTES)), st.binary(max_size=4))
def test_truncated_or_corrupted_file(cut: int, junk: bytes) -> None:
    """The paper config cut at any byte, with a few random bytes (often invalid UTF-8) appended."""
    _file_loads_or_project_error(PAPER_BYTES[:cut] + junk)


def test_valid_paper_config_still_loads() -> None:
    """The harness above could pass vacuously; the unmodified file must load."""
    _file_loads_or_project_error(PAPER_BYTES)
    assert load_config(builtin_config_path("paper")) == Config()
