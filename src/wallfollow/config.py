"""Configuration as frozen dataclasses with units, validated (every error names the key), and the spec
parsers (seeds); ``config_io`` reads and writes them as TOML and applies ``key=value`` overrides.

A config names everything a run depends on. ``paper`` (``configs/paper.toml``) is the paper exactly, with
our choices where the paper is silent marked as ours; ``robust`` changes the fewest things needed to
learn on nearly every seed. Any key can be overridden with ``key=value`` strings (``agent.gamma=0.9``,
``stages.0.episodes=100``).
"""

from __future__ import annotations

import dataclasses
import re
from dataclasses import dataclass, field

from wallfollow.errors import WallfollowError
from wallfollow.sim.floorplan import TEST_SEED_MIN
from wallfollow.sim.maps import (
    GENERATED_PREFIX,
    MAX_RESOLUTION_M,
    resolve_world,
)
from wallfollow.sim.sonar import P3DX_SONAR_MAX_RANGE_M, P3DX_SONAR_MIN_RANGE_M, P3DX_SONAR_POSES

BUILTIN_CONFIGS = ("paper", "robust", "generalist")
MAX_SEEDS = 100_000  # seeds one spec may name (a lockstep run takes at most 10,000 of them)
SONAR_NEAR_M = 0.4  # [m] the sonar region's default near threshold: ~0.3 m beyond the body's right side


@dataclass(frozen=True)
class LaserConfig:
    """SICK LMS200 as the paper mounts it."""

    fov_deg: float = 180.0
    beams: int = 181
    max_range_m: float = 8.0
    mount_x_m: float = 0.0  # laser position in the robot frame [m] (the paper does not say; ours)
    mount_y_m: float = 0.0
    mount_yaw_deg: float = 45.0  # centre beam, counter-clockwise from the heading
    noise_std_m: float = 0.0  # Gaussian range noise [m]; 0 keeps the exact fast state path


@dataclass(frozen=True)
class RobotConfig:
    """Pioneer 3DX drive limits (Stage's pioneer.inc)."""

    max_speed_mps: float = 0.5
    max_turn_rate_degps: float = 90.0


@dataclass(frozen=True)
class EncoderConfig:
    """The paper's state: each region's minimum range as LOW / GOOD / HIGH around the desired distance."""

    region_bounds_deg: tuple[float, ...] = (-45.0, -15.0, 15.0, 75.0, 135.0)  # from the heading, CCW
    reward_region: int = 4  # 1-based, as the paper numbers them; the region kept at distance_m
    distance_m: float = 0.75  # delta_w
    tolerance_m: float = 0.25  # epsilon_w: GOOD is [delta_w - epsilon_w, delta_w + epsilon_w]
    # Ours, not the paper's (issue 15): transducers of the Pioneer 3DX's sonar ring (Stage's p3dx_sonar
    # order, 0-15; 6 is the front one at -50 deg, 7 at -90 deg) read as one more region, NEAR when any
    # reads below sonar_near_m, else CLEAR: twice the states. None: no sonar, the paper's states.
    sonar: tuple[int, ...] | None = None
    sonar_near_m: float | None = None  # [m] from the transducer; None: SONAR_NEAR_M with a sonar
    # Ours (issue 15): hysteresis. Once NEAR, the region stays NEAR until every transducer reads above
    # this [m] (> sonar_near_m); an episode starts from the plain threshold. None: no hysteresis.
    sonar_clear_m: float | None = None

    @property
    def sonar_near(self) -> float:
        """The sonar region's near threshold [m]."""
        return SONAR_NEAR_M if self.sonar_near_m is None else self.sonar_near_m


@dataclass(frozen=True)
class ActionsConfig:
    """Forward, turn left, turn right. The paper gives no speeds: these are ours, Pioneer-like.

    ``extra_mps`` and ``extra_degps`` (ours, a departure from the paper; unset: none) add actions after the
    three, action 3 + i driving ``extra_mps[i]`` [m/s] forward while turning ``extra_degps[i]`` [deg/s]
    counter-clockwise (left; negative: right), e.g. a wide left arc that sweeps back to a lost wall. Eq. 3
    counts them as turns (``task/reward.py``); the hand-written rule never takes them.
    """

    forward_mps: float = 0.3
    turn_mps: float = 0.05  # the turns' "very minor forward component"
    turn_degps: float = 40.0
    extra_mps: tuple[float, ...] | None = None  # forward speed [m/s] of each extra action
    extra_degps: tuple[float, ...] | None = None  # turn rate [deg/s] of each, counter-clockwise positive

    @property
    def n_actions(self) -> int:
        """Forward, left, right and the extra actions."""
        return 3 + len(self.extra_mps or ())


@dataclass(frozen=True)
class RewardConfig:
    """Eq. 3 of the paper; first matching row wins. ``no_turn_reward`` is its future-work variant."""

    variant: str = "paper"  # "paper" or "no_turn_reward" (a turn in the GOOD band earns 0, not 0.25)
    stall: float = -10.0
    low: float = -1.0  # any region LOW
    good_forward: float = 2.0  # reward region GOOD and the action was forward
    good: float = 0.25  # reward region GOOD
    left_region: float = -1.0  # reward region was GOOD and is not now


ALGORITHMS = (
    "sarsa_lambda",  # the paper's
    "true_online_sarsa",
    "q_learning",
    "watkins_q",
    "expected_sarsa",
    "hand_written",  # a fixed rule on the same states, not learning: the reference line
)
TRACE_KINDS = ("replacing", "accumulating", "dutch")


@dataclass(frozen=True)
class AgentConfig:
    """The learner; the defaults are the paper's tabular Sarsa(lambda) with Table I's values."""

    algorithm: str = "sarsa_lambda"  # one of ALGORITHMS
    alpha: float = 0.1
    gamma: float = 0.1
    lam: float = 0.9  # ignored by the one-step q_learning and expected_sarsa
    trace: str = "replacing"  # one of TRACE_KINDS; sarsa_lambda and watkins_q only
    epsilon_decay: float = 0.999  # epsilon is multiplied by this at the end of every episode


@dataclass(frozen=True)
class EpisodeConfig:
    """Timing and the rules that end an episode."""

    cycle_s: float = 0.05  # one robot.Read() cycle at 20 Hz
    cycles_per_state: int = 5  # a state lasts 5 cycles (0.25 s); the action is held for them
    lost_wall_s: float = 5.0  # "wandering away from the wall": the reward region reads HIGH this long
    start_distance_m: float = 0.75  # starts are this far from a wall, the wall on the left
    start_tolerance_m: float = 0.05


START_KINDS = ("sampled", "failure_replay")


@dataclass(frozen=True)
class StageConfig:
    """One stage of the curriculum.

    ``world = "generated:SEEDS"`` (seeds as for ``--seeds``: ``0-99``, ``0,3,7``) trains on the floor-plan
    generator's buildings, a map per ``episodes / len(SEEDS)`` episodes: validation turns the stage into one
    stage per map, named ``NAME:SEED``, each with the same settings (a failure-replay stage probes each map
    on entering it). Generator seeds from 1000000 up are the test set and refused.

    ``starts = "failure_replay"`` is the paper's future-work idea: when a learner enters the stage, its
    greedy policy runs ``replay_probes`` probe episodes (at most ``replay_probe_s`` each) from sampled
    starts in the stage's world, and the pose ``replay_before_s`` before each stall or wall loss becomes
    a start pose; the stage's episodes then start only from those poses (sampled when there are none).
    """

    name: str = "small_room"
    world: str = "small_room"  # built-in name, Stage world file, map_server YAML or generated:SEEDS
    episodes: int = 600
    epsilon: float = 0.1  # at the stage's start; 0 = greedy
    max_episode_s: float = 60.0  # simulated time cap of one episode (truncation)
    starts: str = "sampled"  # "sampled" (the start sampler) or "failure_replay"
    replay_probes: int = 20  # greedy probe episodes that look for failures (failure_replay only)
    replay_probe_s: float = 300.0  # time cap of a probe episode [s]
    replay_before_s: float = 3.0  # a replay start is the pose this long before the failure [s]
    resolution_m: float | None = (
        None  # cell size of this stage's world [m]; None: the config's, else the file's
    )


def _default_stages() -> tuple[StageConfig, ...]:
    return (
        StageConfig("small_room", "small_room", 600, 0.1, 60.0),
        StageConfig("office", "office", 48, 0.0, 1200.0),
    )


@dataclass(frozen=True)
class Config:
    """Everything one training run depends on."""

    name: str = "paper"
    seed: int = 0
    snapshot_every: int = 50  # Q is saved every this many episodes (the paper: 50) and at the end
    policy_snapshots: int | None = None  # the greedy policy: the mean of the last this many Q snapshots
    checkpoint_every_s: float = 5.0  # wall time [s] between checkpoints (also one at every Q snapshot)
    stage4_obstacle_return: bool = False  # honour `obstacle_return 0` on floorplans, as Stage 4 does
    resolution_m: float | None = None  # cell size of every world [m] (None: each world file's own)
    laser: LaserConfig = field(default_factory=LaserConfig)
    robot: RobotConfig = field(default_factory=RobotConfig)
    encoder: EncoderConfig = field(default_factory=EncoderConfig)
    actions: ActionsConfig = field(default_factory=ActionsConfig)
    reward: RewardConfig = field(default_factory=RewardConfig)
    agent: AgentConfig = field(default_factory=AgentConfig)
    episode: EpisodeConfig = field(default_factory=EpisodeConfig)
    stages: tuple[StageConfig, ...] = field(default_factory=_default_stages)

    @property
    def state_s(self) -> float:
        """Duration of one state [s]."""
        return self.episode.cycle_s * self.episode.cycles_per_state

    def world_resolution_m(self, world: str) -> float | None:
        """The cell size ``world`` is loaded at: the first stage naming it that sets one, else the config's,
        else (None) the world file's."""
        for st in self.stages:
            if st.world == world and st.resolution_m is not None:
                return st.resolution_m
        return self.resolution_m

    @property
    def policy_snapshot_count(self) -> int:
        """How many of the last Q snapshots the greedy policy averages: 1 (the final Q, the paper) unless
        ``policy_snapshots`` says more. Unset, it stays out of config.toml: older runs hash the same."""
        return 1 if self.policy_snapshots is None else self.policy_snapshots

    def at_resolution(self, resolution_m: float | None) -> Config:
        """This config with every world loaded at ``resolution_m`` (``--resolution``); None: unchanged."""
        if resolution_m is None:
            return self
        stages = tuple(dataclasses.replace(st, resolution_m=None) for st in self.stages)
        return validate(dataclasses.replace(self, resolution_m=resolution_m, stages=stages))


# --- validation --------------------------------------------------------------------------------------


def _check(ok: bool, key: str, message: str) -> None:
    if not ok:
        raise WallfollowError(message, key)


# Bounds of what is legal but meaningless beyond them (or makes a run allocate without bound).
MAX_EPISODES = 1_000_000  # episodes of one curriculum (the paper's: 648)
MAX_EPISODE_S = 86_400.0  # simulated time cap of one episode or probe: a day
MAX_SPEED_MPS = 10.0  # robot.max_speed_mps (a Pioneer: 0.5); a cycle's collision sub-steps grow with it
MAX_TURN_RATE_DEGPS = 1080.0  # robot.max_turn_rate_degps: three turns a second (a Pioneer: 90)
MAX_LASER_RANGE_M = 1000.0
MAX_BEAMS = 100_000
MAX_EXTRA_ACTIONS = 6  # actions.extra_mps: a tabular learner's table grows with every one
MAX_ACTIONS = 3 + MAX_EXTRA_ACTIONS  # columns of a Q table
MAX_POLICY_SNAPSHOTS = 1_000  # Q snapshots one greedy policy averages (all held in memory at once)
NAME_PATTERN = re.compile(r"[A-Za-z0-9][A-Za-z0-9._+-]{0,63}")  # one path component of safe characters


def _range(value: float, lo: float, hi: float, key: str, open_lo: bool = False, unit: str = "") -> None:
    """``value`` in [lo, hi] ((lo, hi] with ``open_lo``), or an error naming ``key`` and the range."""
    ok = (lo < value if open_lo else lo <= value) and value <= hi
    shown = f"{value:,}" if isinstance(value, int) else f"{value:g}"
    _check(ok, key, f"must be in {'(' if open_lo else '['}{lo:g}, {hi:g}]{unit}, got {shown}")


def _name(name: str, key: str) -> None:
    _check(
        NAME_PATTERN.fullmatch(name) is not None,
        key,
        f"must be 1-64 letters, digits, '.', '_', '+' or '-', starting with a letter or digit (it names "
        f"folders), got {name!r}",
    )


def validate(cfg: Config) -> Config:
    """Raise WallfollowError naming the key of the first out-of-range value; return ``cfg`` with every
    ``generated:SEEDS`` stage of several maps expanded into one stage per map."""
    _name(cfg.name, "name")
    _validate_agent(cfg.agent, cfg.encoder)
    _validate_episode(cfg.episode)
    _validate_encoder(cfg.encoder)
    _validate_body(cfg)
    _check(cfg.snapshot_every >= 1, "snapshot_every", "must be >= 1")
    _range(cfg.policy_snapshot_count, 1, MAX_POLICY_SNAPSHOTS, "policy_snapshots")
    every_s = cfg.checkpoint_every_s
    _check(every_s > 0, "checkpoint_every_s", f"must be positive, got {every_s}")
    _check(cfg.seed >= 0, "seed", f"must be >= 0, got {cfg.seed}")
    _check_resolution(cfg.resolution_m, "resolution_m")
    _check(len(cfg.stages) >= 1, "stages", "at least one stage")
    for i, st in enumerate(cfg.stages):
        _validate_stage(st, f"stages.{i}", cfg.state_s)
    total = sum(st.episodes for st in cfg.stages)
    _check(
        total <= MAX_EPISODES, "stages", f"{total:,} episodes in all, more than the limit of {MAX_EPISODES:,}"
    )
    return _expand_generated(cfg)


def _validate_agent(a: AgentConfig, enc: EncoderConfig) -> None:
    known = ", ".join(ALGORITHMS)
    _check(a.algorithm in ALGORITHMS, "agent.algorithm", f"must be one of {known}, got {a.algorithm!r}")
    _check(
        a.algorithm != "hand_written" or (len(enc.region_bounds_deg) == 5 and enc.reward_region == 4),
        "agent.algorithm",
        "hand_written is a rule for the paper's four regions, R4 the reward region; pick another algorithm",
    )
    _range(a.alpha, 0, 1, "agent.alpha", open_lo=True)
    _range(a.gamma, 0, 1, "agent.gamma")
    _range(a.lam, 0, 1, "agent.lam")
    _check(a.trace in TRACE_KINDS, "agent.trace", f"must be one of {', '.join(TRACE_KINDS)}, got {a.trace!r}")
    _range(a.epsilon_decay, 0, 1, "agent.epsilon_decay", open_lo=True)


def _validate_episode(e: EpisodeConfig) -> None:
    _range(e.cycle_s, 0.001, 1.0, "episode.cycle_s", unit=" s")  # Stage: 0.1 s by default, the paper 0.05
    _range(e.cycles_per_state, 1, 100, "episode.cycles_per_state")
    state_s = e.cycle_s * e.cycles_per_state
    _check(state_s <= 5.0, "episode.cycles_per_state", f"a state of {state_s:g} s is longer than 5 s")
    _range(e.lost_wall_s, state_s, MAX_EPISODE_S, "episode.lost_wall_s", unit=" s (at least one state)")
    _check(e.start_distance_m > 0, "episode.start_distance_m", "must be positive")
    _check(e.start_tolerance_m > 0, "episode.start_tolerance_m", "must be positive")


def _validate_encoder(enc: EncoderConfig) -> None:
    b = enc.region_bounds_deg
    _check(
        len(b) >= 2 and all(b[i] < b[i + 1] for i in range(len(b) - 1)),
        "encoder.region_bounds_deg",
        f"must be at least two increasing angles, got {list(b)}",
    )
    _check(len(b) - 1 <= 8, "encoder.region_bounds_deg", "at most 8 regions (3^8 states)")
    _check(
        1 <= enc.reward_region <= len(b) - 1,
        "encoder.reward_region",
        f"must be a region number 1..{len(b) - 1}, got {enc.reward_region}",
    )
    _range(enc.distance_m, 0, MAX_LASER_RANGE_M, "encoder.distance_m", open_lo=True, unit=" m")
    _validate_sonar(enc)
    _check(
        0 < enc.tolerance_m < enc.distance_m,
        "encoder.tolerance_m",
        f"must be in (0, distance_m = {enc.distance_m:g}) (else GOOD or LOW never occurs), "
        f"got {enc.tolerance_m:g}",
    )


def _validate_sonar(enc: EncoderConfig) -> None:
    if enc.sonar is None:
        for key, value in (("sonar_near_m", enc.sonar_near_m), ("sonar_clear_m", enc.sonar_clear_m)):
            _check(value is None, f"encoder.{key}", "set encoder.sonar too (which transducers)")
        return
    n = len(P3DX_SONAR_POSES)
    t = list(enc.sonar)
    _check(len(t) >= 1, "encoder.sonar", "name at least one transducer (0-15), or leave it out for none")
    _check(all(0 <= i < n for i in t), "encoder.sonar", f"transducers are 0-{n - 1} (p3dx_sonar), got {t}")
    _check(len(set(t)) == len(t), "encoder.sonar", f"transducers must be distinct, got {t}")
    lo, hi = P3DX_SONAR_MIN_RANGE_M, P3DX_SONAR_MAX_RANGE_M
    _check(
        lo < enc.sonar_near < hi or enc.sonar_near == hi,
        "encoder.sonar_near_m",
        f"must be in ({lo:g}, {hi:g}] m, the sonar's range, got {enc.sonar_near:g}",
    )
    if enc.sonar_clear_m is not None:
        above = " m: above encoder.sonar_near_m, within the sonar's range (or left out: no hysteresis)"
        _range(enc.sonar_clear_m, enc.sonar_near, hi, "encoder.sonar_clear_m", open_lo=True, unit=above)


def _validate_body(cfg: Config) -> None:
    """The reward, the robot's limits, the actions within them, and the laser reaching past the band."""
    variant = cfg.reward.variant
    _check(variant in ("paper", "no_turn_reward"), "reward.variant", "must be 'paper' or 'no_turn_reward'")
    robot, act = cfg.robot, cfg.actions
    _range(robot.max_speed_mps, 0, MAX_SPEED_MPS, "robot.max_speed_mps", open_lo=True, unit=" m/s")
    _range(robot.max_turn_rate_degps, 0, MAX_TURN_RATE_DEGPS, "robot.max_turn_rate_degps", open_lo=True)
    limit = " m/s (robot.max_speed_mps: faster is not a clip, it is an error)"
    _range(act.forward_mps, 0, robot.max_speed_mps, "actions.forward_mps", open_lo=True, unit=limit)
    _range(act.turn_mps, 0, robot.max_speed_mps, "actions.turn_mps", unit=limit)
    turn = " deg/s (robot.max_turn_rate_degps)"
    _range(act.turn_degps, 0, robot.max_turn_rate_degps, "actions.turn_degps", open_lo=True, unit=turn)
    _validate_extra_actions(act, robot)
    lz, enc = cfg.laser, cfg.encoder
    _range(lz.fov_deg, 0, 360, "laser.fov_deg", open_lo=True)
    _range(lz.beams, 1, MAX_BEAMS, "laser.beams")
    band_top_m = enc.distance_m + enc.tolerance_m
    _check(
        band_top_m < lz.max_range_m <= MAX_LASER_RANGE_M,
        "laser.max_range_m",
        f"must reach past the GOOD band's upper edge ({band_top_m:g} m; else HIGH never occurs) and be at "
        f"most {MAX_LASER_RANGE_M:g} m, got {lz.max_range_m:g}",
    )
    _check(lz.noise_std_m >= 0, "laser.noise_std_m", "must be >= 0")
    _check(
        lz.noise_std_m == 0 or cfg.encoder.sonar is None,
        "encoder.sonar",
        "the sonar region needs a noise-free laser (laser.noise_std_m = 0): both come from the fast path",
    )


def _validate_extra_actions(act: ActionsConfig, robot: RobotConfig) -> None:
    """Both lists or neither, as long as each other, each action within the robot's limits and moving."""
    v, w = act.extra_mps, act.extra_degps
    if v is None or w is None:
        key = "actions.extra_degps" if v is not None else "actions.extra_mps"
        together = "must be set together with actions.extra_mps and actions.extra_degps (one each)"
        _check(v is None and w is None, key, together)
        return
    many = f"must list 1 to {MAX_EXTRA_ACTIONS} speeds (or be left out: no extra action), got {len(v)}"
    _check(1 <= len(v) <= MAX_EXTRA_ACTIONS, "actions.extra_mps", many)
    one_each = f"must list one turn rate per speed of actions.extra_mps ({len(v)}), got {len(w)}"
    _check(len(w) == len(v), "actions.extra_degps", one_each)
    limit = " m/s (robot.max_speed_mps: faster is not a clip, it is an error)"
    turn = " deg/s (robot.max_turn_rate_degps, either way)"
    top = robot.max_turn_rate_degps
    for i, (mps, degps) in enumerate(zip(v, w, strict=True)):
        _range(mps, 0, robot.max_speed_mps, f"actions.extra_mps.{i}", unit=limit)
        _range(degps, -top, top, f"actions.extra_degps.{i}", unit=turn)
        still = "an action that neither drives nor turns would stand still until the time cap"
        _check(mps > 0 or degps != 0, f"actions.extra_mps.{i}", still)


def _check_resolution(resolution_m: float | None, key: str) -> None:
    if resolution_m is not None:
        _range(
            resolution_m, 0, MAX_RESOLUTION_M, key, open_lo=True, unit=" m (or left out: the world file's)"
        )


def _validate_stage(st: StageConfig, key: str, state_s: float) -> None:
    _name(st.name, f"{key}.name")
    _check(st.episodes >= 0, f"{key}.episodes", f"must be >= 0, got {st.episodes}")
    _range(st.epsilon, 0, 1, f"{key}.epsilon")
    _range(st.max_episode_s, state_s, MAX_EPISODE_S, f"{key}.max_episode_s", unit=" s (at least one state)")
    _check(bool(st.world), f"{key}.world", "must name a world")
    known = ", ".join(START_KINDS)
    _check(st.starts in START_KINDS, f"{key}.starts", f"must be one of {known}, got {st.starts!r}")
    _range(st.replay_probes, 1, 1000, f"{key}.replay_probes")
    _range(st.replay_probe_s, state_s, MAX_EPISODE_S, f"{key}.replay_probe_s", unit=" s")
    _range(st.replay_before_s, 0, MAX_EPISODE_S, f"{key}.replay_before_s", unit=" s")
    _check_resolution(st.resolution_m, f"{key}.resolution_m")
    if _generated_seeds(st, key) is not None:
        return
    try:
        resolve_world(st.world)
    except WallfollowError as exc:
        raise WallfollowError(exc.message, f"{key}.world") from None


def _generated_seeds(st: StageConfig, key: str) -> list[int] | None:
    """The generator seeds of a ``generated:SEEDS`` stage (None for any other world), checked."""
    if not st.world.startswith(GENERATED_PREFIX):
        return None
    spec = st.world[len(GENERATED_PREFIX) :]
    try:
        seeds = parse_seeds(spec)
    except WallfollowError:
        raise WallfollowError(
            f"{st.world!r}: write generated:SEEDS, e.g. generated:0-99", f"{key}.world"
        ) from None
    _check(seeds[-1] < TEST_SEED_MIN, f"{key}.world", f"seeds from {TEST_SEED_MIN} up are the test set")
    _check(
        st.episodes % len(seeds) == 0,
        f"{key}.episodes",
        f"{st.episodes} episodes do not split evenly over {len(seeds)} generated maps",
    )
    return seeds


def _expand_generated(cfg: Config) -> Config:
    """Each ``generated:SEEDS`` stage of several maps as one stage per map (a single map stays as it is)."""
    stages: list[StageConfig] = []
    for st in cfg.stages:
        seeds = _generated_seeds(st, "stages")
        if seeds is None or len(seeds) == 1:
            stages.append(st)
            continue
        each = st.episodes // len(seeds)
        stages += [
            dataclasses.replace(st, name=f"{st.name}-{s}", world=f"{GENERATED_PREFIX}{s}", episodes=each)
            for s in seeds
        ]
    return cfg if len(stages) == len(cfg.stages) else dataclasses.replace(cfg, stages=tuple(stages))


# --- TOML <-> dataclasses ------------------------------------------------------------------------------


def parse_seeds(spec: str) -> list[int]:
    """``0-99`` / ``0,3,10-19`` -> sorted distinct seeds (at most ``MAX_SEEDS``); a bad spec names itself."""
    ranges = []
    try:
        for part in spec.split(","):
            lo, _, hi = part.strip().partition("-")
            first, last = int(lo), int(hi) if hi else int(lo)
            if first < 0 or last < first:
                raise ValueError
            ranges.append((first, last))
    except ValueError:
        raise WallfollowError(f"--seeds: {spec!r} is not a list of seeds like 0-99 or 0,3,10-19") from None
    count = sum(last - first + 1 for first, last in ranges)
    if count > MAX_SEEDS:
        raise WallfollowError(
            f"--seeds: {spec!r} names {count:,} seeds, more than the limit of {MAX_SEEDS:,}"
        )
    return sorted({seed for first, last in ranges for seed in range(first, last + 1)})
