"""A hand-written left-wall follower on the learners' states: a fixed rule, the line learning should beat."""

from __future__ import annotations

import numpy as np

from wallfollow.agent import _kernels
from wallfollow.agent.base import FloatArray, Learner
from wallfollow.task.encoding import GOOD, HIGH, LOW, StateEncoder
from wallfollow.task.reward import FORWARD, LEFT, RIGHT


def rule_action(r1: int, r2: int, r3: int, r4: int) -> int:
    """The rule's action for the region classes R1 (front right), R2 (ahead), R3 (front left), R4 (left).

    First match wins:

    R2 or R3 LOW            turn right   something close ahead or front-left: away from the wall side
    R1 LOW                  turn left    close on the front right (right if R4 is LOW too: no room left)
    R4 LOW                  turn right   too close to the wall
    R2 GOOD                 turn right   a wall ahead (an inner corner): start turning early
    R4 GOOD, R3 HIGH        turn left    heading away from the wall, or its end is ahead: steer back
    R4 GOOD                 forward      at the wall's distance and parallel to it
    R4 HIGH, R3 GOOD        forward      the wall is ahead on the left: close in on it
    R4 HIGH, R3 HIGH        turn left    the wall has ended (an outer corner or a door): round it
    """
    if r2 == LOW or r3 == LOW:
        return RIGHT
    if r1 == LOW:
        return RIGHT if r4 == LOW else LEFT
    if r4 == LOW:
        return RIGHT
    if r2 == GOOD:
        return RIGHT
    if r4 == GOOD:
        return LEFT if r3 == HIGH else FORWARD
    return FORWARD if r3 == GOOD else LEFT


def rule_table(encoder: StateEncoder, n_actions: int = 3) -> FloatArray:
    """(states, actions): 1 for the rule's action in each state, 0 elsewhere, so greedy in it is the rule.

    The rule reads the laser regions alone: with a sonar region (``encoder.sonar``) it ignores it, the
    same action whether the sonar reads near or clear, so it drives as it does without one."""
    if encoder.n_regions != 4 or encoder.reward_region != 3:
        raise ValueError("the hand-written rule needs the paper's four regions with R4 as the reward region")
    table: FloatArray = np.zeros((encoder.n_states, n_actions))
    for state in range(encoder.n_states):
        r1, r2, r3, r4 = encoder.decode(state)
        table[state, rule_action(r1, r2, r3, r4)] = 1.0
    return table


class HandWrittenFollower(Learner):
    """L copies of the rule as a learner that does not learn: ``q`` is ``rule_table``, updates leave it.

    It runs through the same training and evaluation code as the learners, so its numbers are directly
    comparable. Visits are still counted (they show which states the rule meets).

    Args:
        n_learners: how many (identical) tables.
        encoder: the state encoder, the paper's four regions.
        n_actions: number of actions.
    """

    code = _kernels.COUNT_ONLY

    def __init__(self, n_learners: int, encoder: StateEncoder, n_actions: int = 3) -> None:
        super().__init__(n_learners, encoder.n_states, n_actions)
        self.q[...] = rule_table(encoder, n_actions)
