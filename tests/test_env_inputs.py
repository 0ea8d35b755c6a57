"""The Gymnasium envs check what they are given: actions as their action spaces say, keyword arguments,
start poses, and the order of calls; every refusal is a ``WallfollowError`` naming the argument."""

from __future__ import annotations

import math
from typing import Any

import gymnasium as gym
import numpy as np
import pytest

from wallfollow.app.env import WallFollowEnv, WallFollowVectorEnv
from wallfollow.app.envs import ENV_ID
from wallfollow.config import EncoderConfig
from wallfollow.errors import WallfollowError


@pytest.fixture(scope="module")
def env() -> WallFollowEnv:
    e = WallFollowEnv()
    e.reset(seed=0)
    return e


@pytest.fixture(scope="module")
def vec() -> WallFollowVectorEnv:
    v = WallFollowVectorEnv(num_envs=2)
    v.reset(seed=0)
    return v


BAD_ACTIONS = [1.5, 1.0, math.nan, "1", None, True, 3, -1, np.float64(1.0), np.array([1]), [1]]


@pytest.mark.parametrize("action", BAD_ACTIONS, ids=repr)
def test_an_action_outside_discrete_3_is_refused_naming_it(env: WallFollowEnv, action: Any) -> None:
    with pytest.raises(WallfollowError, match=r"action must be an integer in Discrete\(3\).*got"):
        env.step(action)


@pytest.mark.parametrize("action", [0, 2, np.int64(1), np.uint8(2), np.array(1)], ids=repr)
def test_integer_actions_step(env: WallFollowEnv, action: Any) -> None:
    env.step(action)
    env.reset(seed=0)


BAD_VECTOR_ACTIONS = [[0, 1.5], np.array([0.0, 1.0]), "01", [0], [[0, 1]], [0, None], [0, 3], 1]


@pytest.mark.parametrize("actions", BAD_VECTOR_ACTIONS, ids=repr)
def test_vector_actions_are_checked(vec: WallFollowVectorEnv, actions: Any) -> None:
    with pytest.raises(WallfollowError, match=r"actions must be 2 integers in Discrete\(3\)"):
        vec.step(actions)


BAD_KWARGS: list[tuple[dict[str, Any], str]] = [
    ({"config": 42}, "config must be a Config"),
    ({"config": "no-such-config"}, "no such config"),
    ({"max_episode_s": math.inf}, "max_episode_s must be a finite positive"),
    ({"max_episode_s": math.nan}, "max_episode_s"),
    ({"max_episode_s": -1.0}, "max_episode_s"),
    ({"max_episode_s": True}, "max_episode_s"),
    ({"max_episode_s": "10"}, "max_episode_s"),
    ({"world": 42}, "world must be a world name or a path"),
    ({"world": "nowhere"}, "no such world"),
    ({"encoder": "x"}, "encoder must be an EncoderConfig"),
    ({"encoder": EncoderConfig(tolerance_m=2.0)}, "encoder.tolerance_m"),
    ({"observation": "pixels"}, "observation"),
    ({"reward_variant": "nope"}, "reward_variant"),
    ({"render_mode": "ansi"}, "render_mode"),
]


@pytest.mark.parametrize(("kwargs", "words"), BAD_KWARGS, ids=lambda x: repr(x)[:40])
def test_bad_keyword_arguments_are_wallfollow_errors(kwargs: dict[str, Any], words: str) -> None:
    with pytest.raises(WallfollowError, match=words):
        WallFollowEnv(**kwargs)
    if "render_mode" not in kwargs:
        with pytest.raises(WallfollowError, match=words):
            WallFollowVectorEnv(num_envs=2, **kwargs)


def test_through_gymnasium_make_too() -> None:
    with pytest.raises(WallfollowError, match="config must be a Config"):
        gym.make(ENV_ID, config=42)
    with pytest.raises(WallfollowError, match="num_envs must be an integer"):
        gym.make_vec(ENV_ID, num_envs=2.5)  # type: ignore[arg-type]


@pytest.mark.parametrize("num_envs", [2.5, "2", True, 0, -3, 10**9], ids=repr)
def test_num_envs_is_a_positive_integer(num_envs: Any) -> None:
    with pytest.raises(WallfollowError, match=r"num_envs must be an integer in 1\.\.100,000"):
        WallFollowVectorEnv(num_envs=num_envs)


@pytest.mark.parametrize("steps", [2.5, 0, "9"], ids=repr)
def test_max_episode_steps_is_a_positive_integer(steps: Any) -> None:
    with pytest.raises(WallfollowError, match="max_episode_steps must be a positive integer"):
        WallFollowVectorEnv(num_envs=2, max_episode_steps=steps)


def test_step_before_reset_is_refused() -> None:
    with pytest.raises(WallfollowError, match=r"call reset\(\) before step\(\)"):
        WallFollowEnv().step(0)
    with pytest.raises(WallfollowError, match=r"call reset\(\) before step\(\)"):
        WallFollowVectorEnv(num_envs=np.int64(2)).step([0, 0])  # type: ignore[arg-type]  # numpy ints are ints


@pytest.mark.parametrize("pose", ["abc", (1.0, 2.0), (math.nan, 0.0, 0.0), [[0, 0, 0]]], ids=repr)
def test_a_start_pose_is_three_finite_numbers(env: WallFollowEnv, pose: Any) -> None:
    with pytest.raises(WallfollowError, match=r"options\['pose'\] must be three finite numbers"):
        env.reset(options={"pose": pose})


def test_the_trail_is_bounded() -> None:
    e = WallFollowEnv(max_episode_s=1e6)
    e.reset(seed=0)
    e._trail.extend((0.0, 0.0) for _ in range(20_000))
    assert len(e._trail) == e._trail.maxlen == 10_000
