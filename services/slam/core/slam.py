"""The SLAM pipeline: track each scan, keep keyframes and submaps, close loops."""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

import numpy as np

from mecanav.se2 import Pose2, between, compose, wrap_angle
from services.slam.config import SlamConfig
from services.slam.core.delay import DelayEstimate, OdometryDelay
from services.slam.core.errors import ScanError
from services.slam.core.graph import PoseGraph
from services.slam.core.grid import GridUpdate, MapGrid
from services.slam.core.matcher import Match, correlative, refine
from services.slam.core.render import Splat, render, splat
from services.slam.core.scan import endpoints, subsample, within
from services.slam.core.search import branch_and_bound, depth_for_window
from services.slam.core.state import SlamState, check_state
from services.slam.core.submap import Submap


@dataclass(frozen=True, slots=True)
class Trajectory:
    """One pose per scan added: ``stamps_ns`` (N,) int64, ``xyyaw`` (N, 3) map frame."""

    stamps_ns: np.ndarray
    xyyaw: np.ndarray


@dataclass(frozen=True, slots=True)
class SlamStats:
    """Counters a node or benchmark can report."""

    scans: int
    keyframes: int
    submaps: int
    loop_closures: int
    loop_closures_active: int
    loop_searches: int
    optimizations: int
    odometry_overruled: int


class Slam:
    """Online 2D SLAM: hector-style front end on submaps, gtsam pose graph behind.

    Feed scans in time order with :meth:`add_scan`; read :meth:`poses` and
    :meth:`grid` at any time; call :meth:`optimize` once at the end of a log.
    """

    def __init__(self, cfg: SlamConfig) -> None:
        self.cfg = cfg
        sm = cfg.submaps
        self._update = GridUpdate.from_probabilities(
            cfg.update_factor_free,
            cfg.update_factor_occupied,
            sm.probability_min,
            sm.probability_max,
        )
        self._half_extent_m = cfg.laser_max_dist + sm.margin_m
        self._sensor_xy = np.array([cfg.laser.x_m, cfg.laser.y_m])
        self._graph = PoseGraph(cfg.optimizer)
        self._est = np.zeros((0, 3))
        self._travel_m: list[float] = []
        self._submaps: list[Submap] = []
        # Finished submap index -> (anchor pose, splat) of its last render.
        self._splats: dict[int, tuple[np.ndarray, Splat]] = {}
        self._active: list[Submap] = []
        self._cached: deque[Submap] = deque()
        lc = cfg.loop_closure
        self._lc_margin = int(math.ceil(lc.window_m / cfg.map_resolution))
        self._lc_depth = depth_for_window(self._lc_margin)
        self._stamps: list[int] = []
        self._anchor: list[int] = []
        self._rel: list[np.ndarray] = []
        self._pose = np.zeros(3)
        self._last_odom: np.ndarray | None = None
        self._last_delta = np.zeros(3)
        self._delay = OdometryDelay(cfg.odometry)
        self._typical_score: float | None = None
        self._odometry_overruled = 0
        self._closures_pending = 0
        self._loop_searches = 0
        self._optimizations = 0

    # ---- public API -------------------------------------------------------

    def add_scan(
        self,
        stamp_ns: int,
        ranges_m: np.ndarray,
        angles_rad: np.ndarray,
        odom_pose: Pose2 | None = None,
    ) -> Pose2:
        """Track one scan and return its map-frame pose estimate.

        Parameters
        ----------
        stamp_ns : scan stamp, ns; must increase from scan to scan.
        ranges_m, angles_rad : (N,) beam ranges (m, non-finite = no return) and
            angles (rad) in the laser frame.
        odom_pose : the odometry pose (odom frame) at ``stamp_ns +
            odometry_offset_ns``, if any.
        """
        if self._stamps and stamp_ns <= self._stamps[-1]:
            raise ScanError(
                f"expected scan stamps to increase, got {stamp_ns} ns after "
                f"{self._stamps[-1]} ns in Slam.add_scan"
            )
        cfg = self.cfg
        points = endpoints(
            ranges_m, angles_rad, cfg.laser_min_dist, cfg.laser_max_dist, cfg.laser
        )
        odom = None if odom_pose is None else odom_pose.as_array()
        if not self._stamps:
            pose = np.zeros(3)
        else:
            pose = self._track(odom, points)
        if odom is not None:
            self._last_odom = odom
        if self._stamps:
            self._last_delta = between(self._pose, pose)
        if odom is not None and self.cfg.odometry.estimate_delay:
            self._delay.add(stamp_ns, float(odom[2]), float(self._last_delta[2]))
        else:
            self._delay.forget_chain()
        self._pose = pose
        if self._needs_keyframe(pose) and len(points) > 0:
            self._add_keyframe(pose, points)
        kf = self._est.shape[0] - 1
        self._stamps.append(int(stamp_ns))
        self._anchor.append(kf)
        self._rel.append(between(self._est[kf], self._pose) if kf >= 0 else pose)
        return Pose2.from_array(self._pose)

    @property
    def odometry_offset_ns(self) -> int:
        """Where the odometry for the next scan is to be looked up, relative
        to its stamp: the fitted delay of the odometry (0 until fitted)."""
        return self._delay.offset_ns

    @property
    def odometry_delay(self) -> DelayEstimate | None:
        """The latest fit of the odometry's delay, None before one."""
        return self._delay.estimate

    def optimize(self) -> None:
        """Optimise the pose graph now (a replay calls this once at the end)."""
        if self._graph.size > 1:
            self._apply(self._graph.optimize())
            self._optimizations += 1
        self._closures_pending = 0

    def poses(self) -> Trajectory:
        """Every scan's pose: its keyframe's optimised pose composed with the
        scan's offset from that keyframe."""
        if not self._stamps:
            return Trajectory(np.zeros(0, np.int64), np.zeros((0, 3)))
        anchor = np.array(self._anchor)
        rel = np.array(self._rel)
        xyyaw = rel.copy()
        has = anchor >= 0
        xyyaw[has] = compose(self._est[anchor[has]], rel[has])
        return Trajectory(np.array(self._stamps, dtype=np.int64), xyyaw)

    def grid(self) -> MapGrid:
        """The map re-rendered from the submaps at their anchors' optimised poses.

        Every keyframe sits in two consecutive submaps, so the even-numbered
        ones hold each keyframe exactly once. A finished submap whose anchor
        has not moved since the last render is not splatted again.
        """
        cfg = self.cfg
        size = cfg.map_size
        origin = (
            -np.array([cfg.map_start_x, cfg.map_start_y]) * size * cfg.map_resolution
        )
        splats = []
        for s in self._submaps:
            if s.index % 2:
                continue
            anchor = self._est[s.anchor]
            kept = self._splats.get(s.index)
            if kept is not None and np.array_equal(kept[0], anchor):
                splats.append(kept[1])
                continue
            g = s.grid
            placed = splat(
                g.logodds,
                g.origin,
                g.resolution_m,
                anchor,
                cfg.map_resolution,
                origin,
            )
            if s.finished:  # an active submap's grid changes with each keyframe
                self._splats[s.index] = (anchor.copy(), placed)
            splats.append(placed)
        return render(splats, (size, size), cfg.map_resolution, origin, self._update)

    def state(self) -> SlamState:
        """A copy of everything this Slam holds (:meth:`restore` takes it back)."""
        return SlamState(
            graph=self._graph.state(),
            submaps=[s.state() for s in self._submaps],
            active=[s.index for s in self._active],
            stamps_ns=np.array(self._stamps, dtype=np.int64),
            anchor=np.array(self._anchor, dtype=np.int64),
            rel=np.array(self._rel, dtype=np.float64).reshape(-1, 3),
            travel_m=np.array(self._travel_m, dtype=np.float64),
            pose=self._pose.copy(),
            last_odom=None if self._last_odom is None else self._last_odom.copy(),
            last_delta=self._last_delta.copy(),
            closures_pending=self._closures_pending,
            loop_searches=self._loop_searches,
            optimizations=self._optimizations,
        )

    @staticmethod
    def restore(cfg: SlamConfig, state: SlamState) -> Slam:
        """A Slam that goes on from ``state`` as the one that made it would.

        Raises ``StateError`` when the parts of ``state`` do not fit together.
        """
        check_state(state)
        slam = Slam(cfg)
        slam._graph = PoseGraph.restore(cfg.optimizer, state.graph)
        slam._est = slam._graph.estimate()
        slam._submaps = [
            Submap.restore(s, cfg.map_resolution, slam._update) for s in state.submaps
        ]
        slam._active = [slam._submaps[i] for i in state.active]
        slam._stamps = [int(t) for t in state.stamps_ns]
        slam._anchor = [int(a) for a in state.anchor]
        slam._rel = [np.array(r, dtype=np.float64) for r in state.rel]
        slam._travel_m = [float(d) for d in state.travel_m]
        slam._pose = np.array(state.pose, dtype=np.float64)
        slam._last_odom = (
            None
            if state.last_odom is None
            else np.array(state.last_odom, dtype=np.float64)
        )
        slam._last_delta = np.array(state.last_delta, dtype=np.float64)
        slam._closures_pending = int(state.closures_pending)
        slam._loop_searches = int(state.loop_searches)
        slam._optimizations = int(state.optimizations)
        return slam

    def forget_odometry(self) -> None:
        """Predict the next scan at the current pose and take odometry from
        there on (after a resume in a new odometry frame)."""
        self._last_odom = None
        self._last_delta = np.zeros(3)

    def stats(self) -> SlamStats:
        return SlamStats(
            scans=len(self._stamps),
            keyframes=self._est.shape[0],
            submaps=len(self._submaps),
            loop_closures=self._graph.loop_count,
            loop_closures_active=self._graph.active_loops,
            loop_searches=self._loop_searches,
            optimizations=self._optimizations,
            odometry_overruled=self._odometry_overruled,
        )

    # ---- front end --------------------------------------------------------

    def _predict(self, odom: np.ndarray | None) -> np.ndarray:
        if odom is not None and self._last_odom is not None:
            return compose(self._pose, between(self._last_odom, odom))
        if odom is None:
            return compose(self._pose, self._last_delta)
        return self._pose.copy()

    def _track(self, odom: np.ndarray | None, points: np.ndarray) -> np.ndarray:
        """The scan's pose: matched around the odometry's prediction; when
        that match scores far below the typical score, also around the scans'
        own constant-velocity guess (odometry that froze, jumped or slipped
        for a step), and the clearly better match wins."""
        predicted = self._predict(odom)
        if not self._active or len(points) == 0:
            return predicted
        pts = subsample(points, self.cfg.front_end.max_points)
        has_odom = odom is not None
        match = self._match(predicted, pts, has_odom, between(self._pose, predicted))
        oc = self.cfg.odometry
        typical = self._typical_score
        if (
            has_odom
            and oc.check_steps
            and typical is not None
            and match.score < oc.doubt_score_ratio * typical
        ):
            guess = compose(self._pose, self._last_delta)
            own = self._match(guess, pts, False, self._last_delta)
            if own.score > match.score + oc.prefer_scans_by:
                match = own
                self._odometry_overruled += 1
        self._typical_score = (
            match.score
            if typical is None
            else typical + oc.score_smoothing * (match.score - typical)
        )
        return compose(self._est[self._active[0].anchor], match.pose)

    def _match(
        self, predicted: np.ndarray, pts: np.ndarray, has_odom: bool, motion: np.ndarray
    ) -> Match:
        """Correlative search around ``predicted`` in a window that widens
        with the predicted ``motion``, then Gauss-Newton pulled towards it;
        the match in the first active submap's frame."""
        fe = self.cfg.front_end
        submap = self._active[0]
        predicted_local = between(self._est[submap.anchor], predicted)
        local = predicted_local
        if fe.correlative_search:
            local = correlative(
                submap.grid,
                pts,
                local,
                min(
                    fe.window_max_m,
                    fe.window_m + fe.window_m_per_m * math.hypot(motion[0], motion[1]),
                ),
                min(
                    fe.window_max_rad,
                    fe.window_rad + fe.window_rad_per_rad * abs(motion[2]),
                ),
                fe.angle_step_rad,
                fe.translation_cost,
                fe.rotation_cost,
            ).pose
        return refine(
            submap.grid,
            pts,
            local,
            fe.gauss_newton_iterations,
            fe.translation_weight
            if has_odom
            else fe.translation_weight_without_odometry,
            fe.rotation_weight if has_odom else fe.rotation_weight_without_odometry,
            predicted_local,
        )

    def _needs_keyframe(self, pose: np.ndarray) -> bool:
        if self._est.shape[0] == 0:
            return True
        d = between(self._est[-1], pose)
        return bool(
            math.hypot(d[0], d[1]) >= self.cfg.map_update_distance_thresh
            or abs(d[2]) >= self.cfg.map_update_angle_thresh
        )

    # ---- keyframes, submaps, loops ---------------------------------------

    def _add_keyframe(self, pose: np.ndarray, points: np.ndarray) -> None:
        j = self._graph.add_node(pose)
        self._est = np.vstack([self._est, pose[None]])
        if j > 0:
            step = between(self._est[j - 1], pose)
            self._graph.add_odometry(j - 1, j, step)
            self._travel_m.append(self._travel_m[-1] + math.hypot(step[0], step[1]))
        else:
            self._travel_m.append(0.0)
        self._insert(j, pose, points)
        lc = self.cfg.loop_closure
        if lc.enabled and j % lc.every_n_keyframes == 0:
            self._search_loops(j, pose, points)
        if self._closures_pending >= self.cfg.optimizer.optimize_every_n_closures:
            self.optimize()

    def _insert(self, j: int, pose: np.ndarray, points: np.ndarray) -> None:
        sm = self.cfg.submaps
        half = sm.keyframes_per_submap // 2
        if not self._active or len(self._active[-1].keyframes) >= half:
            if len(self._active) == 2:
                self._active.pop(0).finish()
            new = Submap.empty(
                len(self._submaps),
                j,
                self._half_extent_m,
                self.cfg.map_resolution,
                self._update,
            )
            self._submaps.append(new)
            self._active.append(new)
        for submap in self._active:
            local = between(self._est[submap.anchor], pose)
            submap.insert(j, local, points, self._sensor_xy)
            if submap.anchor != j:
                self._graph.add_submap(submap.anchor, j, local)

    def _search_loops(self, j: int, pose: np.ndarray, points: np.ndarray) -> None:
        """Try the nearest finished submaps not tried in the last few keyframes;
        old ones (real loops) before recent ones."""
        lc = self.cfg.loop_closure
        done = [s for s in self._submaps if s.finished]
        if not done:
            return
        local = np.zeros((len(done), 3))
        local[:, :2] = [s.centroid_local() for s in done]
        anchors = self._est[[s.anchor for s in done]]
        centres = compose(anchors, local)
        dist = np.hypot(centres[:, 0] - pose[0], centres[:, 1] - pose[1])
        near = []
        for s, d in zip(done, dist.tolist(), strict=True):
            if d <= lc.search_radius_m and j - s.last_tried >= lc.retry_after_keyframes:
                old = j - s.keyframes[-1] > lc.local_gap_keyframes
                near.append((not old, d, s.index, s))
        near.sort(key=lambda c: c[:3])
        pts = subsample(within(points, self._sensor_xy, lc.max_range_m), lc.max_points)
        if len(pts) < 10:
            return
        for *_, s in near[: lc.max_candidates]:
            s.last_tried = j
            self._loop_searches += 1
            self._match_submap(j, pose, pts, s)

    def _match_submap(
        self, j: int, pose: np.ndarray, pts: np.ndarray, s: Submap
    ) -> None:
        lc = self.cfg.loop_closure
        fe = self.cfg.front_end
        pre = s.precomputed(self._lc_depth, self._lc_margin)
        self._remember(s)
        local = between(self._est[s.anchor], pose)
        travel = self._travel_m[j] - self._travel_m[s.keyframes[-1]]
        window_m = min(lc.window_m, lc.window_min_m + lc.window_m_per_m * travel)
        window_rad = min(
            lc.window_rad, lc.window_min_rad + lc.window_rad_per_m * travel
        )
        found = branch_and_bound(
            pre, pts, local, window_m, window_rad, lc.angle_step_rad, lc.min_score
        )
        if found is None:
            return
        match = refine(s.grid, pts, found.pose, fe.gauss_newton_iterations, 0.0, 0.0)
        if match.score < lc.min_score:
            return
        rel = match.pose.copy()
        rel[2] = float(wrap_angle(rel[2]))
        self._graph.add_loop(s.anchor, j, rel)
        self._closures_pending += 1

    def _remember(self, s: Submap) -> None:
        if s in self._cached:
            self._cached.remove(s)
        self._cached.append(s)
        while len(self._cached) > self.cfg.loop_closure.cached_submaps:
            self._cached.popleft().drop_precomputed()

    def _apply(self, est: np.ndarray) -> None:
        """Adopt optimised keyframe poses; the current pose moves with the last one."""
        rel = between(self._est[-1], self._pose)
        self._est = est
        self._pose = compose(est[-1], rel)
