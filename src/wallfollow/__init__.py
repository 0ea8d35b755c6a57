"""wallfollow: Hoare's Sarsa(λ) wall follower, reproduced on a fast Stage-compatible simulator."""

from __future__ import annotations

from wallfollow.app import envs as _envs  # noqa: F401  registers wallfollow/WallFollow-v0 (cheap)
from wallfollow.version import __version__ as __version__
