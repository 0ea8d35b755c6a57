"""Eq. 3 of the paper, row by row, first matching row wins; and the lookup table the task uses."""

from __future__ import annotations

import itertools

import pytest

from wallfollow.config import EncoderConfig, RewardConfig
from wallfollow.task.encoding import GOOD, HIGH, LOW, StateEncoder
from wallfollow.task.reward import FORWARD, LEFT, RIGHT, reward, reward_table

PAPER = RewardConfig()
NO_TURN = RewardConfig(variant="no_turn_reward")
R4 = 3  # 0-based index of the reward region
ACTIONS = (FORWARD, LEFT, RIGHT)


def _r(
    classes: tuple[int, ...],
    action: int,
    was_good: bool = False,
    stalled: bool = False,
    cfg: RewardConfig = PAPER,
) -> float:
    return reward(cfg, classes, R4, action, was_good, stalled)


def test_paper_values() -> None:
    """The paper's numbers: -10 stall, -1 LOW, +2 GOOD and forward, +0.25 GOOD, -1 leaving the band."""
    assert (PAPER.stall, PAPER.low, PAPER.good_forward, PAPER.good, PAPER.left_region) == (
        -10.0, -1.0, 2.0, 0.25, -1.0,
    )  # fmt: skip


@pytest.mark.parametrize("action", ACTIONS)
@pytest.mark.parametrize("was_good", [False, True])
def test_stall_beats_everything(action: int, was_good: bool) -> None:
    """Row 1: a stall earns -10 even when R4 is GOOD and the action is forward, or some region is LOW."""
    assert _r((HIGH, HIGH, HIGH, GOOD), action, was_good, stalled=True) == -10.0
    assert _r((LOW, LOW, LOW, LOW), action, was_good, stalled=True) == -10.0
    assert _r((HIGH, HIGH, HIGH, GOOD), action, was_good, stalled=True, cfg=NO_TURN) == -10.0


@pytest.mark.parametrize("action", ACTIONS)
@pytest.mark.parametrize("low_region", range(4))
def test_any_low_beats_good(action: int, low_region: int) -> None:
    """Row 2: any LOW region earns -1 even if R4 is GOOD and the action is forward."""
    classes = [GOOD, GOOD, GOOD, GOOD]
    if low_region == R4:
        classes = [GOOD, GOOD, GOOD, LOW]
    else:
        classes[low_region] = LOW
    assert _r(tuple(classes), action, was_good=True) == -1.0
    assert _r(tuple(classes), action, was_good=False) == -1.0


def test_good_forward() -> None:
    """Row 3: R4 GOOD and forward earns +2, whatever the other (non-LOW) regions and the previous state."""
    for others in itertools.product((GOOD, HIGH), repeat=3):
        for was_good in (False, True):
            assert _r((*others, GOOD), FORWARD, was_good) == 2.0
            assert _r((*others, GOOD), FORWARD, was_good, cfg=NO_TURN) == 2.0


@pytest.mark.parametrize("action", [LEFT, RIGHT])
def test_good_turn(action: int) -> None:
    """Row 4: R4 GOOD and a turn earns +0.25 (not -1 for leaving: the robot is still in the band)."""
    assert _r((HIGH, HIGH, HIGH, GOOD), action, was_good=False) == 0.25
    assert _r((HIGH, GOOD, HIGH, GOOD), action, was_good=True) == 0.25


@pytest.mark.parametrize("action", [LEFT, RIGHT])
def test_no_turn_reward_variant(action: int) -> None:
    """The paper's future-work variant: a turn in the GOOD band earns 0; forward still earns +2."""
    assert _r((HIGH, HIGH, HIGH, GOOD), action, was_good=True, cfg=NO_TURN) == 0.0
    assert _r((HIGH, HIGH, HIGH, GOOD), FORWARD, was_good=True, cfg=NO_TURN) == 2.0


@pytest.mark.parametrize("action", ACTIONS)
def test_left_region(action: int) -> None:
    """Row 5: R4 was GOOD and is now HIGH earns -1; was HIGH and still HIGH earns 0 (no row matches)."""
    assert _r((HIGH, HIGH, HIGH, HIGH), action, was_good=True) == -1.0
    assert _r((HIGH, HIGH, HIGH, HIGH), action, was_good=False) == 0.0
    assert _r((GOOD, GOOD, GOOD, HIGH), action, was_good=False) == 0.0


@pytest.mark.parametrize("action", ACTIONS)
def test_good_to_low_is_the_low_row(action: int) -> None:
    """R4 was GOOD and is now LOW: -1 from the LOW row (rows 2 and 5 agree; it is counted once, not -2)."""
    assert _r((HIGH, HIGH, HIGH, LOW), action, was_good=True) == -1.0
    custom = RewardConfig(low=-3.0, left_region=-7.0)
    assert _r((HIGH, HIGH, HIGH, LOW), action, was_good=True, cfg=custom) == -3.0


def test_rows_use_the_configured_values() -> None:
    """Every row returns its own config value, so precedence is visible with distinct numbers."""
    cfg = RewardConfig(stall=-100.0, low=-20.0, good_forward=30.0, good=4.0, left_region=-5.0)
    assert _r((LOW, HIGH, HIGH, GOOD), FORWARD, True, True, cfg) == -100.0
    assert _r((LOW, HIGH, HIGH, GOOD), FORWARD, True, False, cfg) == -20.0
    assert _r((HIGH, HIGH, HIGH, GOOD), FORWARD, True, False, cfg) == 30.0
    assert _r((HIGH, HIGH, HIGH, GOOD), LEFT, True, False, cfg) == 4.0
    assert _r((HIGH, HIGH, HIGH, HIGH), LEFT, True, False, cfg) == -5.0
    assert _r((HIGH, HIGH, HIGH, HIGH), LEFT, False, False, cfg) == 0.0


def _eq3_by_hand(cfg: RewardConfig, classes: tuple[int, ...], action: int, was_good: bool) -> float:
    """Eq. 3 written independently as a list of (condition, value) rows, first true one wins."""
    good = classes[R4] == GOOD
    rows = [
        (LOW in classes, cfg.low),
        (good and action == FORWARD, cfg.good_forward),
        (good, 0.0 if cfg.variant == "no_turn_reward" else cfg.good),
        (was_good and not good, cfg.left_region),
    ]
    return next((value for cond, value in rows if cond), 0.0)


@pytest.mark.parametrize("cfg", [PAPER, NO_TURN], ids=["paper", "no_turn_reward"])
def test_reward_table_agrees_everywhere(cfg: RewardConfig) -> None:
    """table[s, a, was_good] equals reward() and the hand-written eq. 3 for all 81 x 3 x 2 entries."""
    enc = StateEncoder(EncoderConfig())
    table = reward_table(cfg, enc)
    assert table.shape == (81, 3, 2)
    for s, a, g in itertools.product(range(81), ACTIONS, (0, 1)):
        classes = enc.decode(s)
        expected = reward(cfg, classes, enc.reward_region, a, bool(g), False)
        assert table[s, a, g] == expected, (enc.label(s), a, g)
        assert expected == _eq3_by_hand(cfg, classes, a, bool(g)), (enc.label(s), a, g)


def test_reward_table_counts() -> None:
    """Of the 16 states with no LOW, 8 have R4 GOOD: exactly those earn +2 forward and +0.25 turning."""
    table = reward_table(PAPER, StateEncoder(EncoderConfig()))
    assert int((table == 2.0).sum()) == 8 * 2  # forward, both was_good
    assert int((table == 0.25).sum()) == 8 * 2 * 2  # left/right, both was_good
    assert int((table == -1.0).sum()) == (81 - 16) * 3 * 2 + 8 * 3  # LOW rows + left the band
