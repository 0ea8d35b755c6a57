"""Registers ``wallfollow/WallFollow-v0`` with Gymnasium by string entry points (``env.py`` loads lazily)."""

from __future__ import annotations

import gymnasium

ENV_ID = "wallfollow/WallFollow-v0"
# The paper config's time cap, 60 s of 0.25 s states; tests/test_env.py checks it against paper.toml.
PAPER_MAX_EPISODE_STEPS = 240


def register() -> None:
    """Register the env once (a second call is a no-op)."""
    if ENV_ID in gymnasium.registry:
        return
    gymnasium.register(
        id=ENV_ID,
        entry_point="wallfollow.app.env:WallFollowEnv",
        vector_entry_point="wallfollow.app.env:WallFollowVectorEnv",
        max_episode_steps=PAPER_MAX_EPISODE_STEPS,
    )


register()
