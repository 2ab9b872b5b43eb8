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

from dataclasses import dataclass

import gtsam
import numpy as np

from mecanav.se2 import between
from services.slam.config import OptimizerConfig

ODOMETRY = 0
SUBMAP = 1


@dataclass(frozen=True, slots=True)
class Edge:
    """A Gaussian constraint: ``rel`` is node ``j`` in the frame of node ``i``;
    ``kind`` is ``ODOMETRY`` or ``SUBMAP``."""

    kind: int
    i: int
    j: int
    rel: np.ndarray


@dataclass(frozen=True, slots=True)
class GraphState:
    """Everything a pose graph holds, as arrays: ``estimate`` (N, 3) and the
    solver's own values ``x, y, cos, sin`` (N, 4, kept to the bit so a restored
    graph solves exactly as the original would); where node 0 is held
    (``prior``, (3,)); the Gaussian edges ``edge_kind`` (E,), ``edge_ij`` (E, 2),
    ``edge_rel`` (E, 3); the loop closures ``loop_ij`` (L, 2), ``loop_rel``
    (L, 3), ``loop_active`` (L,) and how many of them the last solve had seen
    (``solved_loops``)."""

    estimate: np.ndarray
    values: np.ndarray
    prior: np.ndarray
    edge_kind: np.ndarray
    edge_ij: np.ndarray
    edge_rel: np.ndarray
    loop_ij: np.ndarray
    loop_rel: np.ndarray
    loop_active: np.ndarray
    solved_loops: int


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
        self._loop: gtsam.noiseModel.Base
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
        self._edges: list[Edge] = []
        self._prior_pose = np.zeros(3)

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
            self._add_prior(pose)
        self._estimate = np.vstack([self._estimate, np.asarray(pose, float)[None]])
        return i

    def _add_prior(self, pose: np.ndarray) -> None:
        self._prior_pose = np.array(pose, dtype=np.float64)
        self._base.add(
            gtsam.PriorFactorPose2(0, gtsam.Pose2(*map(float, pose)), self._prior)
        )

    def _between(self, kind: int, i: int, j: int, rel: np.ndarray) -> None:
        rel = np.array(rel, dtype=np.float64)
        noise = self._odometry if kind == ODOMETRY else self._submap
        self._base.add(
            gtsam.BetweenFactorPose2(i, j, gtsam.Pose2(*map(float, rel)), noise)
        )
        self._edges.append(Edge(kind, i, j, rel))

    def add_odometry(self, i: int, j: int, rel: np.ndarray) -> None:
        """Constraint from the front end between consecutive keyframes."""
        self._between(ODOMETRY, i, j, rel)

    def add_submap(self, anchor: int, j: int, rel: np.ndarray) -> None:
        """Constraint holding keyframe ``j`` where it was inserted in a submap."""
        self._between(SUBMAP, anchor, j, rel)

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

    def state(self) -> GraphState:
        """A copy of the graph as arrays (:meth:`restore` rebuilds it)."""
        return GraphState(
            estimate=self.estimate(),
            values=np.array(
                [
                    (p.x(), p.y(), p.rotation().c(), p.rotation().s())
                    for p in (self._values.atPose2(i) for i in range(self.size))
                ]
            ).reshape(-1, 4),
            prior=self._prior_pose.copy(),
            edge_kind=np.array([e.kind for e in self._edges], dtype=np.int64),
            edge_ij=np.array([(e.i, e.j) for e in self._edges], np.int64).reshape(
                -1, 2
            ),
            edge_rel=np.array([e.rel for e in self._edges]).reshape(-1, 3),
            loop_ij=np.array([lp[:2] for lp in self.loops], np.int64).reshape(-1, 2),
            loop_rel=np.array([lp[2] for lp in self.loops]).reshape(-1, 3),
            loop_active=np.array(self._active, dtype=bool),
            solved_loops=self._solved_count,
        )

    @staticmethod
    def restore(cfg: OptimizerConfig, state: GraphState) -> PoseGraph:
        """The graph :meth:`state` described, solved no further."""
        graph = PoseGraph(cfg)
        for i, (x, y, c, s) in enumerate(state.values.tolist()):
            graph._values.insert(
                i, gtsam.Pose2(gtsam.Rot2.fromCosSin(c, s), np.array([x, y]))
            )
        graph._estimate = np.array(state.estimate, dtype=np.float64).reshape(-1, 3)
        if graph.size:
            graph._add_prior(state.prior)
        for kind, (i, j), rel in zip(
            state.edge_kind.tolist(),
            state.edge_ij.tolist(),
            state.edge_rel,
            strict=True,
        ):
            graph._between(kind, i, j, rel)
        for (a, j), rel in zip(state.loop_ij.tolist(), state.loop_rel, strict=True):
            graph.add_loop(a, j, rel)
        graph._active = [bool(v) for v in state.loop_active]
        graph._solved_count = int(state.solved_loops)
        return graph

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
