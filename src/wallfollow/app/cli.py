"""The ``wallfollow`` command line: one subcommand per task, errors as one line, never a traceback.

To add a subcommand, write ``_add_NAME(subparsers)``, which builds its parser and sets its handler with
``parser.set_defaults(handler=_run_NAME)``, and append it to ``_SUBCOMMANDS``. A handler takes the parsed
``argparse.Namespace`` and returns the exit code. Heavy imports (numba kernels, matplotlib) live inside
the handlers so that ``wallfollow --help`` stays fast.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, Any, TypeAlias

from wallfollow.errors import WallfollowError
from wallfollow.run import meta as run_meta
from wallfollow.version import __version__

if TYPE_CHECKING:
    from wallfollow.config import Config
    from wallfollow.run.checkpoint import Checkpoint
    from wallfollow.run.rundir import RunDir

Handler = Callable[[argparse.Namespace], int]
Subparsers: TypeAlias = "argparse._SubParsersAction[argparse.ArgumentParser]"

EXIT_OK = 0
EXIT_ERROR = 2  # bad input, as argparse uses for usage errors
EXIT_INTERRUPTED = 130  # 128 + SIGINT, the shell's convention (143 = 128 + SIGTERM for train)


# ---------------------------------------------------------------------------------------------------------
# world


def _add_world(subparsers: Subparsers) -> None:
    p = subparsers.add_parser(
        "world",
        help="inspect a world: extent, grid, robots, lasers, start poses, warnings",
        description="Load a built-in world or a Stage .world file and describe the map wallfollow builds.",
    )
    p.add_argument("world", metavar="NAME_OR_PATH", help="built-in world name or path to a .world file")
    p.add_argument("--json", action="store_true", help="print one JSON object instead of text")
    p.add_argument("--png", metavar="OUT", type=Path, help="draw the map and robots to this PNG file")
    p.add_argument(
        "--stage4-obstacle-return",
        action="store_true",
        help="honour 'obstacle_return 0' on floorplans as Stage 4 does (robots pass through walls)",
    )
    p.set_defaults(handler=_run_world)


def _run_world(args: argparse.Namespace) -> int:
    from wallfollow.app.worldinfo import draw_world_png, format_world_info, world_info
    from wallfollow.sim.maps import load_map

    loaded = load_map(args.world, stage4_obstacle_return=args.stage4_obstacle_return)
    info = world_info(loaded)
    if args.png is not None:
        draw_world_png(loaded, args.png)
    if args.json:
        print(json.dumps(info, indent=2))
    else:
        print(format_world_info(info))
        if args.png is not None:
            print(f"wrote        {args.png}")
    return EXIT_OK


# ---------------------------------------------------------------------------------------------------------
# generate


def _add_generate(subparsers: Subparsers) -> None:
    p = subparsers.add_parser(
        "generate",
        help="write procedurally generated floor plans as Stage worlds",
        description="Generate buildings (rooms on corridors, 0.8-1.6 m doors, thin partitions, wall ends, "
        "pillars, alcoves, furniture) from seeds; each is DIR/gen-SEED.world, .png and .doors.json.",
    )
    which = p.add_mutually_exclusive_group()
    which.add_argument(
        "--seeds", default="0", metavar="SPEC", help="generator seeds: 0-9 or 0,3,7 (default 0)"
    )
    which.add_argument("--test-set", action="store_true", help="the fixed test set (seeds 1000000-1000009)")
    p.add_argument(
        "--out", type=Path, default=Path("runs") / "maps", help="output directory (default runs/maps)"
    )
    p.set_defaults(handler=_run_generate)


def _run_generate(args: argparse.Namespace) -> int:
    import numpy as np

    from wallfollow.config import parse_seeds
    from wallfollow.experiments.testset import write_test_set
    from wallfollow.sim.floorplan import generate
    from wallfollow.sim.floorplan_io import write_floorplan

    if args.test_set:
        paths = write_test_set(args.out)
    else:
        seeds = parse_seeds(args.seeds)
        paths = [write_floorplan(generate(np.random.default_rng(s)), args.out, f"gen-{s}") for s in seeds]
    for path in paths:
        print(path)
    return EXIT_OK


# ---------------------------------------------------------------------------------------------------------
# bench


def _add_bench(subparsers: Subparsers) -> None:
    p = subparsers.add_parser(
        "bench",
        help="benchmark the simulator and learning: scans, states and learners per second",
        description="Time the simulator's kernels on the built-in office and hospital worlds, then N "
        "learners training in lockstep (learnersN_realtime_factor: simulated seconds per wall second per "
        "learner), all on one core.",
    )
    p.add_argument("--json", action="store_true", help="print one JSON object instead of a table")
    p.add_argument(
        "--rounds", type=_positive_int, default=5, help="rounds per measurement (median; default 5)"
    )
    p.add_argument("--seed", type=int, default=0, help="seed of the random poses and commands (default 0)")
    p.add_argument(
        "--n-poses", type=_positive_int, default=1000, help="robots per batched call, N (default 1000)"
    )
    p.add_argument(
        "--duration-s",
        type=_positive_float,
        default=0.4,
        help="seconds per measurement per round (default 0.4)",
    )
    p.add_argument(
        "--learners", type=_positive_int, default=1000, help="learners trained in lockstep (default 1000)"
    )
    p.add_argument(
        "--learning-rounds", type=_positive_int, default=3, help="rounds of the learning bench (default 3)"
    )
    p.set_defaults(handler=_run_bench)


def _run_bench(args: argparse.Namespace) -> int:
    from wallfollow.app.bench import format_bench, run_bench
    from wallfollow.app.bench_learning import run_learning_bench

    result = run_bench(rounds=args.rounds, seed=args.seed, n_poses=args.n_poses, duration_s=args.duration_s)
    learning = run_learning_bench(args.learners, args.learning_rounds)
    result.update({k: v for k, v in learning.items() if k.startswith("learners")})
    result["meta"]["learning"] = {k: v for k, v in learning.items() if not k.startswith("learners")}
    print(json.dumps(result, indent=2) if args.json else format_bench(result))
    return EXIT_OK


def _positive_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not an integer: {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be at least 1, got {value}")
    return value


def _positive_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
    if not (value > 0 and math.isfinite(value)):
        raise argparse.ArgumentTypeError(f"must be a positive number, got {text}")
    return value


# ---------------------------------------------------------------------------------------------------------
# train


def _add_train(subparsers: Subparsers) -> None:
    p = subparsers.add_parser(
        "train",
        help="train a wall follower (Sarsa(lambda) by default) through a config's curriculum into a run dir",
        description="Train a learner through every stage of a config (the paper's: small room, office); "
        "with --seeds, one learner per seed in lockstep, each into OUT/seed-N/ and each byte-identical to "
        "training that seed alone. Ctrl-C or SIGTERM stops after the current episode with a checkpoint; "
        "--resume continues a stopped or killed run (or every seed-N/ of a --seeds run) and ends with the "
        "same files as an uninterrupted run.",
    )
    p.add_argument("--config", default=None, help="built-in config (paper, robust) or a TOML file")
    seeds = p.add_mutually_exclusive_group()
    seeds.add_argument("--seed", type=int, default=None, help="the run's seed (default: the config's)")
    seeds.add_argument(
        "--seeds", default=None, metavar="SPEC", help="many seeds in lockstep, e.g. 0-99 or 0,3,10-19"
    )
    p.add_argument(
        "--out",
        type=Path,
        default=None,
        help="run directory (default runs/CONFIG-seedN or runs/CONFIG-seeds)",
    )
    p.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="override any config key, e.g. --set agent.gamma=0.9 --set stages.0.episodes=100",
    )
    p.add_argument("--force", action="store_true", help="replace an existing run directory")
    p.add_argument(
        "--resume", type=Path, default=None, metavar="RUN", help="continue RUN from its checkpoint.npz"
    )
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(handler=_run_train)


@dataclasses.dataclass
class _Job:
    """One learner of a ``train`` command: its config, run directory, checkpoint and metadata."""

    run: RunDir
    cfg: Config
    resume: Checkpoint | None
    meta: dict[str, Any]


def _train_jobs(args: argparse.Namespace) -> list[_Job]:
    from wallfollow.config import apply_overrides, load_config, parse_seeds
    from wallfollow.run.rundir import RunDir

    now = run_meta.now_utc()
    if args.resume is not None:
        chosen = {"--config": args.config, "--set": args.set, "--seed": args.seed, "--seeds": args.seeds,
                  "--out": args.out, "--force": args.force}  # fmt: skip
        given = [flag for flag, v in chosen.items() if v not in (None, [], False)]
        if given:
            raise WallfollowError(f"--resume continues the run's own config.toml; drop {', '.join(given)}")
        root = Path(args.resume)
        many = not (root / "config.toml").exists() and sorted(root.glob("seed-*/config.toml"))
        jobs = [_Job(*_open_resumable(p.parent)) for p in many] if many else [_Job(*_open_resumable(root))]
        for job in jobs:
            job.meta.setdefault("resumed", []).append(now)
        return jobs
    base = apply_overrides(load_config(args.config if args.config is not None else "paper"), args.set)
    seeds = (
        parse_seeds(args.seeds) if args.seeds is not None else [base.seed if args.seed is None else args.seed]
    )
    cfgs = [apply_overrides(base, [f"seed={seed}"]) for seed in seeds]
    if args.seeds is None:
        outs = [args.out if args.out is not None else Path("runs") / f"{base.name}-seed{seeds[0]}"]
    else:
        root = args.out if args.out is not None else Path("runs") / f"{base.name}-seeds"
        outs = [root / f"seed-{seed}" for seed in seeds]
        existing = [o for o in outs if o.exists()]
        if existing and not args.force:  # before any directory is created: refuse as a whole
            raise WallfollowError("run directory exists; use --force to replace it", str(existing[0]))
    jobs = []
    for cfg, out in zip(cfgs, outs, strict=True):
        meta = run_meta.started(cfg, "train", seeds if len(cfgs) > 1 else ())
        jobs.append(_Job(RunDir.create(out, force=args.force, cfg=cfg, meta=meta), cfg, None, meta))
    return jobs


def _run_train(args: argparse.Namespace) -> int:
    import signal

    from tqdm import tqdm

    from wallfollow.run.train import EpisodeLog, train_many

    jobs = _train_jobs(args)
    totals = [sum(st.episodes for st in job.cfg.stages) for job in jobs]
    done = [0 if job.resume is None else job.resume.episodes_done for job in jobs]
    if args.resume is not None:  # finished runs have nothing left to do
        jobs = [job for job, t, d in zip(jobs, totals, done, strict=True) if d < t]
        if not jobs:
            print(f"{args.resume} is already finished; nothing to resume")
            return EXIT_OK
    for job in jobs:
        job.run.write_meta(job.meta)
    total, initial = sum(totals), sum(done)
    returns: list[float] = []
    bar_opts: dict[str, Any] = {"unit": "ep", "disable": args.quiet, "file": sys.stderr, "mininterval": 0.5}
    stop_signal: list[int] = []  # the signal that asked to stop, set by the handler, read between episodes
    handlers = {sig: signal.signal(sig, lambda signum, _f: stop_signal.append(signum))
                for sig in (signal.SIGINT, signal.SIGTERM)}  # fmt: skip
    states = [0 if job.resume is None else job.resume.states for job in jobs]
    try:
        with tqdm(total=total, initial=initial, **bar_opts) as bar:
            t0 = time.perf_counter()

            def progress(i: int, log: EpisodeLog, learner_states: int) -> None:
                returns.append(log.ret)
                states[i] = learner_states
                recent = returns[-20 * len(jobs) :]
                rate = sum(states) / max(time.perf_counter() - t0, 1e-9)
                bar.set_postfix_str(
                    f"{log.stage} states/s={rate:,.0f} return~{sum(recent) / len(recent):.1f}", refresh=False
                )
                bar.update(1)

            results = train_many(
                [j.cfg for j in jobs], [j.run for j in jobs], progress, lambda: bool(stop_signal),
                [j.resume for j in jobs],
            )  # fmt: skip
    finally:
        for sig, old in handlers.items():
            signal.signal(sig, old)
    for job, result in zip(jobs, results, strict=True):
        meta = run_meta.finished(
            job.meta, len(result.episodes), result.states, result.wall_s, result.sim_s, result.stopped
        )
        job.run.write_meta(meta)
    if any(r.stopped for r in results):
        name = signal.Signals(stop_signal[0]).name
        where = jobs[0].run.path if len(jobs) == 1 else jobs[0].run.path.parent
        print(
            f"wallfollow: stopped by {name} after {sum(len(r.episodes) for r in results)} of {total} "
            f"episodes, checkpoint saved; continue with: wallfollow train --resume {where}",
            file=sys.stderr,
        )
        return 128 + stop_signal[0]
    wall_s = max(max(r.wall_s for r in results), 1e-9)
    n_states, sim_s = sum(r.states for r in results), sum(r.sim_s for r in results)
    many = len(jobs) > 1
    out = f"{jobs[0].run.path.parent}/seed-*" if many else str(jobs[0].run.path)
    print(
        f"trained {sum(len(r.episodes) for r in results)} episodes, {n_states:,} states"
        f"{f' by {len(jobs)} learners' if many else ''} in {wall_s:.1f} s: "
        f"{n_states / wall_s:,.0f} states/s, {sim_s / 3600:.2f} simulated hours, "
        f"{sim_s / len(jobs) / wall_s:,.0f}x real time"
        f"{' per learner' if many else ''} -> {out}"
    )
    return EXIT_OK


def _open_resumable(path: Path) -> tuple[RunDir, Config, Checkpoint | None, dict[str, Any]]:
    """(run, config, checkpoint or None, meta) of a run directory to resume, everything validated."""
    from wallfollow.config import load_config
    from wallfollow.run.checkpoint import check_episodes_file, load_checkpoint
    from wallfollow.run.rundir import RunDir
    from wallfollow.task.encoding import StateEncoder

    run = RunDir(path)
    if not run.path.is_dir():
        raise WallfollowError("no such run directory to resume", str(run.path))
    if not run.config_path.is_file():
        raise WallfollowError("not a run directory (no config.toml)", str(run.path))
    cfg = load_config(run.config_path)
    ck = None
    if run.checkpoint_path.exists():
        ck = load_checkpoint(run.checkpoint_path, cfg, StateEncoder(cfg.encoder).n_states)
        check_episodes_file(run, ck)
    meta: dict[str, Any] = {}
    try:
        loaded = json.loads(run.meta_path.read_text(encoding="utf-8"))
        meta = loaded if isinstance(loaded, dict) else {}
    except (OSError, ValueError):
        pass  # metadata only: started afresh rather than refusing to resume
    return run, cfg, ck, meta


# ---------------------------------------------------------------------------------------------------------
# evaluate


def _add_evaluate(subparsers: Subparsers) -> None:
    p = subparsers.add_parser(
        "evaluate",
        help="run a learned policy greedily from seeded start poses and report how each episode ended",
        description="Greedy rollouts of a run's final Q (or a Q .npz) in a world, from seeded start poses.",
    )
    p.add_argument("source", metavar="RUN_OR_NPZ", type=Path, help="a run directory or a Q snapshot .npz")
    p.add_argument("--world", required=True, metavar="NAME_OR_PATH", help="built-in world or .world file")
    p.add_argument("--episodes", type=_positive_int, default=10, help="start poses (default 10)")
    p.add_argument("--max-s", type=_positive_float, default=120.0, help="simulated seconds cap (default 120)")
    p.add_argument("--seed", type=int, default=0, help="evaluation seed (default 0), independent of training")
    p.add_argument("--config", default=None, help="config for a bare .npz (default: the run's, else paper)")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(handler=_run_evaluate)


def load_policy_source(source: Path, config: str | None) -> tuple[Any, Any, Path]:
    """(config, Q, Q path) from a run directory or a Q ``.npz``."""
    from wallfollow.config import load_config
    from wallfollow.run.rundir import RunDir, load_q

    if source.is_dir():
        run = RunDir(source)
        cfg = load_config(config if config is not None else run.config_path)
        q_path = run.final_q_path()
    else:
        cfg = load_config(config if config is not None else "paper")
        q_path = source
    q, _ = load_q(q_path)
    n_states = 3 ** (len(cfg.encoder.region_bounds_deg) - 1)
    if q.shape[0] != n_states:
        raise WallfollowError(
            f"Q has {q.shape[0]} states but the config's encoder has {n_states}", str(q_path)
        )
    return cfg, q, q_path


def _run_evaluate(args: argparse.Namespace) -> int:
    from wallfollow.agent.policy import GreedyPolicy
    from wallfollow.run.evaluate import evaluate_policy

    cfg, q, q_path = load_policy_source(args.source, args.config)
    rollouts = evaluate_policy(cfg, GreedyPolicy(q), args.world, args.episodes, args.max_s, args.seed)
    episodes = [{"sim_s": r.sim_s, "distance_m": r.distance_m, "end": r.end} for r in rollouts]
    if args.json:
        print(json.dumps({"q": str(q_path), "world": args.world, "episodes": episodes}, indent=2))
    else:
        print(f"{q_path} in {args.world}, {len(episodes)} greedy episodes of at most {args.max_s:g} s")
        for i, e in enumerate(episodes):
            print(f"  {i:3d}  {e['sim_s']:7.2f} s  {e['distance_m']:7.2f} m  {e['end']}")
    return EXIT_OK


# ---------------------------------------------------------------------------------------------------------
# view


def _add_view(subparsers: Subparsers) -> None:
    p = subparsers.add_parser(
        "view",
        help="watch a learned policy live in a pygame window, or record it to a GIF / MP4",
        description=(
            "Drive the robot greedily with a run's final Q (or a Q .npz) in a world. Keys: space pause, "
            "n / right single-step, + / - speed, b beams, r restart the episode, q / esc quit. "
            "--record writes a video headless instead. "
            "Needs the viewer extra: pip install 'wallfollow[viewer]'."
        ),
    )
    p.add_argument("source", metavar="RUN_OR_NPZ", type=Path, help="a run directory or a Q snapshot .npz")
    p.add_argument("--world", default=None, metavar="NAME_OR_PATH", help="world (default: the last stage's)")
    p.add_argument("--seed", type=int, default=0, help="seed of the start poses and tie-breaks (default 0)")
    p.add_argument("--config", default=None, help="config for a bare .npz (default: the run's, else paper)")
    p.add_argument("--max-s", type=_positive_float, default=120.0, help="episode time cap [s] (default 120)")
    p.add_argument(
        "--record", metavar="OUT", type=Path, default=None, help="write OUT.gif or OUT.mp4, no window"
    )
    p.add_argument(
        "--steps", type=_positive_int, default=None, help="policy steps to record or watch (default: --max-s)"
    )
    p.set_defaults(handler=_run_view)


def _run_view(args: argparse.Namespace) -> int:
    from wallfollow.app.viewer import Viewer, record, run_window

    cfg, q, q_path = load_policy_source(args.source, args.config)
    world = args.world if args.world is not None else cfg.stages[-1].world
    viewer = Viewer(cfg, q, world, args.seed, args.max_s)
    if args.record is not None:
        steps = args.steps if args.steps is not None else max(1, round(args.max_s / cfg.state_s))
        frames = record(viewer, args.record, steps)
        print(f"wrote {args.record}: {frames} frames of {q_path} in {world}")
        return EXIT_OK
    run_window(viewer, args.steps)
    return EXIT_OK


# ---------------------------------------------------------------------------------------------------------
# plot


def _add_plot(subparsers: Subparsers) -> None:
    p = subparsers.add_parser(
        "plot",
        help="draw a run's figures: learning curve, value function per snapshot, evaluated trajectories",
        description="Write RUN/figures/*.png (or --out DIR) from a run directory's episodes.csv, q/*.npz "
        "and eval/*.npz (written by `wallfollow reproduce`).",
    )
    p.add_argument("run", metavar="RUN", type=Path, help="a run directory")
    p.add_argument("--out", type=Path, default=None, help="folder for the PNGs (default RUN/figures)")
    p.set_defaults(handler=_run_plot)


def _run_plot(args: argparse.Namespace) -> int:
    from wallfollow.experiments.plots import plot_run

    if not (args.run / "config.toml").is_file():
        raise WallfollowError("not a run directory (no config.toml)", str(args.run))
    for path in plot_run(args.run, args.out):
        print(f"wrote {path}")
    return EXIT_OK


# ---------------------------------------------------------------------------------------------------------
# reproduce


def _add_reproduce(subparsers: Subparsers) -> None:
    p = subparsers.add_parser(
        "reproduce",
        help="the paper's protocol end to end for N seeds and both configs: train, evaluate, report",
        description="Train the paper and robust configs for N seeds each (in parallel), evaluate the "
        "snapshots after stage 1 and stage 2 in small_room, office and hospital, and write DIR/report.md "
        "with the metrics (mean ± 95% CI over seeds), the figures and a verdict per paper claim.",
    )
    p.add_argument("--seeds", type=_positive_int, default=10, help="training seeds per config (default 10)")
    p.add_argument("--out", type=Path, default=Path("runs/reproduce"), help="output folder")
    p.add_argument("--jobs", type=_positive_int, default=None, help="processes (default: CPU count)")
    p.add_argument("--configs", default="paper,robust", help="comma-separated configs (default both)")
    p.add_argument(
        "--set", action="append", default=[], metavar="KEY=VALUE", help="config override for every config"
    )
    p.add_argument("--starts", type=_positive_int, default=10, help="evaluation start poses, K (default 10)")
    p.add_argument("--eval-seed", type=int, default=0, help="evaluation seed (default 0)")
    p.add_argument("--cap-small-room", type=_positive_float, default=120.0, help="eval cap [s] (120)")
    p.add_argument("--cap-office", type=_positive_float, default=300.0, help="eval cap [s] (300)")
    p.add_argument("--cap-hospital", type=_positive_float, default=300.0, help="eval cap [s] (300)")
    p.add_argument(
        "--beyond",
        nargs="?",
        const="all",
        default=None,
        metavar="IDEAS",
        help="also run the future-work sweeps (all, or comma-separated: regions, no_turn_reward, "
        "failure_replay, gamma_lambda, algorithms) and add 'Beyond the paper' to the report",
    )
    p.add_argument(
        "--beyond-seeds",
        type=_positive_int,
        default=None,
        help="seeds of each sweep (default: the file's, 20)",
    )
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(handler=_run_reproduce)


def _run_reproduce(args: argparse.Namespace) -> int:
    from wallfollow.experiments.beyond import IDEAS
    from wallfollow.experiments.reproduce import EvalSpec, reproduce

    caps = {"small_room": args.cap_small_room, "office": args.cap_office, "hospital": args.cap_hospital}
    configs = [c.strip() for c in args.configs.split(",") if c.strip()]
    beyond: list[str] = []
    if args.beyond is not None:
        beyond = (
            [i.sweep for i in IDEAS] if args.beyond == "all" else [b.strip() for b in args.beyond.split(",")]
        )
    t0 = time.perf_counter()
    report = reproduce(
        args.out,
        args.seeds,
        args.jobs,
        args.set,
        EvalSpec(args.starts, caps, args.eval_seed),
        configs,
        show_progress=not args.quiet,
        beyond=beyond,
        beyond_seeds=args.beyond_seeds,
    )
    print(f"wrote {report} in {time.perf_counter() - t0:.0f} s")
    return EXIT_OK


# ---------------------------------------------------------------------------------------------------------
# sweep


def _add_sweep(subparsers: Subparsers) -> None:
    p = subparsers.add_parser(
        "sweep",
        help="a grid of config variants x seeds on a process pool or Ray: one table with 95%% CIs",
        description="Train every (base config, variant) of SWEEP.toml for its seeds (in lockstep), evaluate "
        "each final Q in the sweep's worlds, and write OUT/sweep.md, OUT/sweep.json and OUT/figures/: every "
        "metric as mean ± 95% CI over seeds. Seeds already done with the same config are not run again.",
    )
    p.add_argument("sweep", metavar="SWEEP.toml", type=Path, help="the sweep file (see README, Sweeps)")
    p.add_argument("--out", type=Path, default=None, help="output folder (default runs/sweeps/NAME)")
    p.add_argument(
        "--backend",
        choices=("local", "ray"),
        default="local",
        help="local process pool (default) or Ray (RAY_ADDRESS when set, else a local Ray)",
    )
    p.add_argument(
        "--jobs", type=_positive_int, default=None, help="processes / Ray CPUs (default: CPU count)"
    )
    p.add_argument(
        "--force", action="store_true", help="rerun seeds whose result.json was made with another config"
    )
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(handler=_run_sweep)


def _run_sweep(args: argparse.Namespace) -> int:
    from wallfollow.experiments.sweep import load_sweep, run_sweep

    sweep = load_sweep(args.sweep)
    out = args.out if args.out is not None else Path("runs") / "sweeps" / sweep.name
    result = run_sweep(sweep, out, args.backend, args.jobs, show_progress=not args.quiet, force=args.force)
    if not args.quiet:
        print(f"{result.trained} seeds trained, {result.skipped} already done", file=sys.stderr)
    print(f"wrote {result.report_path}")
    return EXIT_OK


# ---------------------------------------------------------------------------------------------------------
# entry point

_SUBCOMMANDS: list[Callable[[Subparsers], None]] = [
    _add_world,
    _add_generate,
    _add_bench,
    _add_train,
    _add_evaluate,
    _add_view,
    _add_plot,
    _add_reproduce,
    _add_sweep,
]


def build_parser() -> argparse.ArgumentParser:
    """The top-level parser with every subcommand."""
    parser = argparse.ArgumentParser(
        prog="wallfollow",
        description="Hoare's Sarsa(λ) wall follower, reproduced on a fast Stage-compatible simulator.",
    )
    parser.add_argument("--version", action="version", version=f"%(prog)s {__version__}")
    subparsers = parser.add_subparsers(dest="command", metavar="COMMAND", title="commands")
    for add in _SUBCOMMANDS:
        add(subparsers)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Run the command line; returns the exit code (0 ok, 2 bad input, 130 interrupted)."""
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # --help, --version, usage errors: argparse has printed its message
        return exc.code if isinstance(exc.code, int) else EXIT_ERROR
    handler: Handler | None = getattr(args, "handler", None)
    if handler is None:
        parser.print_help(sys.stderr)
        return EXIT_ERROR
    try:
        return handler(args)
    except WallfollowError as exc:
        print(f"wallfollow: error: {' '.join(str(exc).splitlines())}", file=sys.stderr)
        return EXIT_ERROR
    except KeyboardInterrupt:
        print("wallfollow: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED


if __name__ == "__main__":
    raise SystemExit(main())
