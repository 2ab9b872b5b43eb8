"""The global planner: exact costs on small grids, typed failures, big-grid search.

Reference values: octile distance (max + (√2 − 1)·min) for an empty 8-connected
grid; a wall with one gap forces a detour through the gap's end cell; on a
random maze the cost equals a plain heapq Dijkstra written here.
"""

import heapq
import math
import types

import msgspec
import numpy as np
import pytest

from harness.planner.bench import global_costmap, office_map
from mecanav.robot import RobotDescription
from mecanav.se2 import Pose2
from services.planner.config import GlobalPlannerConfig, PlannerConfig
from services.planner.core import (
    INSCRIBED,
    LETHAL,
    NO_INFORMATION,
    Costmap,
    GlobalPlanner,
    GoalOccupied,
    GridGeometry,
    InvalidInput,
    NoValidPathCouldBeFound,
    PlanningTimeout,
    StartOccupied,
    path_blocked,
)

RES = 0.05
EXACT = GlobalPlannerConfig(hierarchical_min_cells=10**9)


def grid_costmap(cost: np.ndarray) -> Costmap:
    geo = GridGeometry(RES, 0.0, 0.0, cost.shape[0], cost.shape[1])
    return Costmap(cost=cost.astype(np.uint8), geometry=geo)


def at(row: int, col: int, yaw: float = 0.0) -> Pose2:
    return Pose2((col + 0.5) * RES, (row + 0.5) * RES, yaw)


def octile(dr: int, dc: int) -> float:
    a, b = max(abs(dr), abs(dc)), min(abs(dr), abs(dc))
    return RES * (a + (math.sqrt(2) - 1) * b)


@pytest.mark.parametrize("algorithm", ["astar", "dijkstra"])
def test_empty_grid_costs_the_octile_distance(algorithm):
    planner = GlobalPlanner(msgspec.structs.replace(EXACT, algorithm=algorithm))
    cm = grid_costmap(np.zeros((60, 80)))
    for (r0, c0), (r1, c1) in [
        ((3, 4), (50, 70)),
        ((10, 70), (12, 2)),
        ((5, 5), (5, 6)),
    ]:
        plan = planner.plan(cm, at(r0, c0), at(r1, c1))
        assert plan.cost == pytest.approx(octile(r1 - r0, c1 - c0), rel=1e-9)


def test_smoothed_plan_on_empty_grid_is_the_straight_line():
    cm = grid_costmap(np.zeros((60, 80)))
    start, goal = at(3, 4), at(50, 70, yaw=1.0)
    plan = GlobalPlanner(EXACT).plan(cm, start, goal)
    straight = math.hypot(goal.x - start.x, goal.y - start.y)
    assert plan.length_m == pytest.approx(straight, rel=1e-9)
    assert plan.poses[0, :2].tolist() == [start.x, start.y]
    assert plan.poses[-1].tolist() == [goal.x, goal.y, 1.0]
    heading = math.atan2(goal.y - start.y, goal.x - start.x)
    assert plan.poses[:-1, 2] == pytest.approx(np.full(len(plan.poses) - 1, heading))


@pytest.mark.parametrize("algorithm", ["astar", "dijkstra"])
def test_wall_forces_detour_through_the_gap(algorithm):
    cost = np.zeros((21, 21))
    cost[:16, 10] = LETHAL  # open only at rows 16..20
    planner = GlobalPlanner(msgspec.structs.replace(EXACT, algorithm=algorithm))
    plan = planner.plan(grid_costmap(cost), at(5, 5), at(5, 15))
    # Through (16, 10): twice 11 rows and 5 columns, 6 + 5√2 cells each way.
    assert plan.cost == pytest.approx(RES * (12 + 10 * math.sqrt(2)), rel=1e-9)
    rows = ((plan.poses[:, 1] / RES) - 0.5).round().astype(int)
    assert rows.max() >= 16


def reference_dijkstra(cost: np.ndarray, w: float, start, goal) -> float:
    f = 1.0 + w * cost / 252.0
    free = cost < INSCRIBED
    dist = {start: 0.0}
    heap = [(0.0, start)]
    while heap:
        d, (r, c) = heapq.heappop(heap)
        if (r, c) == goal:
            return d
        if d > dist[(r, c)]:
            continue
        for dr in (-1, 0, 1):
            for dc in (-1, 0, 1):
                rr, cc = r + dr, c + dc
                if (dr, dc) == (0, 0) or not (
                    0 <= rr < cost.shape[0] and 0 <= cc < cost.shape[1]
                ):
                    continue
                if not free[rr, cc]:
                    continue
                nd = d + RES * math.hypot(dr, dc) * 0.5 * (f[r, c] + f[rr, cc])
                if nd < dist.get((rr, cc), math.inf):
                    dist[(rr, cc)] = nd
                    heapq.heappush(heap, (nd, (rr, cc)))
    return math.inf


@pytest.mark.parametrize("algorithm", ["astar", "dijkstra"])
def test_maze_cost_matches_reference_dijkstra(algorithm):
    rng = np.random.default_rng(0)
    cost = rng.integers(0, 200, (40, 50)).astype(np.uint8)
    cost[rng.random((40, 50)) < 0.3] = LETHAL
    cost[2, 2] = cost[37, 47] = 0
    cfg = msgspec.structs.replace(EXACT, algorithm=algorithm, cost_weight=3.0)
    plan = GlobalPlanner(cfg).plan(grid_costmap(cost), at(2, 2), at(37, 47))
    expected = reference_dijkstra(cost.astype(float), 3.0, (2, 2), (37, 47))
    # The planner keeps cost factors in float32.
    assert plan.cost == pytest.approx(expected, rel=1e-6)


def test_smoothing_never_crosses_blocked_cells():
    rng = np.random.default_rng(1)
    cost = np.zeros((40, 50), dtype=np.uint8)
    cost[rng.random((40, 50)) < 0.25] = LETHAL
    cost[2, 2] = cost[37, 47] = 0
    cm = grid_costmap(cost)
    plan = GlobalPlanner(EXACT).plan(cm, at(2, 2), at(37, 47))
    assert not path_blocked(cm, plan.poses)


def test_start_in_an_obstacle_raises_start_occupied():
    cost = np.zeros((20, 20))
    cost[5, 5] = LETHAL
    with pytest.raises(StartOccupied, match=r"cell \(5, 5\) of cost 254"):
        GlobalPlanner(EXACT).plan(grid_costmap(cost), at(5, 5), at(15, 15))


def test_goal_in_inscribed_or_unknown_cell_raises_goal_occupied():
    cost = np.zeros((20, 20))
    cost[15, 15] = INSCRIBED
    cost[15, 16] = NO_INFORMATION
    planner = GlobalPlanner(EXACT)
    with pytest.raises(GoalOccupied):
        planner.plan(grid_costmap(cost), at(5, 5), at(15, 15))
    with pytest.raises(GoalOccupied):
        planner.plan(grid_costmap(cost), at(5, 5), at(15, 16))
    with pytest.raises(GoalOccupied, match="outside the costmap"):
        planner.plan(grid_costmap(cost), at(5, 5), at(15, 25))


def test_unknown_cells_are_traversable_when_allowed():
    cost = np.zeros((20, 20))
    cost[:, 10] = NO_INFORMATION
    cfg = msgspec.structs.replace(EXACT, allow_unknown=True)
    plan = GlobalPlanner(cfg).plan(grid_costmap(cost), at(5, 5), at(5, 15))
    assert plan.cost > octile(0, 10)
    with pytest.raises(NoValidPathCouldBeFound):
        GlobalPlanner(EXACT).plan(grid_costmap(cost), at(5, 5), at(5, 15))


@pytest.mark.parametrize("hierarchical", [False, True])
def test_walled_off_goal_raises_no_valid_path(hierarchical):
    cost = np.zeros((300, 300))
    cost[100:200, 100] = cost[100:200, 200] = LETHAL
    cost[100, 100:201] = cost[200, 100:201] = LETHAL
    cfg = EXACT if not hierarchical else GlobalPlannerConfig(hierarchical_min_cells=1)
    with pytest.raises(NoValidPathCouldBeFound, match="no traversable path"):
        GlobalPlanner(cfg).plan(grid_costmap(cost), at(20, 20), at(150, 150))


def test_cost_aware_path_keeps_away_from_high_cost():
    cost = np.zeros((30, 30))
    cost[10:20, :] = 200  # an expensive band the straight path would cross
    cost[10:20, 8:13] = 0  # with a free passage just beside it
    plan = GlobalPlanner(EXACT).plan(grid_costmap(cost), at(5, 5), at(25, 5))
    cols = ((plan.poses[:, 0] / RES) - 0.5).round().astype(int)
    rows = ((plan.poses[:, 1] / RES) - 0.5).round().astype(int)
    inside_band = (rows >= 10) & (rows < 20)
    assert ((cols[inside_band] >= 8) & (cols[inside_band] < 13)).all()


def test_coarse_to_fine_is_close_to_the_exact_cost_on_an_office_map():
    cfg, robot = PlannerConfig(), RobotDescription()
    rng = np.random.default_rng(3)
    cm = global_costmap(office_map(400, RES, rng), cfg, robot)
    free = np.argwhere(cm.cost == 0)
    fast = GlobalPlanner(cfg.global_planner)
    exact = GlobalPlanner(EXACT)
    ratios = []
    for _ in range(6):
        a, b = free[rng.integers(len(free), size=2)]
        start, goal = at(*a), at(*b)
        ratios.append(
            fast.plan(cm, start, goal).cost / exact.plan(cm, start, goal).cost
        )
    assert min(ratios) >= 1.0 - 1e-9
    # The corridor (one block each side) can miss the optimum by a little.
    assert max(ratios) <= 1.10


def test_planning_past_the_budget_raises_timeout():
    ticks = iter(np.arange(0.0, 100.0, 3.0))
    cfg = msgspec.structs.replace(EXACT, timeout_s=2.0)
    planner = GlobalPlanner(cfg, clock=lambda: float(next(ticks)))
    with pytest.raises(PlanningTimeout, match="budget 2.0 s"):
        planner.plan(grid_costmap(np.zeros((20, 20))), at(2, 2), at(15, 15))


def test_path_blocked_sees_a_new_obstacle_on_the_path():
    cost = np.zeros((30, 30), dtype=np.uint8)
    cm = grid_costmap(cost)
    plan = GlobalPlanner(EXACT).plan(cm, at(5, 5), at(5, 25))
    assert not path_blocked(cm, plan.poses)
    cost[4:7, 15] = LETHAL
    blocked = grid_costmap(cost)
    assert path_blocked(blocked, plan.poses)
    past = int(np.argmax(plan.poses[:, 0] > 16 * RES))
    assert not path_blocked(blocked, plan.poses, from_index=past)


def test_unknown_algorithm_is_rejected():
    fields = msgspec.structs.asdict(EXACT) | {"algorithm": "rrt"}
    with pytest.raises(InvalidInput, match="'rrt'"):
        GlobalPlanner(types.SimpleNamespace(**fields))
    with pytest.raises(msgspec.ValidationError, match="algorithm"):
        msgspec.convert({"algorithm": "rrt"}, GlobalPlannerConfig)


def test_coarse_graphs_are_complete_and_the_piece_graph_is_sound():
    """Whenever the fine grid connects start and goal, both coarse graphs find a
    path; the corridor of the block-piece path always holds a fine path."""
    from services.planner.core.coarse import block_path, component_path, corridor_mask
    from services.planner.core.search import GridGraph
    from services.planner.core.traversal import CostFactor

    rng = np.random.default_rng(5)
    connected = 0
    for _ in range(30):
        cost = np.zeros((64, 72), dtype=np.uint8)
        cost[rng.random(cost.shape) < 0.35] = LETHAL
        cost[3, 3] = cost[60, 68] = 0
        factor = CostFactor(cost, 3.0, allow_unknown=False)
        exact = GridGraph(None, factor, RES)
        reachable = exact.shortest_path(
            exact.node(3, 3), exact.node(60, 68), "dijkstra"
        )
        blocks = block_path(factor, (3, 3), (60, 68), 8, RES, "dijkstra", 8.0)
        pieces = component_path(factor, (3, 3), (60, 68), 8, RES, "astar")
        if reachable is None:
            assert pieces is None
            continue
        connected += 1
        assert blocks is not None and pieces is not None
        region = corridor_mask(pieces, 0, 8, cost.shape)
        inside = GridGraph(region, factor, RES)
        found = inside.shortest_path(inside.node(3, 3), inside.node(60, 68), "dijkstra")
        assert found is not None
    assert connected >= 5


def test_a_start_in_the_inscribed_band_is_planned_from():
    """A mark beside the robot (within its inscribed radius, not under its
    centre): the plan leaves from where the robot stands, through the band,
    never through the mark; under the centre it is still StartOccupied."""
    cost = np.zeros((40, 40))
    cost[20, 22] = LETHAL  # 10 cm to the right of the start's cell
    cost[16:25, 17:28] = np.where(cost[16:25, 17:28] == LETHAL, LETHAL, INSCRIBED)
    plan = GlobalPlanner(EXACT).plan(grid_costmap(cost), at(20, 20), at(20, 35))
    assert plan.poses[0, :2] == pytest.approx([at(20, 20).x, at(20, 20).y])
    assert plan.poses[-1, :2] == pytest.approx([at(20, 35).x, at(20, 35).y])
    rows = (plan.poses[:, 1] / RES).astype(int)
    cols = (plan.poses[:, 0] / RES).astype(int)
    assert (cost[rows, cols] != LETHAL).all()
    with pytest.raises(StartOccupied, match="cost 254"):
        GlobalPlanner(EXACT).plan(grid_costmap(cost), at(20, 22), at(20, 35))
