"""wallfollow: Hoare's Sarsa(λ) wall follower, reproduced on a fast Stage-compatible simulator."""

from __future__ import annotations

__version__ = "0.1.0"

from wallfollow import envs as _envs  # noqa: F401  registers wallfollow/WallFollow-v0 (cheap)
