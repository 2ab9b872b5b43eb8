"""Pose-graph back end on gtsam: Pose2 nodes, between factors, robust loop closures.

Nodes are keyframe poses in the map frame. Sequential and submap constraints
carry Gaussian noise; loop-closure constraints are wrapped in an M-estimator
(``noiseModel.Robust``) so a wrong one is down-weighted instead of bending the
whole map (Sünderhauf & Protzel 2012 discuss why plain least squares cannot
survive one false positive). Solved with Levenberg-Marquardt from the current
estimate.
"""

from __future__ import annotations

import gtsam
import numpy as np

from services.slam.config import OptimizerConfig


class PoseGraph:
    """Keyframe pose graph; node ids are consecutive integers from 0."""

    def __init__(self, cfg: OptimizerConfig) -> None:
        self.cfg = cfg
        self._graph = gtsam.NonlinearFactorGraph()
        self._values = gtsam.Values()
        self._estimate = np.zeros((0, 3))
        self._prior = gtsam.noiseModel.Diagonal.Sigmas(np.array([1e-3, 1e-3, 1e-4]))
        self._odometry = gtsam.noiseModel.Diagonal.Sigmas(
            np.array([cfg.odometry_sigma_m, cfg.odometry_sigma_m, cfg.odometry_sigma_rad])
        )
        self._submap = gtsam.noiseModel.Diagonal.Sigmas(
            np.array([cfg.submap_sigma_m, cfg.submap_sigma_m, cfg.submap_sigma_rad])
        )
        loop = gtsam.noiseModel.Diagonal.Sigmas(
            np.array([cfg.loop_sigma_m, cfg.loop_sigma_m, cfg.loop_sigma_rad])
        )
        k = cfg.robust_kernel_scale
        match cfg.robust_kernel:
            case "cauchy":
                self._loop = gtsam.noiseModel.Robust.Create(
                    gtsam.noiseModel.mEstimator.Cauchy.Create(k), loop
                )
            case "huber":
                self._loop = gtsam.noiseModel.Robust.Create(
                    gtsam.noiseModel.mEstimator.Huber.Create(k), loop
                )
            case _:
                self._loop = loop
        self.loops: list[tuple[int, int, np.ndarray]] = []

    @property
    def loop_count(self) -> int:
        return len(self.loops)

    @property
    def size(self) -> int:
        return self._estimate.shape[0]

    def add_node(self, pose: np.ndarray) -> int:
        """Add a keyframe with initial map-frame pose ``(x, y, yaw)``; returns its id."""
        i = self.size
        self._values.insert(i, gtsam.Pose2(*map(float, pose)))
        if i == 0:
            self._graph.add(gtsam.PriorFactorPose2(0, gtsam.Pose2(*pose), self._prior))
        self._estimate = np.vstack([self._estimate, np.asarray(pose, float)[None]])
        return i

    def _between(self, i: int, j: int, rel: np.ndarray, noise) -> None:
        self._graph.add(
            gtsam.BetweenFactorPose2(i, j, gtsam.Pose2(*map(float, rel)), noise)
        )

    def add_odometry(self, i: int, j: int, rel: np.ndarray) -> None:
        """Constraint from the front end between consecutive keyframes."""
        self._between(i, j, rel, self._odometry)

    def add_submap(self, anchor: int, j: int, rel: np.ndarray) -> None:
        """Constraint holding keyframe ``j`` where it was inserted in a submap."""
        self._between(anchor, j, rel, self._submap)

    def add_loop(self, anchor: int, j: int, rel: np.ndarray) -> None:
        """Robust loop-closure constraint: keyframe ``j`` in submap ``anchor``'s frame."""
        self._between(anchor, j, rel, self._loop)
        self.loops.append((anchor, j, np.array(rel, dtype=np.float64)))

    def estimate(self) -> np.ndarray:
        """(N, 3) current map-frame poses of every node (a copy)."""
        return self._estimate.copy()

    def optimize(self) -> np.ndarray:
        """Run Levenberg-Marquardt from the current estimate; returns the new one."""
        params = gtsam.LevenbergMarquardtParams()
        params.setMaxIterations(self.cfg.max_iterations)
        params.setRelativeErrorTol(1e-6)
        result = gtsam.LevenbergMarquardtOptimizer(
            self._graph, self._values, params
        ).optimize()
        self._values = result
        est = gtsam.utilities.extractPose2(result)
        self._estimate = np.asarray(est, dtype=np.float64).reshape(-1, 3)
        return self.estimate()
