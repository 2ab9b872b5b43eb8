"""AMCL: localizes the robot on the ``map`` from ``scan`` and odometry.

Publishes ``amcl/pose``, ``amcl/particles`` (downsampled), tf map→odom,
``localization`` (what it knows: converged, localizing, ambiguous with its
hypotheses, or lost; with every scan) and ``status/amcl`` (the same as a
sentence, particle counts). Odometry is read from tf
``odom``→``base_link`` at each scan's stamp, so the correction does not jump
when odometry and scans arrive at different rates (a scan newer than the
odometry waits for it, up to ``scan_wait_s`` of later scans); the map→odom transform is
post-dated by ``transform_tolerance_s`` and republished with every scan, as
amcl does. ``initialpose`` and ``amcl/set_pose`` restart around a pose,
``amcl/global_localization`` restarts the search over the whole map.

The map is the latched ``map`` key's, or, with ``[amcl] map_path``, a
map_server file read once at start (and republished on ``map`` for the
planner and the console unless ``publish_map`` is off); a file that cannot
be read or used stops the node with exit code 2 and the file and field.
"""

from __future__ import annotations

import logging

import numpy as np

from mecanav.config import MecanavConfig
from mecanav.deskew import Beams, ScanIntake, mid_revolution_ns
from mecanav.geometry import Transform
from mecanav.mapfile import MapFileError, load_map, to_message
from mecanav.robot import Mount
from mecanav.runtime import (
    Call,
    Node,
    Sample,
    Tick,
    TransformBuffer,
)
from mecanav.runtime.waiting import WaitingScans
from mecanav.se2 import Pose2
from schemas import (
    Diagnostics,
    GlobalLocalizationRequest,
    GlobalLocalizationResponse,
    Hypothesis,
    LaserScan,
    Localization,
    OccupancyGrid,
    ParticleCloud,
    Pose,
    PoseWithCovariance,
    PoseWithCovarianceStamped,
    SetPoseRequest,
    SetPoseResponse,
)
from schemas.arrays import FLOAT32, pack
from schemas.geometry import Pose2D, covariance_matrix
from schemas.status import Level
from services.amcl.config import AmclConfig
from services.amcl.core import (
    AMBIGUOUS,
    LOST,
    Amcl,
    AmclError,
    Estimate,
    MapError,
    PoseError,
    Scan,
    ScanError,
    prepare_grid,
)

log = logging.getLogger(__name__)

# Above this share of unknown cells beside free space, a map's walls read
# unknown (a greyscale map under its own thresholds): said at load.
UNKNOWN_WALLS = 0.5

# Rows/columns of (x, y, yaw) in a 6 × 6 (x, y, z, roll, pitch, yaw) covariance.
PLANAR = np.array([0, 1, 5])
STATUS_PERIOD_NS = 1_000_000_000  # status/amcl at least this often


class NoMap(AmclError):
    """A request that needs the map came before it."""


class BadFrame(AmclError):
    """A pose given in a frame other than the map's."""


def error_code(err: AmclError) -> str:
    """The one place core errors become reply codes."""
    match err:
        case MapError():
            return "BadMap"
        case PoseError():
            return "BadPose"
        case ScanError():
            return "BadScan"
        case NoMap():
            return "NoMap"
        case BadFrame():
            return "BadFrame"
    return "Failed"


class Localizer:
    """The node's state: the filter on the current map, and the last map→odom."""

    def __init__(self, cfg: AmclConfig, laser: Mount) -> None:
        self.cfg = cfg
        self.laser = laser
        self.mount = Pose2(x=laser.x, y=laser.y, yaw=laser.yaw)
        # Scans as AMCL weighs them: from the middle of their revolution.
        self.intake = ScanIntake(
            laser, cfg.deskew, "middle", cfg.odom_frame_id, cfg.base_frame_id
        )
        self.rng = np.random.default_rng(cfg.random_seed)
        self.amcl: Amcl | None = None
        self.dropped = 0  # scans in a row without odometry at their stamp
        self.behind = False  # the last update came max_lag_s after its scan
        self.state = ""  # the state last published, to log its changes
        self.status_ns = -STATUS_PERIOD_NS  # when status/amcl was last published

    def set_map(self, grid: OccupancyGrid) -> None:
        """Start on a new map, around the old estimate if it had converged."""
        cfg = self.cfg
        origin = Pose2(x=grid.origin.x, y=grid.origin.y, yaw=grid.origin.yaw)
        prepared = prepare_grid(grid.cells_array, grid.resolution_m, origin, cfg)
        if prepared.unknown_edge_share > UNKNOWN_WALLS:
            log.warning(
                "%.0f %% of the cells beside free space read unknown, not "
                "occupied: the map's walls are mostly unknown under its "
                "thresholds; %s (better: lower the map's occupied_thresh, or "
                "[amcl.map] occupied_min)",
                100 * prepared.unknown_edge_share,
                "amcl matches them as walls ([amcl.map] unknown_walls)"
                if cfg.map.unknown_walls != "no"
                else "amcl can match little",
            )
        before = self.amcl.estimate if self.amcl is not None else None
        self.amcl = Amcl(cfg, prepared, self.mount, self.rng)
        if before is not None and before.converged:
            self.amcl.initialise_pose(before.pose, before.covariance)

    def set_pose(self, msg: PoseWithCovarianceStamped) -> None:
        """Restart around a pose (``initialpose``, ``amcl/set_pose``)."""
        if self.amcl is None:
            raise NoMap("set pose: expected a map first, got none yet")
        if msg.frame_id not in ("", self.cfg.global_frame_id):
            raise BadFrame(
                f"set pose: expected frame {self.cfg.global_frame_id!r}, "
                f"got {msg.frame_id!r}"
            )
        p = msg.pose.pose.to_2d()
        cov = covariance_matrix(msg.pose.covariance)[np.ix_(PLANAR, PLANAR)]
        if not cov.any():
            ip = self.cfg.initial_pose
            cov = np.diag([ip.std_x_m**2, ip.std_y_m**2, ip.std_yaw_rad**2])
        self.amcl.initialise_pose(Pose2(x=p.x, y=p.y, yaw=p.yaw), cov)

    def global_localization(self) -> int:
        """Restart the search over the whole map; the particles spread."""
        if self.amcl is None:
            raise NoMap("global localization: expected a map first, got none yet")
        self.amcl.initialise_global()
        return len(self.amcl.particles().poses)


def map_from_file(cfg: AmclConfig, stamp_ns: int) -> OccupancyGrid:
    """The map at ``cfg.map_path`` as an ``OccupancyGrid`` in the map frame.

    Raises
    ------
    MapFileError : the YAML or its image cannot be read (names file and field).
    """
    return to_message(
        load_map(cfg.map_path), stamp_ns=stamp_ns, frame_id=cfg.global_frame_id
    )


def start_on_file(loc: Localizer, node: Node) -> None:
    """Load ``map_path``, start the filter on it, republish it; exit 2 if unusable."""
    cfg = loc.cfg
    try:
        grid = map_from_file(cfg, node.clock.now_ns())
        loc.set_map(grid)
    except MapFileError as err:
        log.error("amcl map file unusable: %s", err)
        raise SystemExit(2) from err
    except MapError as err:
        log.error("amcl map file unusable: %s: %s", cfg.map_path, err)
        raise SystemExit(2) from err
    log.info(
        "map %s: %d × %d at %.3f m",
        cfg.map_path,
        grid.width,
        grid.height,
        grid.resolution_m,
    )
    if cfg.publish_map:
        node.publish(node.keys.map, grid)


def run(config: MecanavConfig, node: Node) -> None:
    """Localize until the node stops."""
    cfg: AmclConfig = config.amcl
    keys = node.keys
    # No extrapolation: a scan newer than the odometry waits for it instead.
    tf = node.transforms(tolerance_s=0.0)
    loc = Localizer(cfg, config.robot.laser)
    waiting = WaitingScans(cfg.scan_wait_s)
    requests = (keys.initialpose, keys.set_pose, keys.global_localization)
    tick_s = cfg.scan_retry_s
    if cfg.map_path:
        start_on_file(loc, node)
        events = node.inputs(keys.scan, *requests, tick_s=tick_s)
    else:
        events = node.inputs(keys.map, keys.scan, *requests, tick_s=tick_s)
        log.info("amcl waiting for the map")
    for event in events:
        match event:
            case Sample(message=OccupancyGrid() as grid):
                try:
                    loc.set_map(grid)
                    log.info(
                        "map %d × %d at %.3f m",
                        grid.width,
                        grid.height,
                        grid.resolution_m,
                    )
                except MapError as err:
                    log.error("map refused: %s", err)
            case Sample(message=LaserScan() as scan) if loc.amcl is not None:
                waiting.add(scan)
                localize(node, loc, waiting, tf)
            case Tick() if waiting.scans:
                localize(node, loc, waiting, tf)
            case Sample(message=PoseWithCovarianceStamped() as initial):
                try:
                    loc.set_pose(initial)
                    log.info("initial pose %s", initial.pose.pose.to_2d())
                except AmclError as err:
                    log.warning("initial pose refused: %s", err)
            case Call(request=SetPoseRequest() as request) as call:
                try:
                    loc.set_pose(request.pose)
                    call.reply(SetPoseResponse())
                except AmclError as err:
                    call.reply(
                        SetPoseResponse(
                            ok=False, error_code=error_code(err), error=str(err)
                        )
                    )
            case Call(request=GlobalLocalizationRequest()) as call:
                try:
                    n = loc.global_localization()
                    log.info("global localization over %d particles", n)
                    call.reply(GlobalLocalizationResponse(particles=n))
                except AmclError as err:
                    call.reply(
                        GlobalLocalizationResponse(
                            ok=False, error_code=error_code(err), error=str(err)
                        )
                    )


def localize(
    node: Node, loc: Localizer, waiting: WaitingScans, tf: TransformBuffer
) -> None:
    """Update the filter with every scan whose odometry is there; publish.

    A scan whose odometry did not come in time is dropped: matched with the
    odometry of another instant it would put the estimate behind the robot.
    """
    cfg = loc.cfg
    assert loc.amcl is not None
    for scan, odom in waiting.ready(lambda s: odom_at(tf, cfg, mid_revolution_ns(s))):
        if odom is None:
            loc.dropped += 1
            if loc.dropped == 1:
                log.warning("scan dropped: no odometry at its stamp")
            continue
        if loc.dropped:
            log.info("odometry back after %d dropped scans", loc.dropped)
            loc.dropped = 0
        try:
            beams = loc.intake.beams(tf, scan)
            estimate = loc.amcl.update(odom, to_scan(scan, beams))
        except ScanError as err:
            log.warning("scan refused: %s", err)
            continue
        stamp_ns = mid_revolution_ns(scan)
        lag_s = (node.clock.now_ns() - stamp_ns) / 1e9
        behind = lag_s > cfg.max_lag_s
        if behind and not loc.behind:
            log.warning("behind: a scan updated %.2f s after its stamp", lag_s)
        elif loc.behind and not behind:
            log.info("caught up (%.2f s)", lag_s)
        loc.behind = behind
        publish(node, loc, estimate, stamp_ns, lag_s)


def odom_at(tf: TransformBuffer, cfg: AmclConfig, stamp_ns: int) -> Pose2:
    """``base_link`` in ``odom`` at ``stamp_ns``, interpolated by the tf buffer."""
    return tf.lookup(cfg.odom_frame_id, cfg.base_frame_id, stamp_ns).pose2()


def to_scan(msg: LaserScan, beams: Beams) -> Scan:
    return Scan(
        ranges_m=beams.ranges_m,
        angles_rad=beams.angles_rad,
        range_min_m=msg.range_min,
        range_max_m=msg.range_max,
    )


def publish(
    node: Node,
    loc: Localizer,
    estimate: Estimate | None,
    stamp_ns: int,
    lag_s: float = 0.0,
) -> None:
    """tf map→odom and ``localization`` with every scan; pose, particles and
    status after an update, the status at least once a second (``lag_s``:
    how long after its scan's stamp the update came)."""
    cfg = loc.cfg
    amcl = loc.amcl
    current = amcl.estimate if amcl is not None else None
    if amcl is None or current is None:
        return
    m2o = current.map_to_odom()
    node.publish_transform(
        cfg.global_frame_id,
        cfg.odom_frame_id,
        Transform.planar(m2o.x, m2o.y, m2o.yaw),
        stamp_ns=stamp_ns + int(cfg.transform_tolerance_s * 1e9),
    )
    keys = node.keys
    told = describe(current)
    node.publish(
        keys.localization,
        Localization(
            stamp_ns=stamp_ns,
            frame_id=cfg.global_frame_id,
            source="amcl",
            state=current.state,
            hypotheses=[
                Hypothesis(
                    pose=Pose2D(x=h.mean.x, y=h.mean.y, yaw=h.mean.yaw),
                    weight=h.weight,
                    xy_std_m=h.xy_std_m,
                    yaw_std_rad=h.yaw_std_rad,
                )
                for h in current.hypotheses
            ],
            fit=current.hit_fraction,
            message=told,
        ),
    )
    if current.state != loc.state:
        level = logging.WARNING if current.state == LOST else logging.INFO
        log.log(level, "%s", told)
        loc.state = current.state
    if estimate is None:
        # At rest the filter does not update: its status still comes, at
        # 1 Hz, so a reader never takes a quiet amcl for a dead one.
        if stamp_ns - loc.status_ns >= STATUS_PERIOD_NS:
            publish_status(node, loc, current, stamp_ns, lag_s)
        return
    cov6 = np.zeros((6, 6))
    cov6[np.ix_(PLANAR, PLANAR)] = estimate.covariance
    node.publish(
        keys.amcl_pose,
        PoseWithCovarianceStamped(
            stamp_ns=stamp_ns,
            frame_id=cfg.global_frame_id,
            pose=PoseWithCovariance(
                pose=Pose.planar(estimate.pose.x, estimate.pose.y, estimate.pose.yaw),
                covariance=tuple(cov6.ravel().tolist()),
            ),
        ),
    )
    if cfg.published_particles:
        cloud = amcl.particles()
        n = len(cloud.poses)
        pick = np.linspace(0, n - 1, min(n, cfg.published_particles)).astype(int)
        node.publish(
            keys.amcl_particles,
            ParticleCloud.from_array(
                cloud.poses[pick],
                weights=pack(cloud.weights[pick], FLOAT32),
                stamp_ns=stamp_ns,
                frame_id=cfg.global_frame_id,
            ),
        )
    publish_status(node, loc, estimate, stamp_ns, lag_s)


def publish_status(
    node: Node, loc: Localizer, estimate: Estimate, stamp_ns: int, lag_s: float
) -> None:
    """status/amcl: the state as a sentence and the filter's figures."""
    loc.status_ns = stamp_ns
    behind = lag_s > loc.cfg.max_lag_s
    told = describe(estimate)
    level: Level
    if estimate.converged:
        level = "warn" if behind else "ok"
    else:
        level = "error" if estimate.state == LOST else "warn"
    node.publish(
        node.keys.status("amcl"),
        Diagnostics(
            stamp_ns=stamp_ns,
            service="amcl",
            level=level,
            message=f"{told}, behind by {lag_s:.2f} s" if behind else told,
            values={
                "behind_s": lag_s,
                "converged": float(estimate.converged),
                "lost": float(estimate.state == LOST),
                "hypotheses": float(len(estimate.hypotheses)),
                "particles": float(estimate.particle_count),
                "effective_particles": estimate.effective_count,
                "cluster_weight": estimate.cluster_weight,
                "hit_fraction": estimate.hit_fraction,
            },
        ),
    )


def describe(estimate: Estimate) -> str:
    """The state as a sentence: what an operator should know."""
    if estimate.state == AMBIGUOUS:
        n = len(estimate.hypotheses)
        if n > 1:
            return f"ambiguous ({n} hypotheses)"
        return "ambiguous (another place fits the scans as well)"
    if estimate.state == LOST:
        return "lost: the scans contradict the pose; searching the whole map"
    return estimate.state
