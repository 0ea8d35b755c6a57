"""``wallfollow reproduce``: the paper's protocol end to end for many seeds and any number of configs
(``paper``, ``robust`` and ``generalist`` by default), beside the hand-written rule, in one report.

Each config's seeds train in lockstep, in blocks of seeds that run side by side (one trial each,
``trial.py``, on ``runner.py``'s pool; one block a config with ``--beyond``, whose sweeps fill the pool),
into ``OUT/CONFIG/seed-N/`` (Q snapshots every ``snapshot_every`` episodes); then every seed's greedy
policy runs from K seeded start poses:

* after stage 1 (600 episodes for the paper): small_room (Fig. 2) and office (Fig. 4);
* after the last stage (648 for the paper): office (Fig. 5), hospital (Fig. 6), and small_room for the
  clean-follower test; with ``policy_snapshots`` the policy there is the mean of the last snapshots.

The hand-written rule (``agent/hand_written.py``: no learning, so one seed says all) runs on
``robust``'s body in the same three worlds from the same starts, into ``OUT/hand_written/seed-0/``, as
the line the learners are measured against.

Each evaluation writes ``eval/EPISODE-WORLD.json`` (metrics) and ``.npz`` (trajectories) in the run.
Each trial is a pure function of its inputs and lockstep training is byte-identical to training alone, so
the results do not depend on ``--jobs``. The report (``OUT/report.md``, ``reproduce_report.py``) and
figures (``OUT/figures/``) are built from those files.
"""

from __future__ import annotations

import dataclasses
import os
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from wallfollow.config import Config, validate
from wallfollow.config_io import apply_overrides, load_config
from wallfollow.errors import WallfollowError
from wallfollow.experiments.beyond import IDEA_NAMES, beyond_section, run_beyond
from wallfollow.experiments.reproduce_report import RULE, Configs, write_report
from wallfollow.experiments.runner import Report, progress_bar, run_all
from wallfollow.experiments.sweep import ExtraWork
from wallfollow.experiments.trial import UNITS, EvalPoint, TrialSpec, run_trial
from wallfollow.run.folders import create_staged

CONFIGS = ("paper", "robust", "generalist")
RULE_BODY = "robust"  # the config whose laser, robot, actions and episode rules the hand-written rule uses
DEFAULT_CAPS_S = {"small_room": 120.0, "office": 300.0, "hospital": 300.0}
STAGE_1_WORLDS = ("small_room", "office")  # Figs. 2 and 4
FINAL_WORLDS = ("small_room", "office", "hospital")  # the clean-follower test, Figs. 5 and 6


@dataclass(frozen=True)
class EvalSpec:
    """How each snapshot is evaluated."""

    starts: int = 10
    caps_s: dict[str, float] = field(default_factory=lambda: dict(DEFAULT_CAPS_S))
    seed: int = 0  # evaluation seed: the same start poses for every training seed


@dataclass(frozen=True)
class ConfigTrial:
    """A trial of one of reproduce's configs (by its name in the report)."""

    config: str
    trial: TrialSpec


def resolve_config(name: str, overrides: Sequence[str], seed: int) -> Config:
    return apply_overrides(load_config(name), [*overrides, f"seed={seed}"])


def resolve_configs(sources: Sequence[str], overrides: Sequence[str]) -> dict[str, tuple[Config, str]]:
    """Each of ``sources`` (a built-in config or a TOML file) with ``overrides``, by its config's name
    (which names its folder and its section of the report): ``{name: (config, source)}``."""
    if not sources:
        raise WallfollowError("--configs: name at least one config (built-in or a TOML file)")
    out: dict[str, tuple[Config, str]] = {}
    for source in sources:
        cfg = resolve_config(source, overrides, 0)
        if cfg.name in out or cfg.name == RULE:
            taken = "the hand-written rule's" if cfg.name == RULE else f"that of {out[cfg.name][1]!r}"
            raise WallfollowError(
                f"--configs: {source!r} is named {cfg.name!r}, {taken}; give each config its own `name`"
            )
        check_plan(cfg)
        out[cfg.name] = (cfg, source)
    return out


def rule_config(overrides: Sequence[str]) -> Config:
    """The hand-written rule on ``robust``'s body with ``overrides``: nothing to train."""
    body = resolve_config(RULE_BODY, overrides, 0)
    cfg = dataclasses.replace(
        body,
        name=RULE,
        agent=dataclasses.replace(body.agent, algorithm="hand_written"),
        stages=tuple(dataclasses.replace(st, episodes=0) for st in body.stages),
    )
    try:
        return validate(cfg)
    except WallfollowError as exc:
        raise WallfollowError(
            f"the hand-written rule cannot run with these overrides ({exc}); add --no-rule"
        ) from None


def eval_plan(cfg: Config) -> list[tuple[int, str]]:
    """(snapshot episode, world) of every evaluation of a trial: after stage 1 and after the last."""
    first = cfg.stages[0].episodes
    total = sum(s.episodes for s in cfg.stages)
    if cfg.agent.algorithm == "hand_written" and total == 0:  # the rule: its one table
        return [(0, world) for world in FINAL_WORLDS]
    plan = [(first, world) for world in STAGE_1_WORLDS]
    return plan + [(total, world) for world in FINAL_WORLDS if total != first or world not in STAGE_1_WORLDS]


def check_plan(cfg: Config) -> None:
    first = cfg.stages[0].episodes
    if first == 0 or first % cfg.snapshot_every != 0:
        raise WallfollowError(
            f"stage 1 ends at episode {first}, which is not a Q snapshot (snapshot_every = "
            f"{cfg.snapshot_every}); choose episodes and snapshot_every so that it is"
        )


def seed_blocks(seeds: int, blocks: int) -> list[tuple[int, ...]]:
    """Seeds 0..seeds-1 in ``blocks`` contiguous blocks (none empty), sizes differing by at most one,
    the larger ones first."""
    k = max(1, min(blocks, seeds))
    size, larger = divmod(seeds, k)
    out, start = [], 0
    for i in range(k):
        end = start + size + (i < larger)
        out.append(tuple(range(start, end)))
        start = end
    return out


def plan_trials(
    out: Path, cfgs: dict[str, Config], seeds: int, evals: EvalSpec, jobs: int
) -> list[ConfigTrial]:
    """Each config's seeds split into ``jobs`` lockstep trials (blocks of seeds); the rule
    (named ``RULE``), which does not learn, is one trial of seed 0."""
    trials = []
    for name, cfg in cfgs.items():
        points = tuple(EvalPoint(ep, world, world, evals.starts, evals.caps_s[world], evals.seed)
                       for ep, world in eval_plan(cfg))  # fmt: skip
        for block in [(0,)] if name == RULE else seed_blocks(seeds, jobs):
            trials.append(ConfigTrial(name, TrialSpec(cfg, block, str(out / name), points, "reproduce")))
    return trials


def config_trial(spec: ConfigTrial, report: Report | None = None) -> list[dict[str, Any]]:
    """Run one trial; returns each seed's entry of ``results.json``."""
    return [{"config": spec.config, "seed": r.seed, "evals": r.evals, "train_wall_s": r.train_wall_s,
             "states": r.states} for r in run_trial(spec.trial, report)]  # fmt: skip


def _units(spec: ConfigTrial) -> int:
    return spec.trial.units


def reproduce(
    out: Path,
    seeds: int = 10,
    jobs: int | None = None,
    overrides: Sequence[str] = (),
    evals: EvalSpec | None = None,
    configs: Sequence[str] = CONFIGS,
    show_progress: bool = True,
    beyond: Sequence[str] = (),
    beyond_seeds: int | None = None,
    force: bool = False,
    rule: bool = True,
) -> Path:
    """Every trial (``configs``: built-in names or TOML files; with ``rule`` the hand-written rule too),
    then (``beyond``: names of ideas in ``beyond.IDEAS``) their sweeps, then the report; returns the
    report's path.

    ``out`` is built whole under a temporary name and renamed into place once the report is written; an
    existing ``out`` is refused unless ``force`` and wallfollow made it, and then replaced whole, never
    merged (``run/folders.py``)."""
    evals = evals if evals is not None else EvalSpec()
    jobs = jobs if jobs is not None else (os.cpu_count() or 1)
    unknown = [name for name in beyond if name not in IDEA_NAMES]
    if unknown:  # before any training
        raise WallfollowError(f"--beyond: unknown idea {unknown[0]!r}; known: {', '.join(IDEA_NAMES)}")
    resolved = resolve_configs(configs, overrides)
    learned = {name: cfg for name, (cfg, _) in resolved.items()}
    sources = {name: source for name, (_, source) in resolved.items()}
    reference = rule_config(overrides) if rule else None

    def build(staging: Path) -> None:
        _reproduce_into(staging, Configs(learned, sources, reference), seeds, jobs, overrides, evals,
                        show_progress, beyond, beyond_seeds)  # fmt: skip

    create_staged(Path(out), "reproduce", "reproduce", force, build).release()
    return Path(out) / "report.md"


def _reproduce_into(
    out: Path,
    configs: Configs,
    seeds: int,
    jobs: int,
    overrides: Sequence[str],
    evals: EvalSpec,
    show_progress: bool,
    beyond: Sequence[str],
    beyond_seeds: int | None,
) -> Path:
    """The trials, sweeps and report of :func:`reproduce`, written into ``out`` (its staging folder)."""
    everything = dict(configs.learned)
    if configs.rule is not None:
        everything[RULE] = configs.rule
    # With --beyond the sweeps' trials keep every process busy, so each config trains in one block (a
    # generated stage's maps are built once); else in one block per process, so that each has work.
    blocks = 1 if beyond else jobs
    trials = sorted(plan_trials(out, everything, seeds, evals, blocks), key=lambda t: -t.trial.work_s)
    results: list[dict[str, Any]] = []  # the longest trials first, so the pool is not left with one
    extra: list[str] = []
    if beyond:  # the sweeps' trials and these on one pool
        seeds_b = None if beyond_seeds is None else list(range(beyond_seeds))
        ours = [ExtraWork(config_trial, t, t.trial.units, results.extend, t.trial.work_s) for t in trials]
        swept = run_beyond(out / "beyond", beyond, jobs, overrides, seeds_b, evals.starts,
                           evals.caps_s["office"], show_progress, ours)  # fmt: skip
        extra = beyond_section(swept, out / "beyond", out)
    else:
        with progress_bar("reproduce", sum(t.trial.units for t in trials), UNITS, show_progress) as bar:
            for records in run_all(config_trial, trials, jobs, report=bar, units=_units):
                results += records
    order = list(everything)
    results.sort(key=lambda r: (order.index(r["config"]), r["seed"]))
    plans = {name: eval_plan(cfg) for name, cfg in everything.items()}
    return write_report(
        out, results, configs, plans, evals.starts, evals.caps_s, evals.seed, list(overrides), extra, jobs
    )
