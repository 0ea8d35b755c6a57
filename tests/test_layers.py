"""The package's imports point down its layers and form no cycle (docs/ARCHITECTURE.md).

The imports are read from the source with ``ast``, not by importing, so a module imported only inside a
function counts too (and is refused: the package's own modules are imported at the top of a file).
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

PACKAGE = "wallfollow"
SOURCE = Path(__file__).resolve().parents[1] / "src" / PACKAGE

# Bottom to top; a module may import its own layer and the layers below it, never one above.
LAYERS: tuple[tuple[str, tuple[str, ...]], ...] = (
    ("base", ("wallfollow.errors", "wallfollow.version", "wallfollow.optional")),
    ("sim", ("wallfollow.sim",)),
    ("config", ("wallfollow.config", "wallfollow.config_io")),
    ("task", ("wallfollow.task",)),
    ("agent", ("wallfollow.agent",)),
    ("run", ("wallfollow.run",)),
    ("experiments", ("wallfollow.experiments",)),
    ("app", ("wallfollow.app",)),
    ("package", ("wallfollow",)),  # the package's __init__: registers the env; nothing imports it
)
# numba lives only in the layers' private kernel modules, one per layer. The run layer's composes the
# others' per-robot functions into compiled episodes; it is the one kernel module that imports kernels of
# other files, and its numba cache is keyed on the content of every file it imports, so it cannot go stale.
LAYER_KERNELS = {"wallfollow.sim._kernels", "wallfollow.task._kernels", "wallfollow.agent._kernels"}
COMPOSER = "wallfollow.run._kernels"
KERNEL_MODULES = {*LAYER_KERNELS, COMPOSER}


def module_name(path: Path, root: Path) -> str:
    parts = list(path.relative_to(root.parent).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def layer_of(module: str) -> int:
    """Index in LAYERS of the longest prefix that names ``module``'s layer."""
    best, best_len = -1, -1
    for i, (_, prefixes) in enumerate(LAYERS):
        for prefix in prefixes:
            if (module == prefix or module.startswith(prefix + ".")) and len(prefix) > best_len:
                best, best_len = i, len(prefix)
    if best < 0:
        raise AssertionError(f"{module} is in no layer; add it to LAYERS and docs/ARCHITECTURE.md")
    return best


def resolve(node: ast.ImportFrom, module: str, is_package: bool, known: set[str]) -> list[str]:
    """The package modules an ``import from`` names (``from wallfollow.sim import grid`` is
    ``wallfollow.sim.grid``; ``from wallfollow.sim.grid import X`` is ``wallfollow.sim.grid``)."""
    base = node.module or ""
    if node.level:
        parts = module.split(".") if is_package else module.split(".")[:-1]
        parts = parts[: len(parts) - (node.level - 1)]
        base = ".".join([*parts, base] if base else parts)
    if base != PACKAGE and not base.startswith(PACKAGE + "."):
        return []
    out = []
    for alias in node.names:
        sub = f"{base}.{alias.name}"
        out.append(sub if sub in known else base)
    return out


def package_imports(root: Path = SOURCE) -> dict[str, list[tuple[str, int, bool]]]:
    """{module: [(imported package module, line, inside a function)]} for every module under ``root``."""
    files = sorted(root.rglob("*.py"))
    known = {module_name(f, root) for f in files}
    graph: dict[str, list[tuple[str, int, bool]]] = {}
    for f in files:
        module = module_name(f, root)
        tree = ast.parse(f.read_text(encoding="utf-8"), filename=str(f))
        found: list[tuple[str, int, bool]] = []

        _visit(tree, False, module, f.name == "__init__.py", known, found)
        graph[module] = found
    return graph


def _visit(
    node: ast.AST, in_function: bool, module: str, is_package: bool, known: set[str],
    found: list[tuple[str, int, bool]],
) -> None:  # fmt: skip
    for child in ast.iter_child_nodes(node):
        if isinstance(child, ast.ImportFrom):
            for target in resolve(child, module, is_package, known):
                found.append((target, child.lineno, in_function))
        elif isinstance(child, ast.Import):
            for alias in child.names:
                if alias.name == PACKAGE or alias.name.startswith(PACKAGE + "."):
                    found.append((alias.name, child.lineno, in_function))
        local = in_function or isinstance(child, ast.FunctionDef | ast.AsyncFunctionDef)
        _visit(child, local, module, is_package, known, found)


def problems(graph: dict[str, list[tuple[str, int, bool]]]) -> list[str]:
    """Every upward import, function-local import of the package's own modules, and cycle."""
    out = []
    for module, imports in graph.items():
        for target, line, local in imports:
            if target == module:
                continue
            if local:
                out.append(f"{module}:{line}: imports {target} inside a function")
            if layer_of(target) > layer_of(module):
                up = LAYERS[layer_of(target)][0]
                out.append(f"{module}:{line}: imports {target}, a layer above ({up})")
    edges = {m: sorted({t for t, _, _ in imps if t in graph and t != m}) for m, imps in graph.items()}
    state: dict[str, int] = {}
    stack: list[str] = []

    def walk(m: str) -> None:
        state[m] = 1
        stack.append(m)
        for t in edges[m]:
            if state.get(t) == 1:
                out.append("cycle: " + " -> ".join([*stack[stack.index(t) :], t]))
            elif t not in state:
                walk(t)
        stack.pop()
        state[m] = 2

    for m in sorted(edges):
        if m not in state:
            walk(m)
    return out


def test_imports_point_down_the_layers_without_cycles() -> None:
    assert problems(package_imports()) == []


def test_numba_only_in_the_kernel_modules() -> None:
    files = {module_name(f, SOURCE): f for f in SOURCE.rglob("*.py")}
    users = set()
    for module, f in files.items():
        for node in ast.walk(ast.parse(f.read_text(encoding="utf-8"))):
            names = [a.name for a in node.names] if isinstance(node, ast.Import) else []
            if isinstance(node, ast.ImportFrom) and node.module:
                names = [node.module]
            if any(n == "numba" or n.startswith("numba.") for n in names):
                users.add(module)
    assert users == KERNEL_MODULES


def test_no_kernel_module_imports_another_kernel_module() -> None:
    graph = package_imports()
    for module in LAYER_KERNELS:
        assert [t for t, _, _ in graph[module]] == [], module
    assert {t for t, _, _ in graph[COMPOSER]} <= LAYER_KERNELS


# --- the checker itself, on small packages written here ------------------------------------------------


def _package(tmp_path: Path, files: dict[str, str]) -> Path:
    root = tmp_path / PACKAGE
    for name, text in files.items():
        path = root / name
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text, encoding="utf-8")
    return root


@pytest.mark.parametrize(
    ("files", "expected"),
    [
        (  # sim importing the task layer points up
            {"sim/__init__.py": "", "sim/grid.py": "from wallfollow.task import encoding\n",
             "task/__init__.py": "", "task/encoding.py": ""},
            "wallfollow.sim.grid:1: imports wallfollow.task.encoding, a layer above (task)",
        ),
        (  # two modules of one layer importing each other
            {"run/__init__.py": "", "run/a.py": "from wallfollow.run.b import X\n",
             "run/b.py": "from wallfollow.run import a\n"},
            "cycle: wallfollow.run.a -> wallfollow.run.b -> wallfollow.run.a",
        ),
        (  # an import hidden in a function
            {"run/__init__.py": "", "config.py": "",
             "run/a.py": "def f():\n    from wallfollow.config import Config\n"},
            "wallfollow.run.a:2: imports wallfollow.config inside a function",
        ),
        (  # a relative import resolves like an absolute one
            {"agent/__init__.py": "", "agent/a.py": "from ..experiments import plots\n",
             "experiments/__init__.py": "", "experiments/plots.py": ""},
            "wallfollow.agent.a:1: imports wallfollow.experiments.plots, a layer above (experiments)",
        ),
    ],
)  # fmt: skip
def test_checker_finds_a_bad_import(tmp_path: Path, files: dict[str, str], expected: str) -> None:
    assert expected in problems(package_imports(_package(tmp_path, {"__init__.py": "", **files})))


def test_checker_accepts_imports_down_and_optional_local_ones(tmp_path: Path) -> None:
    root = _package(
        tmp_path,
        {
            "__init__.py": "",
            "errors.py": "",
            "sim/__init__.py": "",
            "sim/grid.py": "from wallfollow.errors import WallfollowError\n",
            "app/__init__.py": "",
            "app/cli.py": "from wallfollow.sim import grid\n\ndef f():\n    import pygame\n",
        },
    )
    assert problems(package_imports(root)) == []
