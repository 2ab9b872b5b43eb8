"""Pose-graph back end on gtsam: Pose2 nodes, between factors, robust loop closures.

Nodes are keyframe poses in the map frame. Sequential and submap constraints
carry Gaussian noise; loop-closure constraints are wrapped in an M-estimator
(``noiseModel.Robust``) so a wrong one is down-weighted instead of bending the
whole map (Sünderhauf & Protzel 2012 discuss why plain least squares cannot
survive one false positive). Solved with Levenberg-Marquardt from the current
estimate. After each solve, closures the solution still disagrees with by more
than ``outlier_m`` / ``outlier_rad`` are switched off and the graph solved again;
a switched-off closure comes back once the estimate agrees with it (a convex
kernel such as Huber can then pull in a long loop that Cauchy would reject at
first sight, and the check removes what Huber merely damps).
"""

from __future__ import annotations

import gtsam
import numpy as np

from services.slam.config import OptimizerConfig
from services.slam.core.pose import between


class PoseGraph:
    """Keyframe pose graph; node ids are consecutive integers from 0."""

    def __init__(self, cfg: OptimizerConfig) -> None:
        self.cfg = cfg
        self._base = gtsam.NonlinearFactorGraph()
        self._values = gtsam.Values()
        self._estimate = np.zeros((0, 3))
        self._prior = gtsam.noiseModel.Diagonal.Sigmas(np.array([1e-3, 1e-3, 1e-4]))
        self._odometry = gtsam.noiseModel.Diagonal.Sigmas(
            np.array(
                [cfg.odometry_sigma_m, cfg.odometry_sigma_m, cfg.odometry_sigma_rad]
            )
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
        self._active: list[bool] = []
        self._solved_count = 0

    @property
    def loop_count(self) -> int:
        return len(self.loops)

    @property
    def size(self) -> int:
        return self._estimate.shape[0]

    def add_node(self, pose: np.ndarray) -> int:
        """Add a keyframe at map-frame pose ``(x, y, yaw)``; returns its id."""
        i = self.size
        self._values.insert(i, gtsam.Pose2(*map(float, pose)))
        if i == 0:
            self._base.add(gtsam.PriorFactorPose2(0, gtsam.Pose2(*pose), self._prior))
        self._estimate = np.vstack([self._estimate, np.asarray(pose, float)[None]])
        return i

    def _between(self, i: int, j: int, rel: np.ndarray, noise) -> None:
        self._base.add(
            gtsam.BetweenFactorPose2(i, j, gtsam.Pose2(*map(float, rel)), noise)
        )

    def add_odometry(self, i: int, j: int, rel: np.ndarray) -> None:
        """Constraint from the front end between consecutive keyframes."""
        self._between(i, j, rel, self._odometry)

    def add_submap(self, anchor: int, j: int, rel: np.ndarray) -> None:
        """Constraint holding keyframe ``j`` where it was inserted in a submap."""
        self._between(anchor, j, rel, self._submap)

    def add_loop(self, anchor: int, j: int, rel: np.ndarray) -> None:
        """Robust loop closure: keyframe ``j`` in the frame of submap ``anchor``."""
        self.loops.append((anchor, j, np.array(rel, dtype=np.float64)))
        self._active.append(True)

    @property
    def active_loops(self) -> int:
        return int(sum(self._active))

    def estimate(self) -> np.ndarray:
        """(N, 3) current map-frame poses of every node (a copy)."""
        return self._estimate.copy()

    def optimize(self) -> np.ndarray:
        """Solve, switch off closures the solution contradicts, solve again."""
        self._screen()
        self._solve()
        if self._screen():
            self._solve()
        return self.estimate()

    def _screen(self) -> bool:
        """Set each closure active iff the estimate agrees with it; True if any
        closure was switched off."""
        if not self.loops:
            return False
        a = np.array([lp[0] for lp in self.loops])
        j = np.array([lp[1] for lp in self.loops])
        rel = np.array([lp[2] for lp in self.loops])
        err = between(between(self._estimate[a], self._estimate[j]), rel)
        ok = (np.hypot(err[:, 0], err[:, 1]) <= self.cfg.outlier_m) & (
            np.abs(err[:, 2]) <= self.cfg.outlier_rad
        )
        was = np.array(self._active)
        # Before the first solve every closure is given its chance.
        ok[self._solved_count :] = True
        self._active = ok.tolist()
        return bool((was & ~ok).any())

    def _solve(self) -> None:
        graph = gtsam.NonlinearFactorGraph(self._base)
        for (a, j, rel), on in zip(self.loops, self._active, strict=True):
            if on:
                graph.add(
                    gtsam.BetweenFactorPose2(
                        a, j, gtsam.Pose2(*map(float, rel)), self._loop
                    )
                )
        params = gtsam.LevenbergMarquardtParams()
        params.setMaxIterations(self.cfg.max_iterations)
        params.setRelativeErrorTol(1e-6)
        result = gtsam.LevenbergMarquardtOptimizer(
            graph, self._values, params
        ).optimize()
        self._values = result
        est = gtsam.utilities.extractPose2(result)
        self._estimate = np.asarray(est, dtype=np.float64).reshape(-1, 3)
        self._solved_count = len(self.loops)
