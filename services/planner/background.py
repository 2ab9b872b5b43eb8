"""Replanning on a worker thread, so the control loop keeps its 20 Hz on big maps.

scipy's graph search and numpy's array work release the GIL, so a plan on a
2048² map (~150 ms) runs beside the node's loop instead of stalling it.
"""

from __future__ import annotations

from concurrent.futures import Future, ThreadPoolExecutor

from mecanav.se2 import Pose2
from services.planner.core import Costmap, GlobalPlanner, Plan


class BackgroundPlanner:
    """``plan()`` as the navigator calls it, with replans done in the background.

    The first plan for a goal is made at once (the robot waits for it anyway).
    Later calls start a replan on the worker and return None ("keep the plan you
    have") until it is done; then they return it, or raise its PlanningError.
    """

    def __init__(self, planner: GlobalPlanner) -> None:
        self._planner = planner
        self._worker = ThreadPoolExecutor(max_workers=1, thread_name_prefix="replan")
        self._job: Future | None = None
        self._job_goal: Pose2 | None = None
        self._planned_goal: Pose2 | None = None

    def plan(self, costmap: Costmap, start: Pose2, goal: Pose2) -> Plan | None:
        if goal != self._planned_goal:
            self._job = None  # a replan for an older goal is not wanted
            plan = self._planner.plan(costmap, start, goal)
            self._planned_goal = goal
            return plan
        if self._job is None:
            self._job = self._worker.submit(self._planner.plan, costmap, start, goal)
            self._job_goal = goal
            return None
        if not self._job.done():
            return None
        job, self._job = self._job, None
        if self._job_goal != goal:
            return None
        return job.result()

    def path_cost(self, costmap: Costmap, poses) -> float:
        return self._planner.path_cost(costmap, poses)

    def settle(self, timeout_s: float) -> None:
        """Wait up to ``timeout_s`` for a running replan (tests, shutdown)."""
        if self._job is not None:
            self._job.exception(timeout=timeout_s)

    def close(self) -> None:
        self._worker.shutdown(wait=True, cancel_futures=True)
