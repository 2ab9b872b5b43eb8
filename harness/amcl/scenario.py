"""A synthetic lab to exercise AMCL without the simulator: map, tour, scans, odometry.

Pure numpy. The map is an 8 × 6 m room at 0.05 m with an unknown margin,
a half wall, a cabinet, a pillar and tables seen as their legs, laid out so
no rotation or mirror maps the room onto itself. The robot tours a loop;
scans are ray-cast from the true laser pose with Gaussian noise and random
drop-outs, odometry integrates the true body-frame motion with scale and
heading errors. The bench's later switch to the simulator replaces this
module, not the filter.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from mecanav.se2 import Pose2, wrap_angle
from services.amcl.config import AmclConfig
from services.amcl.core import Amcl, LocalizationMap, Scan, cast_rays, prepare_grid


@dataclass(frozen=True, eq=False)
class SyntheticMap:
    """An occupancy grid with its resolution and origin, as the node receives it."""

    occupancy: np.ndarray
    resolution_m: float
    origin: Pose2

    def grid(self, cfg: AmclConfig | None = None) -> LocalizationMap:
        """The map as the filter sees it under ``cfg``'s thresholds."""
        return prepare_grid(
            self.occupancy, self.resolution_m, self.origin, cfg or AmclConfig()
        )


@dataclass(frozen=True, eq=False)
class Noise:
    """Sensor and odometry errors of the synthetic robot."""

    range_sd_m: float = 0.015
    dropout: float = 0.03
    odom_scale_sd: float = 0.03
    odom_scale_bias: float = 0.02
    odom_yaw_sd_per_m: float = math.radians(1.0)
    odom_yaw_bias_per_m: float = math.radians(1.0)
    odom_yaw_sd_per_rad: float = 0.02


@dataclass(frozen=True, eq=False)
class Tour:
    """A driven path: truth and odometry per scan, scans, and distance travelled.

    ``truth`` and ``odom`` are N×3 (x, y, yaw): ``base_link`` in ``map`` and
    in ``odom``. ``ranges_m`` is N×M float32 (inf = no return).
    """

    truth: np.ndarray
    odom: np.ndarray
    ranges_m: np.ndarray
    angles_rad: np.ndarray
    travel_m: np.ndarray
    range_min_m: float
    range_max_m: float

    def scan(self, i: int) -> Scan:
        return Scan(
            ranges_m=self.ranges_m[i],
            angles_rad=self.angles_rad,
            range_min_m=self.range_min_m,
            range_max_m=self.range_max_m,
        )


class _Canvas:
    """An unknown grid with a ``margin`` round the map frame's origin,
    painted with boxes given in metres."""

    def __init__(self, rows: int, cols: int, margin: float, resolution_m: float):
        self.occupancy = np.full((rows, cols), -1, np.int8)
        self.margin = margin
        self.resolution_m = resolution_m

    @classmethod
    def room(cls, width: float, height: float, resolution_m: float) -> _Canvas:
        """A ``width`` × ``height`` m room, walls 0.1 m thick, 0.2 m unknown
        round them."""
        margin = 0.2
        canvas = cls(
            round((height + 2 * margin) / resolution_m),
            round((width + 2 * margin) / resolution_m),
            margin,
            resolution_m,
        )
        canvas.box(0.0, 0.0, width, height, 100)
        canvas.box(0.1, 0.1, width - 0.1, height - 0.1, 0)
        return canvas

    def box(self, x0: float, y0: float, x1: float, y1: float, value: int) -> None:
        def cell(v: float) -> int:
            return round((v + self.margin) / self.resolution_m)

        self.occupancy[cell(y0) : cell(y1), cell(x0) : cell(x1)] = value

    def map(self) -> SyntheticMap:
        return SyntheticMap(
            occupancy=self.occupancy,
            resolution_m=self.resolution_m,
            origin=Pose2(x=-self.margin, y=-self.margin),
        )


def lab_map(resolution_m: float = 0.05) -> SyntheticMap:
    """The 8 × 6 m lab: walls 0.1 m thick, 0.2 m unknown margin around them."""
    canvas = _Canvas.room(8.0, 6.0, resolution_m)
    box = canvas.box
    box(5.0, 0.1, 5.1, 2.4, 100)  # half wall from the south side
    box(0.1, 4.6, 1.6, 5.9, 100)  # cabinet block in the north-west corner
    box(2.6, 3.9, 2.9, 4.2, 100)  # pillar
    box(6.8, 4.0, 7.9, 4.5, 100)  # shelf against the east wall
    box(3.0, 0.1, 3.6, 0.5, 100)  # box on the south wall
    for tx, ty in ((1.0, 1.2), (2.2, 1.2), (1.0, 1.8), (2.2, 1.8)):  # table legs
        box(tx, ty, tx + 0.05, ty + 0.05, 100)
    for tx, ty in ((5.8, 2.8), (6.6, 2.8), (5.8, 3.2), (6.6, 3.2)):
        box(tx, ty, tx + 0.05, ty + 0.05, 100)
    return canvas.map()


def corridor_map(resolution_m: float = 0.05) -> SyntheticMap:
    """A 20 × 2.4 m corridor with five doorways and a bin: nearly symmetric.

    Seen from either end it looks alike within the lidar's 8 m; the doorways
    are offset by about a door's width against the 180° turn, which is all
    that tells the two ends apart.
    """
    width, height = 20.0, 2.4
    canvas = _Canvas.room(width, height, resolution_m)
    box = canvas.box
    for x in (3.0, 8.0, 14.5):  # doorways on the north side, closed behind
        box(x, height - 0.1, x + 0.9, height, 0)
        box(x - 0.1, height, x + 1.0, height + 0.2, 100)
    for x in (5.5, 17.0):  # doorways on the south side
        box(x, 0.0, x + 0.9, 0.1, 0)
        box(x - 0.1, -0.2, x + 1.0, 0.0, 100)
    box(11.0, 0.1, 11.4, 0.5, 100)  # a bin
    return canvas.map()


def symmetric_map(resolution_m: float = 0.05) -> SyntheticMap:
    """An 8 × 5 m room with two pillars, the same turned by 180° about its
    centre (4, 2.5): a pose and its twin (8 − x, 5 − y, yaw + π) see
    identical scans, so no scan can tell them apart."""
    width, height = 8.0, 5.0
    canvas = _Canvas.room(width, height, resolution_m)
    box = canvas.box
    box(2.0, 1.5, 2.4, 1.9, 100)
    box(width - 2.4, height - 1.9, width - 2.0, height - 1.5, 100)
    return canvas.map()


def symmetric_twin(pose: np.ndarray) -> np.ndarray:
    """The pose (N×3 or 3) in :func:`symmetric_map` that sees the same scans."""
    p = np.array(pose, dtype=float)
    p[..., 0] = 8.0 - p[..., 0]
    p[..., 1] = 5.0 - p[..., 1]
    p[..., 2] = wrap_angle(p[..., 2] + np.pi)
    return p


def cluttered(world: SyntheticMap, boxes: np.ndarray) -> SyntheticMap:
    """``world`` with obstacles its map does not show: ``boxes`` (K×4) of
    ``x0, y0, x1, y1`` in metres, in the map frame (origin yaw 0)."""
    occ = world.occupancy.copy()
    res = world.resolution_m
    for x0, y0, x1, y1 in boxes:
        c0 = round((x0 - world.origin.x) / res)
        c1 = round((x1 - world.origin.x) / res)
        r0 = round((y0 - world.origin.y) / res)
        r1 = round((y1 - world.origin.y) / res)
        occ[r0:r1, c0:c1] = 100
    return SyntheticMap(occupancy=occ, resolution_m=res, origin=world.origin)


# Six chairs (0.4 m squares) left where the lab's map shows free floor.
LAB_CHAIRS = np.array(
    [
        [x, y, x + 0.4, y + 0.4]
        for x, y in (
            (1.6, 2.4),
            (3.3, 2.0),
            (6.2, 1.6),
            (3.6, 4.6),
            (0.6, 4.0),
            (7.0, 2.2),
        )
    ]
)


# Round the symmetric room, 0.5 m clear of its pillars.
SYMMETRIC_LOOP = np.array([[1.0, 1.0], [7.0, 1.0], [7.0, 4.0], [1.0, 4.0]])


# Up and down the corridor's centre line.
CORRIDOR_LOOP = np.array([[1.0, 1.2], [19.0, 1.2]])


# A loop through both halves of the room, clear of furniture by ≥ 0.35 m.
LAB_LOOP = np.array(
    [
        [0.8, 0.7],
        [4.4, 0.9],
        [4.4, 3.0],
        [5.6, 3.9],
        [7.3, 3.5],
        [7.3, 1.0],
        [6.0, 0.8],
        [5.7, 2.2],
        [4.2, 4.9],
        [2.2, 5.3],
        [2.0, 3.0],
        [0.6, 3.2],
    ]
)


def random_tour(
    grid: LocalizationMap,
    rng: np.random.Generator,
    length_m: float,
    *,
    clearance_m: float = 0.4,
    hop_m: tuple[float, float] = (1.0, 4.0),
    tries: int = 400,
) -> np.ndarray:
    """Waypoints of a drive through any map's free space, out and back.

    From a random free place at least ``clearance_m`` from anything the map
    marks (occupied or unknown), hops of ``hop_m`` in random directions along
    straight lines that keep that clearance, until the way out is
    ``length_m`` long (or no hop is found); the way back retraces it, so as
    a loop for :func:`drive` every segment is clear.
    """

    def clear(x: np.ndarray, y: np.ndarray) -> np.ndarray:
        ok = grid.is_free(x, y)
        for a in np.linspace(0.0, 2 * np.pi, 12, endpoint=False):
            ok &= grid.is_free(x + clearance_m * np.cos(a), y + clearance_m * np.sin(a))
        return ok

    for _ in range(tries):
        start = grid.sample_free(1, rng)[0, :2]
        if not clear(start[:1], start[1:])[0]:
            continue
        points = _hops(grid, rng, start, length_m, hop_m, tries, clear)
        if len(points) > 1:
            break
    else:
        raise ValueError(
            f"no place {clearance_m} m clear of the map's walls to drive from"
        )
    out = np.array(points)
    return np.vstack([out, out[-2:0:-1]])


def _hops(grid, rng, start, length_m, hop_m, tries, clear) -> list[np.ndarray]:
    """Clear straight hops from ``start`` until ``length_m`` or stuck."""
    points, travelled = [start], 0.0
    while travelled < length_m:
        here = points[-1]
        for _ in range(tries):
            step = rng.uniform(*hop_m)
            a = rng.uniform(-np.pi, np.pi)
            there = here + step * np.array([np.cos(a), np.sin(a)])
            t = np.linspace(0.0, 1.0, max(int(step / grid.resolution_m), 2))
            line_x = here[0] + t * (there[0] - here[0])
            line_y = here[1] + t * (there[1] - here[1])
            if clear(line_x, line_y).all():
                points.append(there)
                travelled += step
                break
        else:
            break
    return points


def misplaced_click(grid: LocalizationMap, pose: np.ndarray) -> np.ndarray:
    """An operator's misplaced click: 2 m to the robot's left (else right,
    behind, ahead: the first in free space), turned by 90°."""
    for turn in (math.pi / 2, -math.pi / 2, math.pi, 0.0):
        a = pose[2] + turn
        click = pose + [2 * math.cos(a), 2 * math.sin(a), math.pi / 2]
        if grid.is_free(click[:1], click[1:2])[0]:
            return click
    raise ValueError(f"no free place 2 m from {pose}")


def drive(
    waypoints: np.ndarray,
    distance_m: float,
    *,
    start_m: float = 0.0,
    speed_mps: float = 0.3,
    rate_hz: float = 7.0,
    yaw_rate: float = 1.0,
) -> np.ndarray:
    """Truth poses (N×3) at ``rate_hz`` along a closed waypoint loop.

    The robot moves at ``speed_mps`` along the loop from ``start_m`` and
    turns toward its direction of travel at most ``yaw_rate`` rad/s (a
    mecanum base strafes while it turns).
    """
    loop = np.vstack([waypoints, waypoints[:1]])
    seg = np.diff(loop, axis=0)
    seg_len = np.hypot(seg[:, 0], seg[:, 1])
    cum = np.concatenate([[0.0], np.cumsum(seg_len)])
    step = speed_mps / rate_hz
    s = start_m + np.arange(0.0, distance_m + 1e-9, step)
    s_mod = s % cum[-1]
    k = np.minimum(np.searchsorted(cum, s_mod, side="right") - 1, len(seg) - 1)
    frac = (s_mod - cum[k]) / seg_len[k]
    xy = loop[k] + frac[:, None] * seg[k]
    heading = np.arctan2(seg[k, 1], seg[k, 0])
    yaw = np.empty(len(s))
    yaw[0] = heading[0]
    max_turn = yaw_rate / rate_hz
    for i in range(1, len(s)):
        turn = float(wrap_angle(heading[i] - yaw[i - 1]))
        yaw[i] = wrap_angle(yaw[i - 1] + np.clip(turn, -max_turn, max_turn))
    return np.column_stack([xy, yaw])


def simulate(
    grid: LocalizationMap,
    truth: np.ndarray,
    laser_mount: Pose2,
    rng: np.random.Generator,
    *,
    noise: Noise = Noise(),
    kidnap_at: int | None = None,
    beams: int = 360,
    range_min_m: float = 0.13,
    range_max_m: float = 8.0,
) -> Tour:
    """Scans and odometry along ``truth``; the step into ``kidnap_at`` is unseen.

    At a kidnap the truth jumps but odometry reports no motion, as when the
    robot is carried.
    """
    n = len(truth)
    rel = np.zeros((n, 3))
    prev, cur = truth[:-1], truth[1:]
    c, s = np.cos(prev[:, 2]), np.sin(prev[:, 2])
    dx, dy = cur[:, 0] - prev[:, 0], cur[:, 1] - prev[:, 1]
    rel[1:, 0] = c * dx + s * dy
    rel[1:, 1] = -s * dx + c * dy
    rel[1:, 2] = wrap_angle(cur[:, 2] - prev[:, 2])
    dist = np.hypot(rel[:, 0], rel[:, 1])
    travel = np.cumsum(dist)
    if kidnap_at is not None:
        travel[kidnap_at:] -= dist[kidnap_at]
        rel[kidnap_at] = 0.0
    scale = 1.0 + noise.odom_scale_bias + noise.odom_scale_sd * rng.standard_normal(n)
    yaw_err = (
        noise.odom_yaw_bias_per_m * dist
        + noise.odom_yaw_sd_per_m * np.sqrt(dist) * rng.standard_normal(n)
        + noise.odom_yaw_sd_per_rad * np.abs(rel[:, 2]) * rng.standard_normal(n)
    )
    if kidnap_at is not None:
        yaw_err[kidnap_at] = 0.0
    odom = np.zeros((n, 3))
    odom[0] = [0.0, 0.0, 0.0]
    for i in range(1, n):
        o = Pose2.from_array(odom[i - 1])
        d = Pose2(
            x=rel[i, 0] * scale[i], y=rel[i, 1] * scale[i], yaw=rel[i, 2] + yaw_err[i]
        )
        odom[i] = o.compose(d).as_array()

    angles = np.linspace(0.0, 2.0 * np.pi, beams, endpoint=False)
    lc, ls = np.cos(truth[:, 2]), np.sin(truth[:, 2])
    lx = truth[:, 0] + lc * laser_mount.x - ls * laser_mount.y
    ly = truth[:, 1] + ls * laser_mount.x + lc * laser_mount.y
    lyaw = truth[:, 2] + laser_mount.yaw
    ranges = cast_rays(
        grid, lx[:, None], ly[:, None], lyaw[:, None] + angles[None, :], range_max_m
    )
    ranges = ranges + noise.range_sd_m * rng.standard_normal(ranges.shape)
    lost = (ranges >= range_max_m) | (rng.random(ranges.shape) < noise.dropout)
    ranges = np.where(lost | (ranges < range_min_m), np.inf, ranges)
    return Tour(
        truth=truth,
        odom=odom,
        ranges_m=ranges.astype(np.float32),
        angles_rad=angles,
        travel_m=travel,
        range_min_m=range_min_m,
        range_max_m=range_max_m,
    )


@dataclass(frozen=True, eq=False)
class Track:
    """What the filter reported at every scan of a tour (map frame)."""

    pose: np.ndarray
    state: np.ndarray
    hypotheses: np.ndarray
    particle_count: np.ndarray

    @property
    def converged(self) -> np.ndarray:
        return self.state == "converged"


def run(amcl: Amcl, tour: Tour) -> Track:
    """Feed a tour to the filter; the pose at each scan is map→odom ⊕ odom."""
    n = len(tour.truth)
    pose = np.full((n, 3), np.nan)
    state = np.full(n, "", dtype=object)
    hypotheses = np.zeros(n, np.int64)
    count = np.zeros(n, np.int64)
    for i in range(n):
        odom = Pose2.from_array(tour.odom[i])
        amcl.update(odom, tour.scan(i))
        est = amcl.estimate
        if est is None:
            continue
        pose[i] = est.map_to_odom().compose(odom).as_array()
        state[i] = est.state
        hypotheses[i] = len(est.hypotheses)
        count[i] = est.particle_count
    return Track(pose=pose, state=state, hypotheses=hypotheses, particle_count=count)


def confidently_wrong(track: Track, err: TrackError, wrong_m: float) -> bool:
    """Whether the filter said "converged" anywhere farther than ``wrong_m``
    from the truth."""
    return bool((track.converged & (err.xy_m > wrong_m)).any())


@dataclass(frozen=True, eq=False)
class TrackError:
    """Position (m) and absolute heading (rad) error at every scan."""

    xy_m: np.ndarray
    yaw_rad: np.ndarray


def errors(track: Track, tour: Tour) -> TrackError:
    """How far the reported pose was from the truth at every scan."""
    d = track.pose - tour.truth
    return TrackError(
        xy_m=np.hypot(d[:, 0], d[:, 1]), yaw_rad=np.abs(wrap_angle(d[:, 2]))
    )
