"""The simulated world: a static map plus boxes, circles and moving boxes.

The map's solid cells and the extra obstacles together are the world's truth:
what the lidar sees, what the robot collides with, and what
:meth:`World.occupancy_at` rasterises for scoring maps against.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Literal

import numpy as np

from mecanav.mapfile import GridMap
from mecanav.se2 import Pose2

from . import raycast
from .errors import WorldError


@dataclass(frozen=True, slots=True)
class Box:
    """A fixed rectangle centred at (x, y), turned by ``yaw``; sizes in metres."""

    x: float
    y: float
    length_m: float
    width_m: float
    yaw: float = 0.0


@dataclass(frozen=True, slots=True)
class Circle:
    """A fixed round obstacle (a post, a bin): centre and radius in metres."""

    x: float
    y: float
    radius_m: float


@dataclass(frozen=True, slots=True)
class MovingBox:
    """A box that travels along waypoints at a constant speed.

    With ``closed`` it goes round the polygon; otherwise it walks to the last
    waypoint and back. ``waypoints`` is (K, 2) metres in the world frame.
    With ``yields`` it waits, as a person would, while its next step would
    bring it within ``yield_gap_m`` of the robot (the robot can still drive
    into it); without, it keeps to its timetable whatever is in its way (a
    forklift on rails).
    """

    waypoints: tuple[tuple[float, float], ...]
    length_m: float
    width_m: float
    speed_m_s: float
    yaw: float = 0.0
    closed: bool = False
    yields: bool = False
    yield_gap_m: float = 0.1
    _cum: np.ndarray = field(init=False, repr=False, compare=False)
    _points: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        points = np.asarray(self.waypoints, dtype=float)
        if points.ndim != 2 or points.shape[1] != 2 or points.shape[0] < 1:
            raise WorldError(
                f"MovingBox.waypoints: expected (K, 2) points, got {points.shape}"
            )
        if self.closed and points.shape[0] > 1:
            points = np.vstack([points, points[:1]])
        else:
            points = np.vstack([points, points[-2::-1]])
        seg = np.hypot(*np.diff(points, axis=0).T)
        object.__setattr__(self, "_points", points)
        object.__setattr__(self, "_cum", np.concatenate([[0.0], np.cumsum(seg)]))

    def centres_at(self, t_s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Centre (x, y) in metres at each time in ``t_s`` (seconds)."""
        total = self._cum[-1]
        if total <= 0.0:
            shape = np.shape(t_s)
            return (
                np.full(shape, self._points[0, 0]),
                np.full(shape, self._points[0, 1]),
            )
        s = np.mod(self.speed_m_s * np.asarray(t_s, dtype=float), total)
        return (
            np.interp(s, self._cum, self._points[:, 0]),
            np.interp(s, self._cum, self._points[:, 1]),
        )


ContactKind = Literal["map", "box", "circle", "moving_box"]


@dataclass(frozen=True, slots=True)
class Contact:
    """What the footprint touched; ``index`` counts within its kind's list."""

    kind: ContactKind
    index: int


def _rect_overlaps_rect(
    a: Pose2, a_half: tuple[float, float], b: Pose2, b_half: tuple[float, float]
) -> bool:
    """Separating-axis test for two oriented rectangles (half sizes in metres)."""
    dx = b.x - a.x
    dy = b.y - a.y
    ca, sa = math.cos(a.yaw), math.sin(a.yaw)
    cb, sb = math.cos(b.yaw), math.sin(b.yaw)
    a_axes = ((ca, sa), (-sa, ca))
    b_axes = ((cb, sb), (-sb, cb))
    axes = a_axes + b_axes
    for ux, uy in axes:
        ra = sum(
            h * abs(ux * ex + uy * ey)
            for h, (ex, ey) in zip(a_half, a_axes, strict=True)
        )
        rb = sum(
            h * abs(ux * ex + uy * ey)
            for h, (ex, ey) in zip(b_half, b_axes, strict=True)
        )
        if abs(dx * ux + dy * uy) > ra + rb:
            return False
    return True


def _dilate_square(mask: np.ndarray, k: int) -> np.ndarray:
    """Cells with a True cell within Chebyshev distance ``k`` (summed-area table)."""
    rows, cols = mask.shape
    sat = np.zeros((rows + 1, cols + 1), dtype=np.int64)
    sat[1:, 1:] = np.cumsum(np.cumsum(mask, axis=0), axis=1)
    r0 = np.clip(np.arange(rows) - k, 0, rows)
    r1 = np.clip(np.arange(rows) + k + 1, 0, rows)
    c0 = np.clip(np.arange(cols) - k, 0, cols)
    c1 = np.clip(np.arange(cols) + k + 1, 0, cols)
    total = (
        sat[np.ix_(r1, c1)]
        - sat[np.ix_(r0, c1)]
        - sat[np.ix_(r1, c0)]
        + sat[np.ix_(r0, c0)]
    )
    return total > 0


class World:
    """Static solid cells from a map plus extra obstacles, queried at a time.

    Parameters
    ----------
    grid : the map; cells ≥ ``solid_min`` are solid, unknown cells are empty.
    boxes, circles, moving : obstacles that exist in the world but not in the map.
    solid_min : occupancy value from which a map cell stops beams and robots.
    """

    def __init__(
        self,
        grid: GridMap,
        *,
        boxes: Sequence[Box] = (),
        circles: Sequence[Circle] = (),
        moving: Sequence[MovingBox] = (),
        solid_min: int = 50,
    ) -> None:
        self.grid = grid
        self.boxes = tuple(boxes)
        self.circles = tuple(circles)
        self.moving = tuple(moving)
        self.solid = np.asarray(grid.cells) >= solid_min
        self.solid.setflags(write=False)
        self._padded = np.pad(self.solid, 1)
        self._clearance = raycast.clearance_cells(self.solid)
        self._near_cells = -1
        self._near: np.ndarray | None = None
        o = grid.origin
        self._ox, self._oy = o.x, o.y
        self._oc, self._os = math.cos(o.yaw), math.sin(o.yaw)
        self._oyaw = o.yaw
        self._box = self._box_arrays(self.boxes)
        self._circ = self._circle_arrays(self.circles)
        # Seconds each mover has waited for the robot: it is where its
        # timetable puts it that long ago.
        self._waited_s = np.zeros(len(self.moving))
        self._mov_half = (
            np.array([m.length_m / 2 for m in self.moving]),
            np.array([m.width_m / 2 for m in self.moving]),
            np.array([m.yaw for m in self.moving]),
        )

    def add(self, obstacle: Box | Circle) -> None:
        """Put a fixed obstacle into the world from now on (``sim/spawn``)."""
        if isinstance(obstacle, Box):
            self.boxes = (*self.boxes, obstacle)
            self._box = self._box_arrays(self.boxes)
        elif isinstance(obstacle, Circle):
            self.circles = (*self.circles, obstacle)
            self._circ = self._circle_arrays(self.circles)
        else:
            raise WorldError(
                f"World.add: expected a Box or a Circle, got {type(obstacle).__name__}"
            )

    @staticmethod
    def _circle_arrays(circles: Sequence[Circle]) -> tuple[np.ndarray, ...]:
        return (
            np.array([c.x for c in circles]),
            np.array([c.y for c in circles]),
            np.array([c.radius_m for c in circles]),
        )

    @staticmethod
    def _box_arrays(boxes: Sequence[Box]) -> tuple[np.ndarray, ...]:
        return (
            np.array([b.x for b in boxes]),
            np.array([b.y for b in boxes]),
            np.array([b.yaw for b in boxes]),
            np.array([b.length_m / 2 for b in boxes]),
            np.array([b.width_m / 2 for b in boxes]),
        )

    def to_grid(self, x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """World metres → the grid's frame (metres from cell (0, 0)'s corner)."""
        wx = np.asarray(x) - self._ox
        wy = np.asarray(y) - self._oy
        return self._oc * wx + self._os * wy, -self._os * wx + self._oc * wy

    def cast(
        self,
        x: np.ndarray,
        y: np.ndarray,
        angle: np.ndarray,
        t_s: np.ndarray,
        max_range_m: float,
    ) -> raycast.Hits:
        """Cast beams from world points at world angles; ``t_s`` places movers."""
        gx, gy = self.to_grid(x, y)
        hits = raycast.cast_grid(
            self.solid,
            self.grid.resolution_m,
            gx,
            gy,
            np.asarray(angle) - self._oyaw,
            max_range_m,
            padded=self._padded,
            clearance=self._clearance,
        )
        if self.circles:
            cx, cy, r = self._circ
            hits = hits.nearest(
                raycast.cast_circles(x, y, angle, cx, cy, r, max_range_m)
            )
        if self.boxes:
            bx, by, byaw, bl, bw = self._box
            hits = hits.nearest(
                raycast.cast_boxes(x, y, angle, bx, by, byaw, bl, bw, max_range_m)
            )
        if self.moving:
            mx, my = self.moving_centres(np.asarray(t_s, dtype=float))
            ml, mw, myaw = self._mov_half
            hits = hits.nearest(
                raycast.cast_boxes(x, y, angle, mx, my, myaw, ml, mw, max_range_m)
            )
        return hits

    def moving_centres(self, t_s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(N, M) centres of the M moving boxes at N times."""
        t = np.atleast_1d(t_s)
        waited = zip(self.moving, self._waited_s, strict=True)
        xs, ys = zip(*(m.centres_at(t - w) for m, w in waited), strict=True)
        return np.stack(xs, axis=1), np.stack(ys, axis=1)

    def _mover_pose(self, i: int, t_s: float) -> Pose2:
        mover = self.moving[i]
        mx, my = mover.centres_at(np.array([t_s - self._waited_s[i]]))
        return Pose2(x=float(mx[0]), y=float(my[0]), yaw=mover.yaw)

    def hold_yielding_movers(
        self, robot: Pose2, length_m: float, width_m: float, t_s: float, dt_s: float
    ) -> None:
        """Keep every yielding mover where it is for ``dt_s`` when its position
        at ``t_s`` would come within its gap of the robot's rectangle."""
        for i, mover in enumerate(self.moving):
            if not mover.yields:
                continue
            gap = mover.yield_gap_m
            half = (length_m / 2.0 + gap, width_m / 2.0 + gap)
            other = self._mover_pose(i, t_s)
            if _rect_overlaps_rect(
                robot, half, other, (mover.length_m / 2, mover.width_m / 2)
            ):
                self._waited_s[i] += dt_s

    def footprint_contact(
        self,
        pose: Pose2,
        length_m: float,
        width_m: float,
        t_s: float,
        samples: np.ndarray,
    ) -> Contact | None:
        """What a rectangle at ``pose`` touches at time ``t_s``, or None.

        ``samples`` are (K, 2) points of the footprint in its own frame, at most
        half a cell apart, checked against the map's solid cells.
        """
        half = (length_m / 2.0, width_m / 2.0)
        reach = math.hypot(*half)
        c, s = math.cos(pose.yaw), math.sin(pose.yaw)
        if self._map_may_touch(pose, reach):
            px = pose.x + c * samples[:, 0] - s * samples[:, 1]
            py = pose.y + s * samples[:, 0] + c * samples[:, 1]
            gx, gy = self.to_grid(px, py)
            res = self.grid.resolution_m
            ix = np.floor(gx / res).astype(np.intp)
            iy = np.floor(gy / res).astype(np.intp)
            rows, cols = self.solid.shape
            inside = (ix >= 0) & (ix < cols) & (iy >= 0) & (iy < rows)
            if self.solid[iy[inside], ix[inside]].any():
                return Contact(kind="map", index=0)
        for i, circle in enumerate(self.circles):
            if (
                math.hypot(circle.x - pose.x, circle.y - pose.y)
                > reach + circle.radius_m
            ):
                continue
            # Nearest point of the rectangle to the centre, in the robot frame.
            lx = c * (circle.x - pose.x) + s * (circle.y - pose.y)
            ly = -s * (circle.x - pose.x) + c * (circle.y - pose.y)
            nx = min(max(lx, -half[0]), half[0])
            ny = min(max(ly, -half[1]), half[1])
            if (lx - nx) ** 2 + (ly - ny) ** 2 <= circle.radius_m**2:
                return Contact(kind="circle", index=i)
        for i, box in enumerate(self.boxes):
            box_reach = math.hypot(box.length_m, box.width_m) / 2
            if math.hypot(box.x - pose.x, box.y - pose.y) > reach + box_reach:
                continue
            other = Pose2(x=box.x, y=box.y, yaw=box.yaw)
            if _rect_overlaps_rect(
                pose, half, other, (box.length_m / 2, box.width_m / 2)
            ):
                return Contact(kind="box", index=i)
        for i, mover in enumerate(self.moving):
            other = self._mover_pose(i, t_s)
            if _rect_overlaps_rect(
                pose, half, other, (mover.length_m / 2, mover.width_m / 2)
            ):
                return Contact(kind="moving_box", index=i)
        return None

    def _map_may_touch(self, pose: Pose2, reach_m: float) -> bool:
        """False when no solid cell lies within ``reach_m`` of the pose (cheap test).

        Uses the solid cells dilated by a square of half-size ⌈reach/res⌉ + 1
        cells: the square contains the disc, so "not near" is never wrong.
        """
        res = self.grid.resolution_m
        k = math.ceil(reach_m / res) + 1
        if self._near is None or self._near_cells != k:
            self._near = _dilate_square(self.solid, k)
            self._near_cells = k
        wx, wy = pose.x - self._ox, pose.y - self._oy
        gx = self._oc * wx + self._os * wy
        gy = -self._os * wx + self._oc * wy
        ix, iy = math.floor(gx / res), math.floor(gy / res)
        rows, cols = self._near.shape
        if not (0 <= ix < cols and 0 <= iy < rows):
            return True
        return bool(self._near[iy, ix])

    def occupancy_at(self, t_s: float) -> np.ndarray:
        """The truth at time ``t_s`` on the map's grid: int8 100 solid, else the map.

        Obstacle cells (centre inside an obstacle) become 100; the map's own
        values are kept elsewhere (so unknown stays -1).
        """
        cells = np.array(self.grid.cells, dtype=np.int8, copy=True)
        rows, cols = cells.shape
        res = self.grid.resolution_m
        # Cell centres in the world frame.
        gx = (np.arange(cols) + 0.5) * res
        gy = (np.arange(rows) + 0.5) * res
        gxx, gyy = np.meshgrid(gx, gy)
        wx = self._ox + self._oc * gxx - self._os * gyy
        wy = self._oy + self._os * gxx + self._oc * gyy
        shapes: list[tuple[float, float, float, float, float]] = [
            (b.x, b.y, b.yaw, b.length_m / 2, b.width_m / 2) for b in self.boxes
        ]
        for i, m in enumerate(self.moving):
            p = self._mover_pose(i, t_s)
            shapes.append((p.x, p.y, m.yaw, m.length_m / 2, m.width_m / 2))
        for bx, by, byaw, hl, hw in shapes:
            c, s = math.cos(byaw), math.sin(byaw)
            lx = c * (wx - bx) + s * (wy - by)
            ly = -s * (wx - bx) + c * (wy - by)
            cells[(np.abs(lx) <= hl) & (np.abs(ly) <= hw)] = 100
        for circle in self.circles:
            inside = (wx - circle.x) ** 2 + (wy - circle.y) ** 2 <= circle.radius_m**2
            cells[inside] = 100
        return cells
