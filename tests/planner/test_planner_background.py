"""Replans on a worker thread: first plan at once, later ones when ready."""

import numpy as np
import pytest

from mecanav.se2 import Pose2
from services.planner.background import BackgroundPlanner
from services.planner.config import GlobalPlannerConfig
from services.planner.core import (
    LETHAL,
    Costmap,
    GlobalPlanner,
    GridGeometry,
    NoValidPathCouldBeFound,
    Plan,
)


def costmap(wall: bool = False) -> Costmap:
    cost = np.zeros((40, 40), dtype=np.uint8)
    if wall:
        cost[:, 20] = LETHAL
    return Costmap(cost=cost, geometry=GridGeometry(0.05, 0.0, 0.0, 40, 40))


@pytest.fixture
def background():
    planner = BackgroundPlanner(GlobalPlanner(GlobalPlannerConfig()))
    yield planner
    planner.close()


def test_first_plan_is_immediate_and_replans_arrive_later(background):
    start, goal = Pose2(0.3, 0.3), Pose2(1.7, 1.7)
    first = background.plan(costmap(), start, goal)
    assert isinstance(first, Plan)
    assert background.plan(costmap(), Pose2(0.5, 0.5), goal) is None  # submitted
    background.settle(5.0)
    replan = background.plan(costmap(), Pose2(0.5, 0.5), goal)
    assert isinstance(replan, Plan)
    assert replan.poses[0, :2].tolist() == [0.5, 0.5]


def test_a_new_goal_is_planned_at_once(background):
    background.plan(costmap(), Pose2(0.3, 0.3), Pose2(1.7, 1.7))
    other = background.plan(costmap(), Pose2(0.3, 0.3), Pose2(1.7, 0.3))
    assert isinstance(other, Plan)
    assert other.poses[-1, :2].tolist() == [1.7, 0.3]


def test_a_failed_replan_raises_its_planning_error(background):
    start, goal = Pose2(0.3, 0.3), Pose2(1.7, 1.7)
    background.plan(costmap(), start, goal)
    assert background.plan(costmap(wall=True), start, goal) is None
    background.settle(5.0)
    with pytest.raises(NoValidPathCouldBeFound):
        background.plan(costmap(wall=True), start, goal)
