"""Pose-graph back end: loop closure on a drifting square, robust kernel vs a lie."""

from __future__ import annotations

import math

import numpy as np
import pytest

from mecanav.se2 import between, compose
from services.slam.config import OptimizerConfig
from services.slam.core.graph import PoseGraph


def _square(n_side: int = 10, side_m: float = 5.0) -> np.ndarray:
    """Poses around a square, turning 90° at each corner, back at the start."""
    step = side_m / n_side
    poses = [np.zeros(3)]
    for k in range(4 * n_side):
        turn = math.pi / 2 if (k + 1) % n_side == 0 else 0.0
        poses.append(compose(poses[-1], np.array([step, 0.0, turn])))
    return np.array(poses)


def _graph(truth: np.ndarray, drift_rad: float, cfg: OptimizerConfig) -> PoseGraph:
    """Chain the truth's steps with a yaw drift per step into a graph."""
    graph = PoseGraph(cfg)
    pose = truth[0].copy()
    graph.add_node(pose)
    for i in range(1, len(truth)):
        step = between(truth[i - 1], truth[i]) + np.array([0.0, 0.0, drift_rad])
        pose = compose(pose, step)
        graph.add_node(pose)
        graph.add_odometry(i - 1, i, step)
    return graph


def test_a_loop_closure_brings_the_drifted_end_back_within_2cm():
    truth = _square()
    graph = _graph(truth, math.radians(0.5), OptimizerConfig())
    end = len(truth) - 1
    before = np.hypot(*(graph.estimate()[end, :2] - truth[end, :2]))
    graph.add_loop(0, end, between(truth[0], truth[end]))
    est = graph.optimize()
    after = np.hypot(*(est[end, :2] - truth[end, :2]))
    assert before > 0.5
    assert after < 0.02


NO_SCREEN = {"outlier_m": 1e9, "outlier_rad": 1e9}


def _with_a_lie(cfg: OptimizerConfig, lie: bool = True) -> float:
    """Five true closures across the square and one claiming the far corner
    sits 1.8 m and 17° off; returns the worst position error after solving."""
    truth = _square()
    graph = _graph(truth, math.radians(0.3), cfg)
    end = len(truth) - 1
    for i, j in [(0, end), (1, end - 1), (0, 10), (10, 20), (20, 30)]:
        graph.add_loop(i, j, between(truth[i], truth[j]))
    if lie:
        wrong = between(truth[0], truth[20]) + np.array([1.5, -1.0, 0.3])
        graph.add_loop(0, 20, wrong)
    est = graph.optimize()
    return float(np.hypot(*(est[:, :2] - truth[:, :2]).T).max())


def test_plain_least_squares_is_bent_by_one_false_closure():
    assert _with_a_lie(OptimizerConfig(robust_kernel="none", **NO_SCREEN)) > 0.2


@pytest.mark.parametrize("kernel", ["huber", "cauchy"])
def test_robust_kernel_alone_limits_the_damage_of_a_false_closure(kernel):
    plain = _with_a_lie(OptimizerConfig(robust_kernel="none", **NO_SCREEN))
    robust = _with_a_lie(OptimizerConfig(robust_kernel=kernel, **NO_SCREEN))
    assert robust < 0.5 * plain


def test_default_back_end_switches_the_false_closure_off_and_keeps_the_map():
    honest = _with_a_lie(OptimizerConfig(), lie=False)
    assert honest < 0.03
    assert _with_a_lie(OptimizerConfig()) == pytest.approx(honest, abs=1e-4)
