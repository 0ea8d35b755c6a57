"""The compiled episodes' on-disk cache is keyed on every file they call into: editing a called kernel's file
recompiles them, where numba's own cache (keyed on the caller's file only) keeps running the old code."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from wallfollow.run import _kernels

CALLER = """
from numba import njit

from {import_callee}
from wallfollow.run._kernels import _kernel


@_kernel
def keyed_on_both() -> int:
    return callee.value()


@njit(cache=True)
def keyed_on_itself() -> int:
    return callee.value()
"""
CALLEE = """
from numba import njit


@njit(cache=True, inline="always")
def value() -> int:
    return {value}
"""
RUN = "from pkg import caller as c; f = c.keyed_on_both; print(f(), c.keyed_on_itself(), f.stats.cache_hits)"


def _run(root: Path) -> str:
    out = subprocess.run(
        [sys.executable, "-c", f"import sys; sys.path.insert(0, {str(root)!r}); {RUN}"],
        capture_output=True, text=True, check=True, timeout=120,
    )  # fmt: skip
    return out.stdout.strip()


@pytest.mark.parametrize("import_callee", ["pkg import callee", ". import callee"])
def test_editing_a_called_kernel_file_recompiles_the_caller(tmp_path: Path, import_callee: str) -> None:
    pkg = tmp_path / "pkg"
    pkg.mkdir()
    (pkg / "__init__.py").write_text("", encoding="utf-8")
    (pkg / "caller.py").write_text(CALLER.format(import_callee=import_callee), encoding="utf-8")
    (pkg / "callee.py").write_text(CALLEE.format(value=1), encoding="utf-8")
    assert _run(tmp_path) == "1 1 Counter()"  # compiled, both cached
    assert _run(tmp_path).startswith("1 1 Counter({")  # loaded from the cache
    (pkg / "callee.py").write_text(CALLEE.format(value=2), encoding="utf-8")
    # numba's own cache is stale: it still returns 1. Ours recompiled.
    assert _run(tmp_path) == "2 1 Counter()"


def test_the_episodes_cache_covers_the_three_kernel_files() -> None:
    names = {f"{p.parent.name}/{p.name}" for p in _kernels.cache_key_files()}
    assert {"run/_kernels.py", "sim/_kernels.py", "task/_kernels.py", "agent/_kernels.py"} <= names
    assert all(p.name in ("_kernels.py", "__init__.py") for p in _kernels.cache_key_files())
