"""``wallfollow reproduce`` with 2 seeds and tiny budgets writes a complete report, independent of --jobs."""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import pytest

from wallfollow.agent.hand_written import rule_table
from wallfollow.agent.policy import GreedyPolicy
from wallfollow.app.cli import main
from wallfollow.config_io import builtin_config_path, load_config
from wallfollow.run.evaluate import evaluate_policy
from wallfollow.run.rundir import load_q
from wallfollow.task.encoding import StateEncoder

TINY = ["stages.0.episodes=10", "stages.1.episodes=2", "snapshot_every=5", "stages.1.max_episode_s=20",
        "stages.0.max_episode_s=20"]  # fmt: skip
EVAL = ["--starts", "2", "--cap-small-room", "10", "--cap-office", "15", "--cap-hospital", "15", "--quiet"]


def run_reproduce(out: Path, jobs: int, configs: str = "paper,robust") -> int:
    sets = [a for s in TINY for a in ("--set", s)]
    return main(["reproduce", "--seeds", "2", "--out", str(out), "--jobs", str(jobs), "--configs", configs,
                 *sets, *EVAL])  # fmt: skip


def tiny_generalist(folder: Path) -> Path:
    """generalist.toml with its generated stage cut to 2 maps of 2 episodes and one 10 s probe each."""
    text = builtin_config_path("generalist").read_text(encoding="utf-8")
    cuts = (('"generated:0-399"', '"generated:0-1"'), ("episodes = 2000", "episodes = 4"),
            ("replay_probes = 5", "replay_probes = 1"), ("replay_probe_s = 300.0", "replay_probe_s = 10.0"),
            ("max_episode_s = 120.0", "max_episode_s = 10.0"))  # fmt: skip
    for old, new in cuts:
        assert old in text
        text = text.replace(old, new)
    path = folder / "tiny-generalist.toml"
    path.write_text(text, encoding="utf-8")
    return path


@pytest.fixture(scope="module")
def reproduced(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """paper, robust and a tiny generalist (a config file), 2 seeds each, beside the hand-written rule."""
    folder = tmp_path_factory.mktemp("reproduce")
    out = folder / "rep"
    assert run_reproduce(out, jobs=2, configs=f"paper,robust,{tiny_generalist(folder)}") == 0
    return out


def test_reproduce_writes_a_complete_report(reproduced: Path) -> None:
    out = reproduced
    report = (out / "report.md").read_text(encoding="utf-8")
    for name in ("paper", "robust"):
        assert f"## Config `{name}`" in report
        for fig in (
            "10-small_room",
            "10-office",
            "12-office",
            "12-hospital",
            "value-function",
            "learning-curves",
        ):
            png = out / "figures" / f"{name}-{fig}.png"
            assert png.stat().st_size > 5000
            assert f"figures/{name}-{fig}.png" in report
        for seed in (0, 1):
            evals = out / name / f"seed-{seed}" / "eval"
            for key in ("10-small_room", "10-office", "12-small_room", "12-office", "12-hospital"):
                record = json.loads((evals / f"{key}.json").read_text())
                assert record["metrics"]["rollouts"] == 2
                assert (evals / f"{key}.npz").is_file()
    for metric in ("time_in_band", "cap_share", "stalls_per_100m", "lost_walls", "mean_survival_s",
                   "coverage", "mean_speed_mps", "distance_m", "oscillation_per_m", "states_visited",
                   "zero_q_share", "top_room_entry_share", "door_passage_share"):  # fmt: skip
        assert f"| {metric} |" in report
    rows = [line.split(" |")[0] for line in report.splitlines() if line.startswith("| ")]
    assert rows.count("| cap_share") == 4  # paper, robust, generalist and the rule
    assert rows[rows.index("| time_in_band") + 1] == "| cap_share"
    assert "runs reach the time cap, a stall and a lost wall both fail" in report
    assert "## The paper's claims against the numbers" in report
    verdicts = ("reproduced**", "inconclusive**", "not measured**")
    assert sum(report.count(v) for v in verdicts) >= 24  # 8 claims x 3 configs
    assert "## Settings" in report and "ours" in report


def test_reproduce_is_independent_of_jobs(tmp_path: Path) -> None:
    assert run_reproduce(tmp_path / "one", jobs=1, configs="robust") == 0
    assert run_reproduce(tmp_path / "two", jobs=2, configs="robust") == 0

    def evals(p: Path) -> str:  # as JSON text, so that NaN compares equal to NaN
        return json.dumps([(r["seed"], r["evals"]) for r in json.loads((p / "results.json").read_text())])

    assert evals(tmp_path / "one") == evals(tmp_path / "two")

    # The figures and animations, drawn in one process or on a pool, are the same files and the same
    # report, but for the runs' wall times.
    def report(p: Path) -> str:  # all but the last section, the runs and their training wall times
        return (p / "report.md").read_text().split("## Runs")[0]

    def figures(p: Path) -> dict[str, bytes]:
        return {f.name: f.read_bytes() for f in sorted((p / "figures").iterdir()) if f.suffix == ".png"}

    assert report(tmp_path / "one") == report(tmp_path / "two")
    assert figures(tmp_path / "one") == figures(tmp_path / "two")
    assert len(figures(tmp_path / "one")) >= 8  # Figs. 2-6 and the curves, the rule's two trajectories
    gifs = [
        sorted(f.name for f in (p / "figures").glob("*.gif")) for p in (tmp_path / "one", tmp_path / "two")
    ]
    assert gifs[0] == gifs[1] == ["hand_written-office.gif", "robust-office.gif"]


def test_reproduce_refuses_a_stage_end_that_is_not_a_snapshot(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    argv = ["reproduce", "--seeds", "1", "--out", str(tmp_path), "--set", "stages.0.episodes=7", "--quiet"]
    assert main(argv) == 2
    assert "not a Q snapshot" in capsys.readouterr().err


def test_reproduce_beyond_adds_the_future_work_section(tmp_path: Path) -> None:
    """Two of the ideas with 2 seeds and tiny budgets: their sweeps run and the report gains the section,
    one sentence per (base, variant) against the sweep's baseline."""
    out = tmp_path / "rep"
    sets = [a for s in TINY for a in ("--set", s)]
    argv = ["reproduce", "--seeds", "2", "--out", str(out), "--configs", "robust", *sets, *EVAL,
            "--beyond", "no_turn_reward,failure_replay", "--beyond-seeds", "2"]  # fmt: skip
    assert main(argv) == 0
    report = (out / "report.md").read_text(encoding="utf-8")
    assert "## Beyond the paper" in report
    assert "### No reward while turning" in report and "### Failure-replay starts" in report
    assert report.count("In short, against") == 2
    assert "| time in band (office) | share of runs to the time cap (office) |" in report
    for sweep in ("no_turn_reward", "failure_replay"):
        assert (out / "beyond" / sweep / "sweep.md").is_file()
        assert f"(beyond/{sweep}/sweep.md)" in report
    for base in ("paper", "robust"):
        assert f"*no reward while turning* against *eq. 3 (paper)* on `{base}`" in report
        assert f"*+200 episodes, failure replay* against *paper's 648 episodes* on `{base}`" in report
    replay = json.loads(
        next((out / "beyond" / "failure_replay").rglob("result.json")).read_text(encoding="utf-8")
    )
    assert set(replay["metrics"]) == {"office", "hospital"}


def test_reproduce_beyond_unknown_idea_fails_before_training(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["reproduce", "--out", str(tmp_path / "r"), "--beyond", "nope", "--quiet"]) == 2
    assert "unknown idea 'nope'" in capsys.readouterr().err
    assert not (tmp_path / "r").exists()


def test_reproduce_reports_generalist_beside_paper_robust_and_the_rule(reproduced: Path) -> None:
    """A config file in --configs is reported under its name with Figs. 2-6 like the others; its last
    evaluations run the mean of its snapshots; the summary puts every config beside the hand-written
    rule, cap share first; the resolved config shows the 2 generated stages as one."""
    out = reproduced
    report = (out / "report.md").read_text(encoding="utf-8")
    assert "## Config `generalist`" in report and "## Config `hand_written`" in report
    for fig in (
        "10-small_room",
        "value-function",
        "10-office",
        "16-office",
        "16-hospital",
        "learning-curves",
    ):
        png = out / "figures" / f"generalist-{fig}.png"
        assert png.stat().st_size > 5000 and f"figures/generalist-{fig}.png" in report
    assert "Fig. 5: office after 16 episodes (the mean of the last 4 Q snapshots)" in report
    for seed in (0, 1):
        record = json.loads((out / "generalist" / f"seed-{seed}" / "eval" / "16-office.json").read_text())
        assert record["q"] == "policy.npz" and record["metrics"]["rollouts"] == 2
    assert json.loads((out / "robust" / "seed-0" / "eval" / "12-office.json").read_text())["q"] == "00012.npz"
    summary = report.split("## Summary: the final policies against the hand-written rule", 1)[1]
    summary = summary.split("\n## ", 1)[0]
    assert "| world | config | policy | cap share | time in band | stalls per 100 m |" in summary
    rows = re.findall(r"^\| (\w+) \| `(\w+)` \| ([^|]+) \|", summary, re.M)
    assert [(w, c) for w, c, _ in rows] == [
        (w, c)
        for w in ("small_room", "office", "hospital")
        for c in ("paper", "robust", "generalist", "hand_written")
    ]
    assert {p.strip() for _, c, p in rows if c == "generalist"} == {
        "after 16 episodes, mean of the last 4 Q snapshots"
    }
    results = json.loads((out / "results.json").read_text())
    in_order = [(c, s) for c in ("paper", "robust", "generalist") for s in (0, 1)] + [("hand_written", 0)]
    assert [(r["config"], r["seed"]) for r in results] == in_order
    rule = results[-1]["evals"]
    assert sorted(rule) == ["0-hospital", "0-office", "0-small_room"] and results[-1]["states"] == 0
    assert report.count("# ... and 1 more stage like this one, one per map up to generated:1") == 1
    cfg = load_config(out / "hand_written" / "seed-0" / "config.toml")
    table = rule_table(StateEncoder(cfg.encoder))
    assert np.array_equal(load_q(out / "hand_written" / "seed-0" / "q" / "00000.npz")[0], table)
    rollouts = evaluate_policy(cfg, GreedyPolicy(table), "hospital", 2, 15.0, 0)
    record = json.loads((out / "hand_written" / "seed-0" / "eval" / "0-hospital.json").read_text())
    assert record["ends"] == [r.end for r in rollouts] and cfg.agent.algorithm == "hand_written"
    assert "figures/hand_written-0-office.png" in report
    assert "[[stages]]                     # ADDED" in report  # the settings show the file's changes


def test_reproduce_refuses_two_configs_of_one_name_and_can_leave_out_the_rule(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    twin = tmp_path / "twin.toml"
    twin.write_text(builtin_config_path("robust").read_text(encoding="utf-8"), encoding="utf-8")
    assert run_reproduce(tmp_path / "a", jobs=1, configs=f"robust,{twin}") == 2
    assert f"--configs: {str(twin)!r} is named 'robust'" in capsys.readouterr().err
    assert not (tmp_path / "a").exists()
    out = tmp_path / "b"
    sets = [a for s in TINY for a in ("--set", s)]
    argv = ["reproduce", "--seeds", "1", "--out", str(out), "--configs", "robust", "--no-rule", *sets, *EVAL]
    assert main(argv) == 0
    report = (out / "report.md").read_text(encoding="utf-8")
    assert "## Summary: the final policies\n" in report and "hand_written" not in report
    assert not (out / "hand_written").exists()
