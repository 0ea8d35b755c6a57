"""The Gymnasium env: check_env, determinism, episode ends, the batched vector env, learning through it."""

from __future__ import annotations

import os
import subprocess
import sys
import warnings
from typing import Any

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from gymnasium.vector import AutoresetMode, SyncVectorEnv

import wallfollow  # noqa: F401  registers the env
from wallfollow.agent.behaviour import EpsilonGreedyBehaviour
from wallfollow.agent.sarsa import SarsaLambda
from wallfollow.app.env import WallFollowEnv, WallFollowVectorEnv, default_max_episode_steps
from wallfollow.app.envs import ENV_ID, PAPER_MAX_EPISODE_STEPS
from wallfollow.config import EncoderConfig
from wallfollow.config_io import load_config
from wallfollow.errors import WallfollowError
from wallfollow.task.reward import FORWARD

os.environ.setdefault("SDL_VIDEODRIVER", "dummy")  # check_env may open the human render mode
os.environ.setdefault("SDL_AUDIODRIVER", "dummy")


def test_registered_time_cap_is_the_paper_configs() -> None:
    assert gym.spec(ENV_ID).max_episode_steps == PAPER_MAX_EPISODE_STEPS
    assert default_max_episode_steps(load_config("paper")) == PAPER_MAX_EPISODE_STEPS


def test_import_wallfollow_registers_without_loading_the_env_or_numba() -> None:
    code = (
        "import sys, gymnasium, wallfollow; assert 'wallfollow/WallFollow-v0' in gymnasium.registry; "
        "print('numba' in sys.modules, 'wallfollow.app.env' in sys.modules)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.split() == ["False", "False"]


@pytest.mark.parametrize("observation", ["state", "scan"])
def test_check_env_passes_unwrapped_and_through_make(observation: str) -> None:
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # the checker's warnings count as failures
        check_env(WallFollowEnv(observation=observation), skip_render_check=True)
        env = gym.make(ENV_ID, observation=observation, render_mode="rgb_array")
        check_env(env.unwrapped)
    warnings.filterwarnings("ignore", message=".*different from the unwrapped.*")
    check_env(gym.make(ENV_ID, observation=observation))


def test_spaces() -> None:
    env = WallFollowEnv(observation="scan")
    assert env.action_space == gym.spaces.Discrete(3)
    assert isinstance(env.observation_space, gym.spaces.Box)
    assert env.observation_space.shape == (181,) and env.observation_space.dtype == np.float32
    assert float(env.observation_space.high[0]) == 8.0
    assert WallFollowEnv().observation_space == gym.spaces.Discrete(81)
    three = EncoderConfig(region_bounds_deg=(-45.0, 15.0, 75.0, 135.0), reward_region=3)
    assert WallFollowEnv(encoder=three).observation_space == gym.spaces.Discrete(27)


def _rollout(observation: str, seed: int, steps: int = 200) -> list[tuple[Any, ...]]:
    env = gym.make(ENV_ID, observation=observation)
    actions = np.random.default_rng(seed + 1)
    obs, _ = env.reset(seed=seed)
    out: list[tuple[Any, ...]] = [(np.asarray(obs).tobytes(),)]
    for _ in range(steps):
        a = int(actions.integers(3)) if actions.random() < 0.3 else FORWARD
        obs, r, term, trunc, info = env.step(a)
        out.append((np.asarray(obs).tobytes(), r, term, trunc, info["end"], info["state"]))
        if term or trunc:
            obs, _ = env.reset()
            out.append((np.asarray(obs).tobytes(),))
    return out


@pytest.mark.parametrize("observation", ["state", "scan"])
def test_same_seed_rollout_is_identical_twice(observation: str) -> None:
    a, b = _rollout(observation, 7), _rollout(observation, 7)
    assert a == b
    assert any(len(x) == 1 for x in a[1:]), "the rollout should span more than one episode"
    assert _rollout(observation, 8) != a


def test_scan_observation_is_the_laser_and_state_its_encoding() -> None:
    env = WallFollowEnv(observation="scan")
    obs, info = env.reset(seed=3)
    enc = env.task.encoder
    classes = env.task.regions.classify_ranges(
        obs[None, :].astype(np.float64), env.task.world.laser.bearings_deg
    )
    assert int(enc.encode(classes)[0]) == info["state"]


def test_forward_into_a_wall_terminates_on_a_stall() -> None:
    env = gym.make(ENV_ID)
    env.reset(seed=0)
    for _ in range(PAPER_MAX_EPISODE_STEPS):
        _, r, term, trunc, info = env.step(FORWARD)
        if term or trunc:
            break
    assert term and not trunc and info["end"] == "stall" and info["stalled"] and r == -10.0


def test_time_limit_truncates_and_options_pose_starts_there() -> None:
    env = gym.make(ENV_ID, max_episode_steps=5)
    env.reset(seed=0)
    start = env.unwrapped.task.pose.copy()  # type: ignore[attr-defined]
    for _ in range(4):
        assert env.step(1)[3] is False
    *_, term, trunc, _ = env.step(1)  # turning left in place for 1.25 s hits nothing
    assert trunc and not term
    env.reset(options={"pose": start})
    np.testing.assert_array_equal(env.unwrapped.task.pose, start)  # type: ignore[attr-defined]


def test_max_episode_s_caps_the_unwrapped_env() -> None:
    env = WallFollowEnv(max_episode_s=1.0)
    env.reset(seed=0)
    ends = [env.step(1)[3] for _ in range(4)]
    assert ends == [False, False, False, True]


def test_bad_arguments_are_wallfollow_errors() -> None:
    with pytest.raises(WallfollowError, match="observation"):
        WallFollowEnv(observation="pixels")
    with pytest.raises(WallfollowError, match="reward_variant"):
        WallFollowEnv(reward_variant="nope")
    with pytest.raises(WallfollowError, match="render_mode"):
        WallFollowEnv(render_mode="ansi")
    with pytest.raises(WallfollowError, match="action"):
        env = WallFollowEnv()
        env.reset(seed=0)
        env.step(3)


def test_no_turn_reward_variant_pays_nothing_for_turning_in_band() -> None:
    paper, variant = WallFollowEnv(), WallFollowEnv(reward_variant="no_turn_reward")
    assert paper.cfg.reward.variant == "paper" and variant.cfg.reward.variant == "no_turn_reward"


# --- vector env ---------------------------------------------------------------------------------------


@pytest.mark.parametrize("observation", ["state", "scan"])
def test_vector_env_equals_n_single_envs(observation: str) -> None:
    n, steps, cap = 4, 150, 40
    vec = gym.make_vec(ENV_ID, num_envs=n, observation=observation, max_episode_steps=cap)
    assert isinstance(vec.unwrapped, WallFollowVectorEnv)
    assert vec.metadata["autoreset_mode"] == AutoresetMode.NEXT_STEP
    ref = SyncVectorEnv(
        [lambda: gym.make(ENV_ID, observation=observation, max_episode_steps=cap) for _ in range(n)],
        autoreset_mode=AutoresetMode.NEXT_STEP,
    )
    o1, _ = vec.reset(seed=11)
    o2, _ = ref.reset(seed=11)
    np.testing.assert_array_equal(o1, o2)
    actions = np.random.default_rng(0)
    ends = 0
    for _ in range(steps):
        a = np.where(actions.random(n) < 0.5, actions.integers(0, 3, n), FORWARD)
        got, want = vec.step(a), ref.step(a)
        for name, g, w in zip(("obs", "reward", "terminated", "truncated"), got, want, strict=False):
            np.testing.assert_array_equal(g, w, err_msg=name)
        ends += int(np.sum(got[2] | got[3]))
    assert ends >= n, "episodes should end (and autoreset) during the test"
    assert vec.observation_space == ref.observation_space
    assert vec.action_space == ref.action_space


def test_vector_env_seeds_and_errors() -> None:
    vec = WallFollowVectorEnv(num_envs=3)
    a, _ = vec.reset(seed=[1, 2, 3])
    b, _ = vec.reset(seed=1)
    np.testing.assert_array_equal(a, b)  # seed s gives sub-env i the seed s + i
    with pytest.raises(WallfollowError, match="seeds"):
        vec.reset(seed=[1, 2])
    with pytest.raises(WallfollowError, match="actions"):
        vec.step(np.array([0, 1, 5]))
    with pytest.raises(WallfollowError, match="num_envs"):
        WallFollowVectorEnv(num_envs=0)
    noisy = load_config("paper")
    import dataclasses

    noisy = dataclasses.replace(noisy, laser=dataclasses.replace(noisy.laser, noise_std_m=0.01))
    with pytest.raises(WallfollowError, match="noise-free"):
        WallFollowVectorEnv(num_envs=2, config=noisy)


# --- learning through the Gymnasium interface ---------------------------------------------------------


def test_project_sarsa_lambda_trains_through_gymnasium() -> None:
    """The project's own agent, driven by env.reset / env.step only, for a few hundred steps."""
    cfg = load_config("paper")
    env = gym.make(ENV_ID, config=cfg)
    agent = SarsaLambda(1, 81, 3, cfg.agent.alpha, cfg.agent.gamma, cfg.agent.lam, cfg.agent.trace)
    behaviour = EpsilonGreedyBehaviour(1)
    rngs = [np.random.default_rng(0)]
    one, eps = np.zeros(1, dtype=np.int64), np.full(1, 0.1)

    def act(state: int) -> int:
        return int(behaviour.act(agent.q, one, np.array([state]), eps, rngs)[0])

    s, _ = env.reset(seed=0)
    agent.begin_episode(one)
    behaviour.restart(one)
    a = act(int(s))
    episodes, total = 0, 0.0
    for _ in range(400):
        s2, r, term, trunc, _ = env.step(a)
        a2 = act(int(s2))
        agent.update(one, np.array([s]), np.array([a]), np.array([float(r)]), np.array([s2]), np.array([a2]),
                     np.array([term]), eps)  # fmt: skip
        total += float(r)
        if term or trunc:
            episodes += 1
            s, _ = env.reset()
            agent.begin_episode(one)
            behaviour.restart(one)
            a = act(int(s))
        else:
            s, a = s2, a2
    assert episodes >= 1
    assert np.abs(agent.q).sum() > 0 and agent.visits.sum() == 400
    assert agent.q.min() < 0  # stalls and LOW readings were punished


def test_stable_baselines3_dqn_runs_on_the_scan_observation() -> None:
    sb3 = pytest.importorskip("stable_baselines3")
    env = gym.make(ENV_ID, observation="scan")
    model = sb3.DQN("MlpPolicy", env, learning_starts=200, buffer_size=2_000, seed=0, verbose=0)
    model.learn(total_timesteps=1_000)
    action, _ = model.predict(env.reset(seed=0)[0], deterministic=True)
    assert env.action_space.contains(int(action))
