"""``wallfollow reproduce`` with 2 seeds and tiny budgets writes a complete report, independent of --jobs."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from wallfollow.app.cli import main

TINY = ["stages.0.episodes=10", "stages.1.episodes=2", "snapshot_every=5", "stages.1.max_episode_s=20",
        "stages.0.max_episode_s=20"]  # fmt: skip
EVAL = ["--starts", "2", "--cap-small-room", "10", "--cap-office", "15", "--cap-hospital", "15", "--quiet"]


def run_reproduce(out: Path, jobs: int, configs: str = "paper,robust") -> int:
    sets = [a for s in TINY for a in ("--set", s)]
    return main(["reproduce", "--seeds", "2", "--out", str(out), "--jobs", str(jobs), "--configs", configs,
                 *sets, *EVAL])  # fmt: skip


def test_reproduce_writes_a_complete_report(tmp_path: Path) -> None:
    out = tmp_path / "rep"
    assert run_reproduce(out, jobs=2) == 0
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
    assert rows.count("| cap_share") == 2 and rows[rows.index("| time_in_band") + 1] == "| cap_share"
    assert "runs reach the time cap, a stall and a lost wall both fail" in report
    assert "## The paper's claims against the numbers" in report
    verdicts = ("reproduced**", "inconclusive**", "not measured**")
    assert sum(report.count(v) for v in verdicts) >= 16  # 8 claims x 2 configs
    assert "## Settings" in report and "ours" in report


def test_reproduce_is_independent_of_jobs(tmp_path: Path) -> None:
    assert run_reproduce(tmp_path / "one", jobs=1, configs="robust") == 0
    assert run_reproduce(tmp_path / "two", jobs=2, configs="robust") == 0

    def evals(p: Path) -> str:  # as JSON text, so that NaN compares equal to NaN
        return json.dumps([(r["seed"], r["evals"]) for r in json.loads((p / "results.json").read_text())])

    assert evals(tmp_path / "one") == evals(tmp_path / "two")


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
