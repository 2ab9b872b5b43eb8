"""What the demo keeps of the run: truth, collisions, AMCL poses, nav results."""

from __future__ import annotations

import threading
from dataclasses import dataclass, field

import numpy as np

from mecanav.runtime import Node
from mecanav.se2 import Pose2
from schemas import Collision, Localization, NavResult, Odometry
from schemas import PoseWithCovarianceStamped as PoseCov


@dataclass
class Recorder:
    """Filled from Zenoh callbacks; read under ``lock``."""

    lock: threading.Lock = field(default_factory=threading.Lock)
    truth: list[tuple[int, float, float, float]] = field(default_factory=list)
    collisions: list[Collision] = field(default_factory=list)
    amcl: list[tuple[int, float, float, float]] = field(default_factory=list)
    amcl_converged: bool = False
    results: dict[str, NavResult] = field(default_factory=dict)

    def attach(self, node: Node) -> None:
        keys = node.keys
        node.subscribe(keys.sim_truth, self._truth)
        node.subscribe(keys.sim_collisions, self._collision)
        node.subscribe(keys.amcl_pose, self._amcl)
        node.subscribe(keys.localization, self._localization)
        node.subscribe(keys.nav_result, self._result)

    def _truth(self, m: Odometry) -> None:
        p = m.pose.pose.to_2d()
        with self.lock:
            self.truth.append((m.stamp_ns, p.x, p.y, p.yaw))

    def _collision(self, m: Collision) -> None:
        with self.lock:
            self.collisions.append(m)

    def _amcl(self, m: PoseCov) -> None:
        p = m.pose.pose.to_2d()
        with self.lock:
            self.amcl.append((m.stamp_ns, p.x, p.y, p.yaw))

    def _localization(self, m: Localization) -> None:
        if m.source == "amcl":
            with self.lock:
                self.amcl_converged = m.state == "converged"

    def _result(self, m: NavResult) -> None:
        with self.lock:
            self.results[m.goal_id] = m

    def truth_array(self) -> np.ndarray:
        """(N, 4) stamp_ns, x, y, yaw of every truth sample so far."""
        with self.lock:
            return np.array(self.truth, dtype=float).reshape(-1, 4)

    def truth_at(self, stamp_ns: int) -> Pose2:
        """The truth sample nearest ``stamp_ns``."""
        t = self.truth_array()
        i = int(np.argmin(np.abs(t[:, 0] - stamp_ns)))
        return Pose2(float(t[i, 1]), float(t[i, 2]), float(t[i, 3]))

    def latest_truth(self) -> Pose2:
        with self.lock:
            _, x, y, yaw = self.truth[-1]
        return Pose2(x, y, yaw)
