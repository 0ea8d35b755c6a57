"""Gymnasium adapter of the wall-following task: one env on ``task.py``, a batched vector env on N robots.

No learning logic lives here. ``import wallfollow`` registers ``wallfollow/WallFollow-v0`` (see
``envs.py``) without importing this module; ``gymnasium.make`` imports it on first use.
"""

from __future__ import annotations

import dataclasses
import math
from collections import deque
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space
from numpy.typing import NDArray

from wallfollow.app.render import FrameRenderer, RGBArray
from wallfollow.config import Config, EncoderConfig, validate
from wallfollow.config_io import load_config
from wallfollow.errors import WallfollowError
from wallfollow.optional import import_pygame
from wallfollow.sim.starts import StartSampler
from wallfollow.task.encoding import StateEncoder
from wallfollow.task.reward import action_name
from wallfollow.task.task import END_TIME, ENDS, RUNNING, WallFollowTask, WallFollowTasks

OBSERVATIONS = ("state", "scan")
RENDER_FPS = 4  # one state lasts 0.25 s: real time
MAX_NUM_ENVS = 100_000  # robots of one vector env
MAX_TRAIL_POINTS = 10_000  # the rendered trail keeps the last 2500 s of an episode
_NO_CAP_S = 1e9  # the task's own cap, out of reach: the TimeLimit wrapper truncates


def _resolve_config(
    config: Config | str | Path, reward_variant: str | None, encoder: EncoderConfig | None
) -> Config:
    """The env's config from its keyword arguments, each checked (errors name the argument)."""
    if isinstance(config, str | Path):
        cfg = load_config(config)
    elif isinstance(config, Config):
        cfg = config
    else:
        raise WallfollowError(
            f"config must be a Config or a built-in config name / TOML path, got {type(config).__name__}"
        )
    if reward_variant is not None:
        if reward_variant not in ("paper", "no_turn_reward"):
            raise WallfollowError(
                f"reward_variant must be 'paper' or 'no_turn_reward', got {reward_variant!r}"
            )
        cfg = dataclasses.replace(cfg, reward=dataclasses.replace(cfg.reward, variant=reward_variant))
    if encoder is not None:
        if not isinstance(encoder, EncoderConfig):
            raise WallfollowError(f"encoder must be an EncoderConfig, got {type(encoder).__name__}")
        cfg = dataclasses.replace(cfg, encoder=encoder)
    return validate(cfg)


def _check_world(world: str | Path | None) -> None:
    if world is not None and not isinstance(world, str | Path):
        raise WallfollowError(f"world must be a world name or a path, got {type(world).__name__}")


def _check_cap_s(max_episode_s: float | None) -> None:
    ok = max_episode_s is None or (
        isinstance(max_episode_s, int | float | np.integer | np.floating)
        and not isinstance(max_episode_s, bool)
        and math.isfinite(max_episode_s)
        and max_episode_s > 0
    )
    if not ok:
        raise WallfollowError(
            f"max_episode_s must be a finite positive number of seconds, got {max_episode_s!r}"
        )


def _is_int(value: Any) -> bool:
    return isinstance(value, int | np.integer) and not isinstance(value, bool | np.bool_)


def _start_pose(options: dict[str, Any] | None) -> NDArray[np.float64] | None:
    """``options["pose"]`` as (x [m], y [m], theta [rad]), checked; None when not given."""
    if options is None or options.get("pose") is None:
        return None
    try:
        pose = np.asarray(options["pose"], dtype=np.float64)
    except (TypeError, ValueError):
        pose = np.zeros(0)
    if pose.shape != (3,) or not np.isfinite(pose).all():
        raise WallfollowError(
            f"options['pose'] must be three finite numbers (x, y, theta), got {options['pose']!r}"
        )
    return pose


def _actions_help(cfg: Config) -> str:
    """``Discrete(3) (0 forward, 1 left, 2 right)``, with the config's extra actions."""
    n = cfg.actions.n_actions
    return f"Discrete({n}) ({', '.join(f'{a} {action_name(a)}' for a in range(n))})"


def _observation_space(observation: str, cfg: Config, n_states: int) -> spaces.Space[Any]:
    if observation == "state":
        return spaces.Discrete(n_states)
    if observation == "scan":
        lz = cfg.laser
        return spaces.Box(0.0, np.float32(lz.max_range_m), shape=(lz.beams,), dtype=np.float32)
    raise WallfollowError(f"observation must be one of {OBSERVATIONS}, got {observation!r}")


def default_max_episode_steps(cfg: Config) -> int:
    """The config's time cap (its first stage's ``max_episode_s``) in steps of one state."""
    return max(1, round(cfg.stages[0].max_episode_s / cfg.state_s))


class WallFollowEnv(gym.Env[Any, np.int64]):
    """Follow the wall on the left at 0.75 m with a simulated Pioneer 3DX and SICK laser (Hoare's task).

    The dynamics, state encoder, reward and episode rules are those of ``task.WallFollowTask``, the task
    the trainer uses; this class only adapts it to Gymnasium.

    ## Action Space
    ``Discrete(3)``; each action is held for 5 control cycles of 0.05 s (one state, 0.25 s). A config with
    extra actions (``actions.extra_mps``, ``extra_degps``; ours) has ``Discrete(3 + k)``, action 3 + i the
    i-th extra one.

    | Num | Action     | v [m/s] | omega [deg/s] |
    |-----|------------|---------|---------------|
    | 0   | forward    | 0.3     | 0             |
    | 1   | turn left  | 0.05    | +40           |
    | 2   | turn right | 0.05    | -40           |

    ## Observation Space
    ``observation="state"``: ``Discrete(81)``, the paper's encoding. Each of the 4 laser regions' minimum
    range is a class, LOW (< 0.5 m) = 0, GOOD (0.5-1.0 m) = 1, HIGH (> 1.0 m) = 2, and
    ``s = sum_i class_i 3^i``.

    | Digit | Region | Bearing from heading [deg] |
    |-------|--------|----------------------------|
    | 3^0   | R1     | [-45, -15)  front right    |
    | 3^1   | R2     | [-15, 15)   ahead          |
    | 3^2   | R3     | [15, 75)    front left     |
    | 3^3   | R4     | [75, 135]   left (reward)  |

    ``observation="scan"``: ``Box(0, 8, (181,), float32)``, the laser's ranges [m], beam 0 at -45 deg
    from the heading to beam 180 at +135 deg, one degree apart.

    ## Rewards
    Eq. 3 of the paper, first matching row: -10 on a stall; -1 if any region is LOW; +2 if the reward
    region (R4) is GOOD and the action was forward; +0.25 if R4 is GOOD (0 for a turn with
    ``reward_variant="no_turn_reward"``); -1 if R4 was GOOD in the previous state and is not now; else 0.

    ## Starting State
    A pose drawn uniformly (from ``self.np_random``) among free cells 0.75 ± 0.05 m from a wall, heading
    along it with the wall on the left.

    ## Episode End
    Terminated when the robot stalls (a move into an obstacle is undone) or when R4 has read HIGH for
    5 s (the wall is lost). Truncated by the ``TimeLimit`` wrapper that ``gymnasium.make`` adds: 240 steps
    (the paper config's 60 s) unless ``max_episode_steps`` is given; ``max_episode_s`` gives the unwrapped
    env a cap of its own.

    ## Info
    ``state`` (the discrete state, whatever the observation), ``end`` ("", "stall", "lost_wall",
    "time"), ``stalled``, ``sim_s`` [s], ``distance_m`` [m] travelled this episode.

    ## Arguments
    ```python
    env = gymnasium.make("wallfollow/WallFollow-v0", world="office", observation="scan")
    ```
    - ``config``: a ``Config`` or a built-in config name / TOML path (default ``"paper"``).
    - ``world``: built-in world name or Stage world path (default: the config's first stage's world).
    - ``observation``: ``"state"`` or ``"scan"``.
    - ``reward_variant``: ``"paper"`` or ``"no_turn_reward"`` (default: the config's).
    - ``encoder``: an ``EncoderConfig`` replacing the config's (regions, distance, tolerance).
    - ``max_episode_s``: a time cap [s] of the env itself (default none; ``TimeLimit`` truncates).
    - ``render_mode``: ``"rgb_array"`` (numpy frames) or ``"human"`` (a pygame window at ``render_fps``).
    """

    metadata = {"render_modes": ["human", "rgb_array"], "render_fps": RENDER_FPS}  # noqa: RUF012

    def __init__(
        self,
        config: Config | str | Path = "paper",
        world: str | Path | None = None,
        observation: str = "state",
        reward_variant: str | None = None,
        encoder: EncoderConfig | None = None,
        max_episode_s: float | None = None,
        render_mode: str | None = None,
    ) -> None:
        cfg = _resolve_config(config, reward_variant, encoder)
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise WallfollowError(
                f"render_mode must be one of {self.metadata['render_modes']}, got {render_mode!r}"
            )
        _check_cap_s(max_episode_s)
        _check_world(world)
        self.cfg = cfg
        self.world_name = str(world) if world is not None else cfg.stages[0].world
        self.task = WallFollowTask(cfg, self.world_name, float(max_episode_s) if max_episode_s else _NO_CAP_S)
        self.observation = observation
        self.observation_space = _observation_space(observation, cfg, self.task.encoder.n_states)
        self.action_space = spaces.Discrete(self.task.n_actions)
        self.render_mode = render_mode
        self._capped = max_episode_s is not None
        self._trail: deque[tuple[float, float]] = deque(maxlen=MAX_TRAIL_POINTS)
        self._started = False  # step() needs a reset() first
        self._last_action: int | None = None
        self._last_reward: float | None = None
        self._renderer: FrameRenderer | None = None
        self._window: Any = None
        self._clock: Any = None
        self.show_beams = True

    def _obs(self) -> Any:
        if self.observation == "state":
            return np.int64(self.task.state)
        ranges = self.task.world.scan(self.np_random)[0]
        return np.clip(ranges, 0.0, self.cfg.laser.max_range_m).astype(np.float32)

    def _info(self, end: str = "", stalled: bool = False) -> dict[str, Any]:
        return {
            "state": int(self.task.state),
            "end": end,
            "stalled": stalled,
            "sim_s": self.task.sim_s,
            "distance_m": self.task.distance_m,
        }

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[Any, dict[str, Any]]:
        """Start an episode; ``options={"pose": (x, y, theta)}`` starts at a given pose."""
        pose = _start_pose(options)
        super().reset(seed=seed)
        self.task.reset(self.np_random, pose)
        self._trail.clear()
        self._trail.append((float(self.task.pose[0]), float(self.task.pose[1])))
        self._started = True
        self._last_action, self._last_reward = None, None
        obs, info = self._obs(), self._info()
        if self.render_mode == "human":
            self.render()
        return obs, info

    def step(self, action: Any) -> tuple[Any, float, bool, bool, dict[str, Any]]:
        if not self._started:
            raise WallfollowError("call reset() before step()")
        if isinstance(action, bool | np.bool_) or not self.action_space.contains(action):
            raise WallfollowError(f"action must be an integer in {_actions_help(self.cfg)}, got {action!r}")
        a = int(action)
        step = self.task.step(a)
        x, y = self.task.world.poses_view[0, :2].tolist()
        self._trail.append((x, y))
        self._last_action, self._last_reward = a, step.reward
        truncated = self._capped and step.truncated
        obs, info = self._obs(), self._info(step.end, step.stalled)
        if self.render_mode == "human":
            self.render()
        return obs, float(step.reward), step.terminated, truncated, info

    # --- rendering -------------------------------------------------------------------------------------

    @property
    def renderer(self) -> FrameRenderer:
        """The frame renderer of this env's world (built on first use)."""
        if self._renderer is None:
            w = self.task.world
            self._renderer = FrameRenderer(
                w.grid, w.robot.footprint, w.laser, self.task.regions,
                reward_region=self.task.encoder.reward_region, n_actions=self.task.n_actions,
            )  # fmt: skip
        return self._renderer

    def frame(self, q_row: NDArray[np.float64] | None = None) -> RGBArray:
        """The current frame as an RGB array (whatever the render mode); ``q_row``, the current state's
        Q values of a policy, is written in the panel."""
        ranges = self.task.world.scan(np.random.default_rng(0))[0]  # noise only for the picture
        state = self.task.state
        return self.renderer.draw(
            self.task.pose,
            self._trail,
            ranges,
            self.task.encoder.decode(state),
            self._last_action,
            self._last_reward,
            self.show_beams,
            state,
            q_row,
        )

    def render(self) -> RGBArray | None:
        if self.render_mode is None:
            gym.logger.warn("render() without a render_mode: pass render_mode='rgb_array' or 'human'")
            return None
        img = self.frame()
        if self.render_mode == "rgb_array":
            return img
        pg = import_pygame("render_mode='human'")
        if self._window is None:
            try:
                pg.display.init()  # not pg.init(): no audio
            except pg.error as exc:
                raise WallfollowError(f"render_mode='human' cannot open a window: {exc}") from None
            self._window = pg.display.set_mode((img.shape[1], img.shape[0]))
            pg.display.set_caption(f"wallfollow: {self.world_name}")
            self._clock = pg.time.Clock()
        pg.event.pump()
        self._window.blit(pg.surfarray.make_surface(img.swapaxes(0, 1)), (0, 0))
        pg.display.flip()
        self._clock.tick(self.metadata["render_fps"])
        return None

    def close(self) -> None:
        if self._window is not None:
            pg = import_pygame("render_mode='human'")
            pg.display.quit()
            pg.quit()
            self._window = None


class WallFollowVectorEnv(VectorEnv[Any, Any, Any]):
    """``num_envs`` copies of ``WallFollowEnv`` stepped as N robots of one World, in one kernel call.

    Step for step equal to ``gymnasium.vector.SyncVectorEnv`` over ``gymnasium.make`` single envs seeded
    ``seed + i`` (Gymnasium's convention), with a time cap of ``max_episode_steps`` steps.

    Autoreset: ``AutoresetMode.NEXT_STEP``, Gymnasium 1.x's default. When sub-env i terminates or
    truncates, ``step`` returns its final observation; the *next* ``step`` ignores its action, resets it
    (from its own generator) and returns the first observation of the new episode with reward 0 and
    ``terminated = truncated = False``. As with ``TimeLimit``, ``truncated`` is True at the cap even when
    the same step also terminates.

    A noise-free laser is required (the fast state path); the arguments are those of ``WallFollowEnv``
    plus ``num_envs`` and ``max_episode_steps`` (default: the config's time cap). ``info`` holds
    ``state`` (N,) and ``end`` (N,) with their ``_state`` / ``_end`` masks.
    """

    metadata = {"autoreset_mode": AutoresetMode.NEXT_STEP, "render_modes": []}  # noqa: RUF012

    def __init__(
        self,
        num_envs: int = 1,
        config: Config | str = "paper",
        world: str | None = None,
        observation: str = "state",
        reward_variant: str | None = None,
        encoder: EncoderConfig | None = None,
        max_episode_s: float | None = None,
        max_episode_steps: int | None = None,
        render_mode: str | None = None,
    ) -> None:
        if not _is_int(num_envs) or not 1 <= num_envs <= MAX_NUM_ENVS:
            raise WallfollowError(f"num_envs must be an integer in 1..{MAX_NUM_ENVS:,}, got {num_envs!r}")
        if render_mode is not None:
            raise WallfollowError("the vector env does not render; render a single WallFollowEnv")
        if max_episode_steps is not None and (not _is_int(max_episode_steps) or max_episode_steps < 1):
            raise WallfollowError(f"max_episode_steps must be a positive integer, got {max_episode_steps!r}")
        _check_cap_s(max_episode_s)
        _check_world(world)
        cfg = _resolve_config(config, reward_variant, encoder)
        if cfg.laser.noise_std_m > 0:
            raise WallfollowError("the vector env needs a noise-free laser (laser.noise_std_m = 0)")
        self.cfg = cfg
        self.num_envs = n = int(num_envs)
        self.world_name = str(world) if world is not None else cfg.stages[0].world
        self.observation = observation
        # The same rules as the single env: N robots of one WallFollowTasks (its own cap out of reach).
        self.tasks = WallFollowTasks(cfg, self.world_name, _NO_CAP_S, n)
        self.world = self.tasks.world
        self.encoder: StateEncoder = self.tasks.encoder
        self.regions = self.tasks.regions
        self.starts: StartSampler = self.tasks.starts
        if max_episode_steps is None:
            cap_s = max_episode_s if max_episode_s is not None else cfg.stages[0].max_episode_s
            max_episode_steps = max(1, round(cap_s / cfg.state_s))
        self.max_episode_steps = int(max_episode_steps)
        self.single_observation_space = _observation_space(observation, cfg, self.encoder.n_states)
        self.single_action_space = spaces.Discrete(self.tasks.n_actions)
        self.observation_space = batch_space(self.single_observation_space, n)
        self.action_space = batch_space(self.single_action_space, n)
        self.render_mode = None
        self._rngs = [np.random.default_rng() for _ in range(n)]
        self._needs_reset = np.zeros(n, dtype=np.bool_)
        self._started = False  # step() needs a reset() first

    @property
    def states(self) -> NDArray[np.int64]:
        """Each sub-env's current state (a copy)."""
        return self.tasks.states.copy()

    def _obs(self) -> NDArray[Any]:
        if self.observation == "state":
            return self.states
        scans = np.clip(self.world.scan(), 0.0, self.cfg.laser.max_range_m)
        return scans.astype(np.float32)

    def reset(
        self, *, seed: int | list[int | None] | None = None, options: dict[str, Any] | None = None
    ) -> tuple[NDArray[Any], dict[str, Any]]:
        """Reset every sub-env; an int seed gives sub-env i the seed ``seed + i``."""
        seeds: list[int | None]
        if seed is None:
            seeds = [None] * self.num_envs
        elif isinstance(seed, int):
            seeds = [seed + i for i in range(self.num_envs)]
        else:
            if len(seed) != self.num_envs:
                raise WallfollowError(f"need {self.num_envs} seeds, got {len(seed)}")
            seeds = list(seed)
        for i, s in enumerate(seeds):
            if s is not None:  # else the sub-env's generator continues, as a single env's does
                self._rngs[i], _ = gym.utils.seeding.np_random(s)
        self.tasks.reset(np.arange(self.num_envs, dtype=np.int64), self._rngs)
        self._needs_reset[:] = False
        self._started = True
        return self._obs(), self._info(np.full(self.num_envs, "", dtype=object))

    def _info(self, ends: NDArray[Any]) -> dict[str, Any]:
        mask = np.ones(self.num_envs, dtype=np.bool_)
        return {"state": self.states.copy(), "_state": mask, "end": ends, "_end": mask.copy()}

    def step(
        self, actions: Any
    ) -> tuple[NDArray[Any], NDArray[np.float64], NDArray[np.bool_], NDArray[np.bool_], dict[str, Any]]:
        if not self._started:
            raise WallfollowError("call reset() before step()")
        given = np.asarray(actions) if not isinstance(actions, str) else np.zeros(0)
        if (
            given.dtype.kind not in "iu"
            or given.shape != (self.num_envs,)
            or ((given < 0) | (given >= self.tasks.n_actions)).any()
        ):
            raise WallfollowError(
                f"actions must be {self.num_envs} integers in {_actions_help(self.cfg)}, got {actions!r}"
            )
        a = given.astype(np.int64)
        resetting = self._needs_reset.copy()
        moving = np.flatnonzero(~resetting)
        rewards = np.zeros(self.num_envs)
        terminated = np.zeros(self.num_envs, dtype=np.bool_)
        truncated = np.zeros(self.num_envs, dtype=np.bool_)
        ends = np.full(self.num_envs, "", dtype=object)
        if moving.size:
            out = self.tasks.step(moving, a[moving], self._rngs)
            rewards[moving] = out.rewards
            terminated[moving] = out.terminated
            truncated[moving] = self.tasks.steps[moving] >= self.max_episode_steps  # as TimeLimit
            ends[moving] = np.array(ENDS, dtype=object)[out.ends]
            ends[moving[(out.ends == RUNNING) & truncated[moving]]] = END_TIME
        if resetting.any():  # next-step autoreset: these robots' actions are ignored
            self.tasks.reset(np.flatnonzero(resetting), self._rngs)
        self._needs_reset = terminated | truncated
        return self._obs(), rewards, terminated, truncated, self._info(ends)
