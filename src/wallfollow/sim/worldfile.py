"""Stage worldfile reader: the floorplans, Pioneer robots and their lasers a Stage 2/3/4 world describes.

Parsing follows Stage's own worldfile grammar (textual ``include``, ``define`` type chains, model bodies with
properties and nested models); interpretation keeps only what wallfollow simulates and says, once per kind,
what it skipped. Every failure is a :class:`WallfollowError` naming the file and line.
"""

from __future__ import annotations

import functools
import math
import os
import re
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal

from wallfollow.errors import WallfollowError

Pose2 = tuple[float, float, float]  # x [m], y [m], yaw [deg], counter-clockwise
Value = float | str

DEFAULT_RESOLUTION_M = 0.02  # Stage's default raytrace grid cell

# Limits that turn pathological input (include bombs, deep nesting, exponential define trees) into errors.
_MAX_INCLUDE_DEPTH = 32
_MAX_FILES_READ = 1000
_MAX_TOKENS = 2_000_000
_MAX_NESTING = 64
_MAX_TYPE_CHAIN = 200
_MAX_MODELS = 100_000
_MAX_LASER_SAMPLES = 100_000
_MAX_COORDINATE_M = 1e12  # keeps composed poses finite

# Stage's built-in model types (Stage 2-4); a `define` chain ends in one of these or in an unknown name.
BUILTIN_TYPES = frozenset(
    {
        "model",
        "position",
        "ranger",
        "sensor",
        "laser",
        "blobfinder",
        "fiducial",
        "gripper",
        "camera",
        "actuator",
        "bumper",
        "blinkenlight",
        "lightindicator",
        "block",
        "window",
        "floorplan",
        "map",
        "sonar",
        "ptz",
        "speech",
        "gps",
    }
)
_SILENT_TYPES = frozenset({"window", "block", "gui"})  # GUI and geometry: never models we would simulate
_FLOORPLAN_TYPES = ("floorplan", "map")
_ROBOT_TYPES = ("pioneer2dx", "pioneer3dx")

_LENGTH_UNITS = {"m": 1.0, "cm": 0.01, "mm": 0.001}
_ANGLE_UNITS = {"degrees": 1.0, "radians": 180.0 / math.pi}

# Stage defaults for a laser written the Stage 2/3 way (`laser( range_max 8 fov 180 samples 180 )`).
_STAGE3_LASER_RANGE_MIN_M = 0.0
_STAGE3_LASER_RANGE_MAX_M = 8.0
_STAGE3_LASER_FOV_DEG = 180.0
_STAGE3_LASER_SAMPLES = 180
# Stage 4 ranger sensor defaults (ModelRanger::Sensor).
_SENSOR_RANGE_MIN_M = 0.0
_SENSOR_RANGE_MAX_M = 5.0
_SENSOR_FOV_DEG = math.degrees(0.1)
_SENSOR_SAMPLES = 1

# Robot properties that change physics wallfollow does not reproduce: warn once per name when present.
_ROBOT_PHYSICS_PROPS = ("velocity_bounds", "acceleration_bounds", "odom_error", "velocity")
# World properties that change the simulation and are not carried into WorldSpec.
_WORLD_PHYSICS_PROPS = ("interval_sim",)


@dataclass(frozen=True)
class FloorplanSpec:
    """A floorplan/map model: a bitmap scaled to `size_m` and centred on `pose`, as Stage places it."""

    bitmap: Path  # absolute path, resolved relative to the world file that names it
    size_m: tuple[float, float]  # x, y extent of the bitmap's obstacle bounding box [m]
    pose: Pose2  # centre of the map in the world
    boundary: bool  # `boundary 1`: walls around the box
    obstacle_return: bool  # Stage 4's map.inc sets 0 (robots then pass through walls)
    where: str  # "path:line" of the model's opening, for error messages


@dataclass(frozen=True)
class LaserModelSpec:
    """A range finder found on a robot: sicklaser / laser / ranger with a sensor."""

    model: str  # the type name the user wrote (e.g. "sicklaser", "hokuyolaser")
    pose: Pose2  # mount pose relative to the robot's origin
    range_min_m: float
    range_max_m: float
    fov_deg: float
    samples: int


@dataclass(frozen=True)
class RobotSpec:
    """A Pioneer robot placed in the world, with the lasers mounted on it."""

    name: str  # the `name` property, or "" when absent
    model: str  # the recognised base: "pioneer2dx" or "pioneer3dx"
    type_name: str  # the type the user wrote (e.g. "trickedoutpioneer")
    pose: Pose2
    lasers: tuple[LaserModelSpec, ...]


@dataclass(frozen=True)
class WorldSpec:
    """Everything wallfollow takes from a world file, in metres and degrees."""

    path: Path
    resolution_m: float  # top-level `resolution`, Stage's default 0.02
    floorplans: tuple[FloorplanSpec, ...]
    robots: tuple[RobotSpec, ...]
    warnings: tuple[str, ...]  # one per kind of thing skipped


# ---------------------------------------------------------------------------------------------------------
# Tokens


TokenKind = Literal["word", "number", "string", "(", ")", "[", "]"]


@dataclass(frozen=True, slots=True)
class Token:
    """One lexical token and where it was written."""

    kind: TokenKind
    text: str  # the word, the string's contents, the number as written, or the bracket
    value: float  # the number's value (0.0 for other kinds)
    path: str
    line: int

    @property
    def where(self) -> str:
        """``path:line`` for error messages."""
        return f"{self.path}:{self.line}"


_TOKEN_RE = re.compile(
    r"""
    (?P<nl>\n)
    |(?P<ws>[ \t\r\f\v]+)
    |(?P<comment>\#[^\n]*)
    |(?P<string>"[^"\n]*")
    |(?P<badstring>"[^"\n]*)
    |(?P<word>[A-Za-z_][A-Za-z0-9_.+\-]*(?:\[[0-9]+\])?)
    |(?P<number>[+\-.0-9][+\-.0-9eE]*[A-Za-z0-9_]*)
    |(?P<punct>[()\[\]])
    |(?P<other>.)
    """,
    re.VERBOSE | re.DOTALL,
)
_PUNCT: dict[str, TokenKind] = {"(": "(", ")": ")", "[": "[", "]": "]"}
_NUMBER_RE = re.compile(r"[+-]?(?:[0-9]+\.?[0-9]*|\.[0-9]+)(?:[eE][+-]?[0-9]+)?")


def tokenize(text: str, path: str) -> list[Token]:
    """Split worldfile text into tokens with line numbers; `include` is left as an ordinary word.

    Raises:
        WallfollowError: on an unterminated string, a malformed number or a character Stage rejects.
    """
    tokens: list[Token] = []
    line = 1
    for match in _TOKEN_RE.finditer(text):
        group = match.lastgroup
        chunk = match.group()
        if group == "nl":
            line += 1
        elif group == "ws" or group == "comment":
            pass
        elif group == "word":
            tokens.append(Token("word", chunk, 0.0, path, line))
        elif group == "string":
            tokens.append(Token("string", chunk[1:-1], 0.0, path, line))
        elif group == "number":
            if not _NUMBER_RE.fullmatch(chunk):
                raise WallfollowError(f"malformed number {chunk!r}", where=f"{path}:{line}")
            number = float(chunk)
            if not math.isfinite(number):
                raise WallfollowError(f"number {chunk!r} is out of range", where=f"{path}:{line}")
            tokens.append(Token("number", chunk, number, path, line))
        elif group == "punct":
            tokens.append(Token(_PUNCT[chunk], chunk, 0.0, path, line))
        elif group == "badstring":
            raise WallfollowError(
                'unterminated string: add the closing " on the same line', where=f"{path}:{line}"
            )
        else:
            raise WallfollowError(f"unexpected character {chunk!r}", where=f"{path}:{line}")
    return tokens


@functools.lru_cache(maxsize=64)
def _tokenize_cached(text: str, path: str) -> tuple[Token, ...]:
    """Tokens of one file's exact text: the stock .inc files are re-read by every world, so cache them."""
    return tuple(tokenize(text, path))


def _decode(data: bytes) -> str:
    """Worldfiles are ASCII; undecodable bytes become U+FFFD, harmless in comments and an error elsewhere."""
    text = data.decode("utf-8", errors="replace")
    return text[1:] if text.startswith("\ufeff") else text


def _read_text(path: Path, where: str) -> str:
    """Read one world or include file, turning every OS failure into a WallfollowError at `where`."""
    try:
        data = path.read_bytes()
    except FileNotFoundError:
        raise WallfollowError(f"file not found: {path}", where=where) from None
    except IsADirectoryError:
        raise WallfollowError(f"{path} is a directory, not a world file", where=where) from None
    except (OSError, ValueError) as exc:
        raise WallfollowError(f"cannot read {path}: {exc}", where=where) from None
    return _decode(data)


def _real_path(path: Path) -> str:
    """A canonical key for include-cycle detection (falls back to the absolute path if resolving fails)."""
    try:
        return os.path.realpath(path)
    except (OSError, ValueError, RuntimeError):
        return os.path.abspath(path)


class _IncludeExpander:
    """Expands `include "file"` textually, as Stage does, detecting cycles and include bombs."""

    def __init__(self) -> None:
        self.files_read = 0
        self.tokens: list[Token] = []

    def expand(self, path: Path, stack: tuple[str, ...], opened_at: str | None) -> None:
        """Append the tokens of `path` (and of everything it includes) to `self.tokens`."""
        self.files_read += 1
        if self.files_read > _MAX_FILES_READ:
            raise WallfollowError(f"more than {_MAX_FILES_READ} files included", where=opened_at)
        text = _read_text(path, opened_at if opened_at is not None else str(path))
        file_tokens = _tokenize_cached(text, str(path))
        key = _real_path(path)
        stack = (*stack, key)
        i = 0
        while i < len(file_tokens):
            tok = file_tokens[i]
            if tok.kind == "word" and tok.text == "include":
                if i + 1 >= len(file_tokens) or file_tokens[i + 1].kind != "string":
                    raise WallfollowError('include needs a quoted file name: include "file.inc"', tok.where)
                name = file_tokens[i + 1].text
                target = path.parent / name
                if _real_path(target) in stack:
                    raise WallfollowError(f"include cycle: {name!r} is already being included", tok.where)
                if len(stack) >= _MAX_INCLUDE_DEPTH:
                    raise WallfollowError(f"includes nested more than {_MAX_INCLUDE_DEPTH} deep", tok.where)
                if not _is_file(target):
                    raise WallfollowError(
                        f"included file {name!r} not found (looked for {target})", tok.where
                    )
                self.expand(target, stack, tok.where)
                i += 2
                continue
            self.tokens.append(tok)
            if len(self.tokens) > _MAX_TOKENS:
                raise WallfollowError(f"world has more than {_MAX_TOKENS} tokens", tok.where)
            i += 1


def _is_file(path: Path) -> bool:
    """Existence check that never raises (embedded NULs and over-long names count as missing)."""
    try:
        return path.is_file()
    except (OSError, ValueError):
        return False


# ---------------------------------------------------------------------------------------------------------
# Syntax tree


@dataclass(frozen=True)
class Property:
    """`name value` or `name [ v1 v2 ... ]` as written."""

    name: str
    values: tuple[Value, ...]
    is_tuple: bool
    path: str  # the file it is written in (bitmaps are found relative to it)
    line: int

    @property
    def where(self) -> str:
        """``path:line`` for error messages."""
        return f"{self.path}:{self.line}"


@dataclass(frozen=True)
class TypeDef:
    """`define name parent ( body )`, with its ancestors' properties and children already folded in."""

    name: str
    chain: tuple[str, ...]  # name, parent, ..., root (a built-in or an unknown name)
    properties: Mapping[str, Property]  # inherited and own; own override
    children: tuple[ModelNode, ...]  # inherited first, then own
    where: str


@dataclass(frozen=True)
class ModelNode:
    """A model instance as written: `type ( body )`, its type resolved against earlier defines."""

    type_name: str
    typedef: TypeDef | None  # None: a built-in or unknown type
    properties: Mapping[str, Property]
    children: tuple[ModelNode, ...]
    where: str


@dataclass(frozen=True)
class ParsedWorld:
    """The syntax of a whole world: top-level properties and model instances, includes expanded."""

    properties: Mapping[str, Property]
    models: tuple[ModelNode, ...]


@dataclass
class _Body:
    properties: dict[str, Property] = field(default_factory=dict)
    children: list[ModelNode] = field(default_factory=list)


class _Parser:
    """Recursive-descent parser over Stage's grammar; `define` only at top level, as in Stage."""

    def __init__(self, tokens: list[Token], end_where: str) -> None:
        self.tokens = tokens
        self.pos = 0
        self.end_where = end_where
        self.types: dict[str, TypeDef] = {}

    def peek(self, offset: int = 0) -> Token | None:
        i = self.pos + offset
        return self.tokens[i] if i < len(self.tokens) else None

    def parse(self) -> ParsedWorld:
        top = _Body()
        while (tok := self.peek()) is not None:
            if tok.kind != "word":
                raise WallfollowError(
                    f"unexpected {_describe(tok)}: expected a property, a model or a define", tok.where
                )
            if tok.text == "define":
                self.parse_define()
            else:
                self.parse_item(top, depth=0)
        return ParsedWorld(properties=top.properties, models=tuple(top.children))

    def parse_define(self) -> None:
        start = self.tokens[self.pos]
        name, parent, paren = self.peek(1), self.peek(2), self.peek(3)
        if name is None or parent is None or name.kind != "word" or parent.kind != "word":
            raise WallfollowError(
                "define needs a new type name and a parent type, e.g. define mybot pioneer2dx ( ... )",
                start.where,
            )
        if paren is None or paren.kind != "(":
            raise WallfollowError(
                f"define {name.text} {parent.text} must be followed by ( body )", start.where
            )
        if name.text in ("define", "include"):
            raise WallfollowError(f"{name.text!r} cannot be a type name", start.where)
        self.pos += 4
        body = self.parse_body(paren, depth=1)
        base = self.types.get(parent.text)
        if base is None:
            chain: tuple[str, ...] = (name.text, parent.text)
            properties: dict[str, Property] = {}
            children: tuple[ModelNode, ...] = ()
        else:
            chain = (name.text, *base.chain)
            properties = dict(base.properties)
            children = base.children
        if len(chain) > _MAX_TYPE_CHAIN:
            raise WallfollowError(f"type chain longer than {_MAX_TYPE_CHAIN} defines", start.where)
        properties.update(body.properties)
        self.types[name.text] = TypeDef(
            name=name.text,
            chain=chain,
            properties=properties,
            children=children + tuple(body.children),
            where=start.where,
        )

    def parse_item(self, body: _Body, depth: int) -> None:
        """A property or a nested model instance, at the current word token."""
        word = self.tokens[self.pos]
        nxt = self.peek(1)
        if nxt is not None and nxt.kind == "(":
            self.pos += 2
            if depth + 1 > _MAX_NESTING:
                raise WallfollowError(f"models nested more than {_MAX_NESTING} deep", word.where)
            inner = self.parse_body(nxt, depth + 1)
            body.children.append(
                ModelNode(
                    type_name=word.text,
                    typedef=self.types.get(word.text),
                    properties=inner.properties,
                    children=tuple(inner.children),
                    where=word.where,
                )
            )
            return
        self.pos += 1
        body.properties[word.text] = self.parse_value(word)

    def parse_value(self, name: Token) -> Property:
        tok = self.peek()
        if tok is None or tok.kind not in ("number", "string", "["):
            found = "the end of the file" if tok is None else _describe(tok)
            raise WallfollowError(
                f"property {name.text!r} needs a value (a number, a quoted string or [ ... ]), found {found}",
                name.where,
            )
        self.pos += 1
        if tok.kind != "[":
            value: Value = tok.value if tok.kind == "number" else tok.text
            return Property(name.text, (value,), False, name.path, name.line)
        values: list[Value] = []
        while True:
            item = self.peek()
            if item is None:
                raise WallfollowError(f"'[' of property {name.text!r} is never closed: add ']'", tok.where)
            self.pos += 1
            if item.kind == "]":
                return Property(name.text, tuple(values), True, name.path, name.line)
            if item.kind == "number":
                values.append(item.value)
            elif item.kind == "string":
                values.append(item.text)
            else:
                raise WallfollowError(
                    f"unexpected {_describe(item)} inside [ ] of property {name.text!r}: "
                    "only numbers and quoted strings are allowed (is a ']' missing?)",
                    item.where,
                )

    def parse_body(self, opener: Token, depth: int) -> _Body:
        """Properties and models up to the `)` matching `opener`."""
        body = _Body()
        while True:
            tok = self.peek()
            if tok is None:
                raise WallfollowError("'(' is never closed: add the matching ')'", opener.where)
            if tok.kind == ")":
                self.pos += 1
                return body
            if tok.kind != "word":
                raise WallfollowError(
                    f"unexpected {_describe(tok)} in a model body: expected a property or a model", tok.where
                )
            if tok.text == "define":
                raise WallfollowError(
                    "define is only allowed at the top level, not inside a model", tok.where
                )
            self.parse_item(body, depth)


def _describe(tok: Token) -> str:
    if tok.kind == "word":
        return f"word {tok.text!r}"
    if tok.kind == "number":
        return f"number {tok.text}"
    if tok.kind == "string":
        return f'string "{tok.text}"'
    return f"'{tok.kind}'"


def parse_worldfile(path: str | Path) -> ParsedWorld:
    """Read a world file and its includes into a syntax tree (no interpretation).

    Raises:
        WallfollowError: for any unreadable file, syntax error or include problem, naming file and line.
    """
    path = Path(path)
    expander = _IncludeExpander()
    expander.expand(path, (), None)
    return _Parser(expander.tokens, str(path)).parse()


# ---------------------------------------------------------------------------------------------------------
# Instantiation: type chains applied


@dataclass(frozen=True)
class Entity:
    """A model with its type's inherited properties and children applied, as Stage instantiates it."""

    type_name: str
    chain: tuple[str, ...]  # type_name first, root type last
    properties: Mapping[str, Property]
    children: tuple[Entity, ...]
    where: str

    def has_type(self, *names: str) -> bool:
        """Whether any type in the chain is one of `names`."""
        return any(t in names for t in self.chain)

    @property
    def root(self) -> str:
        """The built-in (or unknown) type at the end of the chain."""
        return self.chain[-1]


class _Instantiator:
    def __init__(self) -> None:
        self.count = 0

    def make(self, node: ModelNode, depth: int) -> Entity:
        self.count += 1
        if self.count > _MAX_MODELS:
            raise WallfollowError(f"world expands to more than {_MAX_MODELS} models", node.where)
        if depth > _MAX_NESTING:
            raise WallfollowError(f"models nested more than {_MAX_NESTING} deep", node.where)
        if node.typedef is None:
            chain: tuple[str, ...] = (node.type_name,)
            properties: dict[str, Property] = dict(node.properties)
            child_nodes = node.children
        else:
            chain = node.typedef.chain
            properties = {**node.typedef.properties, **node.properties}
            child_nodes = node.typedef.children + node.children
        children = tuple(self.make(c, depth + 1) for c in child_nodes if c.type_name != "block")
        return Entity(node.type_name, chain, properties, children, node.where)


def instantiate(world: ParsedWorld) -> tuple[Entity, ...]:
    """Apply `define` inheritance to every top-level model (blocks, being geometry only, are dropped)."""
    maker = _Instantiator()
    return tuple(maker.make(m, 1) for m in world.models if m.type_name != "block")


# ---------------------------------------------------------------------------------------------------------
# Interpretation


@dataclass(frozen=True)
class _Units:
    length_m: float  # metres per written length unit
    angle_deg: float  # degrees per written angle unit


class _Warnings:
    """Collects warnings, one per kind, in first-seen order; ignored model types carry their count."""

    def __init__(self, label: str) -> None:
        self.label = label
        self.order: dict[tuple[bool, str], None] = {}  # (is_type, type name or message)
        self.type_counts: dict[str, int] = {}
        self.unknown_types: set[str] = set()
        self.robot_types: set[str] = set()

    def ignore_type(self, entity: Entity) -> None:
        self.order.setdefault((True, entity.type_name), None)
        self.type_counts[entity.type_name] = self.type_counts.get(entity.type_name, 0) + 1
        if entity.root not in BUILTIN_TYPES:
            self.unknown_types.add(entity.type_name)
        elif entity.root == "position":
            self.robot_types.add(entity.type_name)

    def add(self, message: str) -> None:
        self.order.setdefault((False, message), None)

    def result(self) -> tuple[str, ...]:
        out: list[str] = []
        for is_type, text in self.order:
            if not is_type:
                out.append(f"{self.label}: {text}")
                continue
            count = self.type_counts[text]
            plural = "instance" if count == 1 else "instances"
            note = ""
            if text in self.unknown_types:
                note = "; not defined before use and not a Stage built-in"
            elif text in self.robot_types:
                note = "; only pioneer2dx/pioneer3dx-based robots are simulated"
            out.append(f"{self.label}: ignored model type {text!r} ({count} {plural}{note})")
        return tuple(out)


def _numbers(prop: Property, counts: tuple[int, ...], what: str) -> tuple[float, ...]:
    """The property's values as numbers, checking how many there are."""
    if len(prop.values) not in counts or not all(isinstance(v, float) for v in prop.values):
        expected = " or ".join(str(c) for c in counts)
        raise WallfollowError(
            f"{prop.name} must be {expected} number(s) ({what}), got {_show(prop)}", where=prop.where
        )
    return tuple(float(v) for v in prop.values)


def _number(prop: Property) -> float:
    return _numbers(prop, (1,), "a single value")[0]


def _int(prop: Property) -> int:
    value = _number(prop)
    if value != int(value):
        raise WallfollowError(f"{prop.name} must be a whole number, got {_show(prop)}", where=prop.where)
    return int(value)


def _string(prop: Property) -> str:
    if len(prop.values) != 1 or not isinstance(prop.values[0], str):
        raise WallfollowError(f"{prop.name} must be a quoted string, got {_show(prop)}", where=prop.where)
    return prop.values[0]


def _show(prop: Property) -> str:
    parts = [f'"{v}"' if isinstance(v, str) else f"{v:g}" for v in prop.values]
    return f"[ {' '.join(parts)} ]" if prop.is_tuple else " ".join(parts) or "nothing"


def _pose(entity: Entity, units: _Units) -> Pose2:
    """`pose` as (x m, y m, yaw deg): Stage 3/4 `[x y z a]` or Stage 2 `[x y a]`; default the origin."""
    prop = entity.properties.get("pose")
    if prop is None:
        return (0.0, 0.0, 0.0)
    values = _numbers(prop, (3, 4), "[x y a] or [x y z a]")
    x_m, y_m, yaw_deg = values[0] * units.length_m, values[1] * units.length_m, values[-1] * units.angle_deg
    if not (abs(x_m) <= _MAX_COORDINATE_M and abs(y_m) <= _MAX_COORDINATE_M and math.isfinite(yaw_deg)):
        raise WallfollowError(f"pose is out of range, got {_show(prop)}", where=prop.where)
    return (x_m, y_m, _yaw(yaw_deg))


def _yaw(deg: float) -> float:
    """Normalise to [-180, 180], exact for angles already in range."""
    return math.remainder(deg, 360.0) if abs(deg) > 180.0 else deg


def _compose(parent: Pose2, child: Pose2) -> Pose2:
    """Planar pose composition: the child offset rotated by the parent's yaw, then added."""
    yaw = math.radians(parent[2])
    c, s = math.cos(yaw), math.sin(yaw)
    x = parent[0] + c * child[0] - s * child[1]
    y = parent[1] + s * child[0] + c * child[1]
    return (x, y, _yaw(parent[2] + child[2]))


def _flag(entity: Entity, name: str, default: bool) -> bool:
    prop = entity.properties.get(name)
    return default if prop is None else _number(prop) != 0.0


def _name(entity: Entity) -> str:
    prop = entity.properties.get("name")
    return "" if prop is None else _string(prop)


def _check_positive(value: float, prop: Property, what: str) -> float:
    if not value > 0.0:
        raise WallfollowError(f"{what} must be positive, got {_show(prop)}", where=prop.where)
    return value


class _Interpreter:
    """Turns instantiated models into specs, warning once per kind of thing skipped."""

    def __init__(self, world_path: Path, units: _Units) -> None:
        self.units = units
        self.warnings = _Warnings(world_path.name)

    def floorplan(self, entity: Entity) -> FloorplanSpec | None:
        label = _name(entity) or entity.type_name
        bitmap_prop = entity.properties.get("bitmap")
        if bitmap_prop is None:
            self.warnings.add(f"floorplan {label!r} at {entity.where} has no bitmap; skipped")
            return None
        bitmap = _string(bitmap_prop)
        base = Path(bitmap_prop.path).parent
        try:
            bitmap_path = Path(os.path.abspath(base / bitmap))
            exists = bitmap_path.is_file()
        except (OSError, ValueError):
            exists = False
            bitmap_path = base
        if not exists:
            raise WallfollowError(
                f"floorplan bitmap {bitmap!r} not found (looked for {bitmap_path})", where=bitmap_prop.where
            )
        size_prop = entity.properties.get("size")
        if size_prop is None:
            raise WallfollowError(
                f"floorplan {label!r} has a bitmap but no size: add size [x y z] in metres",
                where=entity.where,
            )
        size = _numbers(size_prop, (2, 3), "[x y] or [x y z]")
        size_m = (
            _check_positive(size[0] * self.units.length_m, size_prop, "floorplan size"),
            _check_positive(size[1] * self.units.length_m, size_prop, "floorplan size"),
        )
        obstacle_return = _flag(entity, "obstacle_return", True)
        if not obstacle_return:
            self.warnings.add(
                f"floorplan {label!r} sets obstacle_return 0 (Stage 4's map.inc default); wallfollow treats "
                "it as solid unless you opt in to Stage 4's behaviour"
            )
        return FloorplanSpec(
            bitmap=bitmap_path,
            size_m=size_m,
            pose=_pose(entity, self.units),
            boundary=_flag(entity, "boundary", False),
            obstacle_return=obstacle_return,
            where=entity.where,
        )

    def robot(self, entity: Entity) -> RobotSpec:
        model = next(t for t in entity.chain if t in _ROBOT_TYPES)
        for prop_name in _ROBOT_PHYSICS_PROPS:
            if prop_name in entity.properties:
                self.warnings.add(
                    f"ignored robot property {prop_name!r} (wallfollow uses its own kinematics)"
                )
        drive = entity.properties.get("drive")
        if drive is not None and _string(drive) != "diff":
            self.warnings.add(
                f"ignored drive {_string(drive)!r}: wallfollow simulates differential drive only"
            )
        localization = entity.properties.get("localization")
        if localization is not None and _string(localization) == "odom":
            self.warnings.add("ignored localization 'odom': wallfollow reports exact (gps) poses")
        lasers: list[LaserModelSpec] = []
        for child in entity.children:
            self.collect_lasers(child, (0.0, 0.0, 0.0), lasers)
        return RobotSpec(
            name=_name(entity),
            model=model,
            type_name=entity.type_name,
            pose=_pose(entity, self.units),
            lasers=tuple(lasers),
        )

    def collect_lasers(self, entity: Entity, parent_pose: Pose2, out: list[LaserModelSpec]) -> None:
        """Find lasers among a robot's parts; sonars and body parts are skipped silently, others warned."""
        pose = _compose(parent_pose, _pose(entity, self.units))
        sensors = [c for c in entity.children if c.root == "sensor"]
        named_laser = any(t == "laser" or t.endswith("laser") for t in entity.chain)
        if entity.root == "ranger" or sensors:
            for sensor in sensors:
                laser = self.sensor_laser(entity.type_name, pose, sensor)
                if laser is not None:
                    out.append(laser)
            if sensors or not named_laser:
                return  # sonar arrays, and Stage 4 rangers without sensors, have no laser
        if named_laser:
            out.append(self.stage3_laser(entity, pose))
            return
        if entity.root == "model":  # body parts and platforms: a laser may sit on one
            for child in entity.children:
                self.collect_lasers(child, pose, out)
            return
        self.warnings.ignore_type(entity)

    def sensor_laser(self, model: str, ranger_pose: Pose2, sensor: Entity) -> LaserModelSpec | None:
        """A Stage 4 ranger sensor with more than one sample is a laser; one sample is a sonar or IR."""
        props = sensor.properties
        samples = _int(props["samples"]) if "samples" in props else _SENSOR_SAMPLES
        if samples <= 1:
            return None
        range_min_m, range_max_m, fov_deg = _SENSOR_RANGE_MIN_M, _SENSOR_RANGE_MAX_M, _SENSOR_FOV_DEG
        if "view" in props:
            view = _numbers(props["view"], (3,), "[range_min range_max fov]")
            range_min_m, range_max_m = view[0] * self.units.length_m, view[1] * self.units.length_m
            fov_deg = view[2] * self.units.angle_deg
        if "range" in props:
            lo_hi = _numbers(props["range"], (2,), "[min max]")
            range_min_m, range_max_m = lo_hi[0] * self.units.length_m, lo_hi[1] * self.units.length_m
        range_min_m, range_max_m = self.stage3_ranges(sensor, range_min_m, range_max_m)
        if "fov" in props:
            fov_deg = _number(props["fov"]) * self.units.angle_deg
        if "noise" in props:
            self.warnings.add("ignored laser property 'noise' (set noise in wallfollow's laser config)")
        pose = _compose(ranger_pose, _pose(sensor, self.units))
        return self.checked_laser(model, pose, range_min_m, range_max_m, fov_deg, samples, sensor)

    def stage3_ranges(self, entity: Entity, range_min_m: float, range_max_m: float) -> tuple[float, float]:
        props = entity.properties
        if "range_min" in props:
            range_min_m = _number(props["range_min"]) * self.units.length_m
        if "range_max" in props:
            range_max_m = _number(props["range_max"]) * self.units.length_m
        return range_min_m, range_max_m

    def stage3_laser(self, entity: Entity, pose: Pose2) -> LaserModelSpec:
        """A laser written the Stage 2/3 way, with `range_min`, `range_max`, `fov`, `samples` on the model."""
        props = entity.properties
        range_min_m, range_max_m = _STAGE3_LASER_RANGE_MIN_M, _STAGE3_LASER_RANGE_MAX_M
        if "range" in props:
            lo_hi = _numbers(props["range"], (2,), "[min max]")
            range_min_m, range_max_m = lo_hi[0] * self.units.length_m, lo_hi[1] * self.units.length_m
        range_min_m, range_max_m = self.stage3_ranges(entity, range_min_m, range_max_m)
        fov_deg = _number(props["fov"]) * self.units.angle_deg if "fov" in props else _STAGE3_LASER_FOV_DEG
        samples = _int(props["samples"]) if "samples" in props else _STAGE3_LASER_SAMPLES
        return self.checked_laser(entity.type_name, pose, range_min_m, range_max_m, fov_deg, samples, entity)

    def checked_laser(
        self,
        model: str,
        pose: Pose2,
        range_min_m: float,
        range_max_m: float,
        fov_deg: float,
        samples: int,
        source: Entity,
    ) -> LaserModelSpec:
        """Reject lasers no simulator could run, pointing at the model that declares them."""
        if not 0.0 <= range_min_m < range_max_m:
            raise WallfollowError(
                f"laser range must satisfy 0 <= min < max, got min {range_min_m:g} m, max {range_max_m:g} m",
                where=source.where,
            )
        if not 0.0 < fov_deg <= 360.0:
            raise WallfollowError(
                f"laser fov must be in (0, 360] degrees, got {fov_deg:g}", where=source.where
            )
        if not 1 <= samples <= _MAX_LASER_SAMPLES:
            raise WallfollowError(
                f"laser samples must be in [1, {_MAX_LASER_SAMPLES}], got {samples}", where=source.where
            )
        return LaserModelSpec(model, pose, range_min_m, range_max_m, fov_deg, samples)


def _units(properties: Mapping[str, Property]) -> _Units:
    length, angle = 1.0, 1.0
    if "unit_length" in properties:
        prop = properties["unit_length"]
        name = _string(prop)
        if name not in _LENGTH_UNITS:
            raise WallfollowError(f'unit_length must be one of "m", "cm", "mm", got {name!r}', prop.where)
        length = _LENGTH_UNITS[name]
    if "unit_angle" in properties:
        prop = properties["unit_angle"]
        name = _string(prop)
        if name not in _ANGLE_UNITS:
            raise WallfollowError(f'unit_angle must be "degrees" or "radians", got {name!r}', prop.where)
        angle = _ANGLE_UNITS[name]
    return _Units(length, angle)


def load_worldfile(path: str | Path) -> WorldSpec:
    """Read a Stage world file into the floorplans, robots and lasers wallfollow simulates.

    Args:
        path: the ``.world`` file; includes and bitmaps are found relative to the file that names them.

    Raises:
        WallfollowError: for anything wrong with the file, with ``where`` naming the file and line.
    """
    world_path = Path(path)
    try:
        parsed = parse_worldfile(world_path)
        entities = instantiate(parsed)
    except RecursionError:
        raise WallfollowError("world file nests too deeply", where=str(world_path)) from None
    units = _units(parsed.properties)
    resolution_m = DEFAULT_RESOLUTION_M
    if "resolution" in parsed.properties:
        prop = parsed.properties["resolution"]
        resolution_m = _check_positive(_number(prop) * units.length_m, prop, "resolution")
    interpreter = _Interpreter(world_path, units)
    for name in _WORLD_PHYSICS_PROPS:
        if name in parsed.properties:
            interpreter.warnings.add(f"ignored world property {name!r} (not simulated by wallfollow)")
    floorplans: list[FloorplanSpec] = []
    robots: list[RobotSpec] = []
    for entity in entities:
        if entity.has_type(*_SILENT_TYPES):
            continue
        if entity.has_type(*_FLOORPLAN_TYPES):
            floorplan = interpreter.floorplan(entity)
            if floorplan is not None:
                floorplans.append(floorplan)
        elif entity.has_type(*_ROBOT_TYPES):
            robots.append(interpreter.robot(entity))
        else:
            interpreter.warnings.ignore_type(entity)
    return WorldSpec(
        path=Path(os.path.abspath(world_path)),
        resolution_m=resolution_m,
        floorplans=tuple(floorplans),
        robots=tuple(robots),
        warnings=interpreter.warnings.result(),
    )
