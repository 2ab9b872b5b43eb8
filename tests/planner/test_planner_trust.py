"""The localization gate: what a goal does with each word of the localizer."""

from __future__ import annotations

import math

from services.planner.config import LocalizationGateConfig
from services.planner.core.trust import LocalizationGate, Trust

CFG = LocalizationGateConfig(max_age_s=2.0, grace_s=3.0)


def test_only_a_fresh_converged_word_lets_a_goal_start():
    gate = LocalizationGate(CFG)
    assert gate.refusal("converged", "converged", 0.1) is None
    assert "amcl or slam running" in gate.refusal(None, "", math.inf)
    assert "silent for 2.5 s" in gate.refusal("converged", "converged", 2.5)
    told = gate.refusal("ambiguous", "ambiguous (2 hypotheses)", 0.1)
    assert told == "localization is ambiguous (2 hypotheses)"
    assert gate.refusal("localizing", "", 0.1) == "localization is localizing"


def test_lost_or_ambiguous_end_a_goal_and_a_dip_holds_it_for_the_grace():
    gate = LocalizationGate(CFG)
    gate.started(10.0)
    assert gate.verdict("converged", "", 0.1, 10.5).trust is Trust.GO
    assert gate.verdict("localizing", "", 0.1, 11.0).trust is Trust.HOLD
    assert gate.verdict("localizing", "", 0.1, 13.4).trust is Trust.HOLD
    ended = gate.verdict("localizing", "", 0.1, 13.6)  # 3.1 s since converged
    assert ended.trust is Trust.ABORT and "for more than 3 s" in ended.reason
    assert gate.verdict("converged", "", 0.1, 14.0).trust is Trust.GO
    for word in ("lost", "ambiguous"):
        assert gate.verdict(word, word, 0.1, 14.1).trust is Trust.ABORT
    # A silent localizer holds the robot, then ends the goal.
    assert gate.verdict("converged", "", 2.5, 14.5).trust is Trust.HOLD
    assert gate.verdict("converged", "", 5.0, 17.5).trust is Trust.ABORT


def test_off_the_gate_trusts_any_pose():
    gate = LocalizationGate(LocalizationGateConfig(required=False))
    assert gate.refusal(None, "", math.inf) is None
    assert gate.verdict("lost", "", math.inf, 0.0).trust is Trust.GO
