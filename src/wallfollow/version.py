"""The package version, in one place (bottom layer, so any module may import it)."""

from __future__ import annotations

__version__ = "0.1.0"
