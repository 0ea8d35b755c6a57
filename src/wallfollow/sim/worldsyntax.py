"""Stage worldfile syntax: tokens, textual includes, the parser and `define` instantiation.

Follows Stage's own worldfile grammar (textual ``include``, ``define`` type chains, model bodies with
properties and nested models) and interprets nothing: :mod:`wallfollow.sim.worldfile` turns the instantiated
models into what wallfollow simulates. Every failure is a :class:`WallfollowError` naming the file and line.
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

Value = float | str

# Limits that turn pathological input (include bombs, deep nesting, exponential define trees) into errors.
_MAX_INCLUDE_DEPTH = 32
_MAX_FILES_READ = 1000
_MAX_TOKENS = 2_000_000
_MAX_NESTING = 64
_MAX_TYPE_CHAIN = 200
_MAX_MODELS = 100_000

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
    blocks: tuple[Mapping[str, Property], ...] = ()  # the model's `block( ... )` bodies, inherited first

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
        children = tuple(self.make(c, depth + 1) for c in child_nodes if not _is_block(c))
        blocks = tuple(_block_properties(c) for c in child_nodes if _is_block(c))
        return Entity(node.type_name, chain, properties, children, node.where, blocks)


def _is_block(node: ModelNode) -> bool:
    """A `block` (or a type defined from one): geometry of its parent model, not a model itself."""
    return node.type_name == "block" or (node.typedef is not None and node.typedef.chain[-1] == "block")


def _block_properties(node: ModelNode) -> Mapping[str, Property]:
    if node.typedef is None:
        return node.properties
    return {**node.typedef.properties, **node.properties}


def instantiate(world: ParsedWorld) -> tuple[Entity, ...]:
    """Apply `define` inheritance to every top-level model; blocks become their parent's geometry (a
    block outside any model has no parent to belong to and is dropped, as Stage refuses it)."""
    maker = _Instantiator()
    return tuple(maker.make(m, 1) for m in world.models if not _is_block(m))
