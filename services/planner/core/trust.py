"""Whether the planner may act on the robot's pose: the localizer's word and its age.

The localizer publishes what it knows (``localization``: converged,
localizing, ambiguous, lost). A goal starts and succeeds only on a pose the
localizer calls converged, heard from within ``max_age_s``. While a goal
runs, "lost" or "ambiguous" end it at once; anything else short of
converged (the fit dipped as someone walked past, the localizer went quiet)
holds the robot still, and ends the goal after ``grace_s`` without a
converged word.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from services.planner.config import LocalizationGateConfig

CONVERGED = "converged"
UNTRUSTWORTHY = ("lost", "ambiguous")


class Trust(enum.Enum):
    GO = "go"
    HOLD = "hold"
    ABORT = "abort"


@dataclass(frozen=True, slots=True)
class Verdict:
    trust: Trust
    reason: str = ""


class LocalizationGate:
    """Judges the newest ``localization`` message at each controller tick."""

    def __init__(self, cfg: LocalizationGateConfig) -> None:
        self.cfg = cfg
        self._converged_s = -math.inf

    def refusal(self, state: str | None, message: str, age_s: float) -> str | None:
        """Why the pose must not be acted on now, or None when it may."""
        cfg = self.cfg
        if not cfg.required:
            return None
        if state is None:
            return (
                "no word from a localizer yet on localization (amcl or slam running?)"
            )
        if age_s > cfg.max_age_s:
            return f"the localizer has been silent for {age_s:.1f} s"
        if state != CONVERGED:
            return f"localization is {message or state}"
        return None

    def verdict(
        self, state: str | None, message: str, age_s: float, now_s: float
    ) -> Verdict:
        """What a running goal does this tick: go on, hold still, or end."""
        problem = self.refusal(state, message, age_s)
        if problem is None:
            self._converged_s = now_s
            return Verdict(Trust.GO)
        if state in UNTRUSTWORTHY and age_s <= self.cfg.max_age_s:
            return Verdict(Trust.ABORT, problem)
        if now_s - self._converged_s > self.cfg.grace_s:
            return Verdict(
                Trust.ABORT, f"{problem}, for more than {self.cfg.grace_s:g} s"
            )
        return Verdict(Trust.HOLD, problem)

    def started(self, now_s: float) -> None:
        """A goal began on a trusted pose: its grace counts from now."""
        self._converged_s = now_s
