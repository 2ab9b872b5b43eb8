"""Every Zenoh key expression mecanav uses, with the message type it carries.

The one place a key is spelled. Every key starts with the robot's name, so
one Zenoh network carries a fleet and ``<robot>/**`` addresses one robot::

    keys = Keys("robot")
    keys.scan.expr            # "robot/scan", carries LaserScan
    keys.tf("odom", "base_link").expr   # "robot/tf/odom/base_link"
"""

from __future__ import annotations

import difflib
import re
from dataclasses import dataclass
from typing import Generic, TypeVar

from schemas.base import WheelState
from schemas.geometry import (
    PoseStamped,
    PoseWithCovarianceStamped,
    TransformStamped,
    TwistStamped,
)
from schemas.message import Message
from schemas.navigation import (
    Localization,
    NavResult,
    NavStatus,
    OccupancyGrid,
    OccupancyGridUpdate,
    Odometry,
    ParticleCloud,
    Path,
)
from schemas.requests import (
    CancelRequest,
    CancelResponse,
    GlobalLocalizationRequest,
    GlobalLocalizationResponse,
    NavigateToPoseRequest,
    NavigateToPoseResponse,
    ResetOdometryRequest,
    ResetOdometryResponse,
    ResetSlamRequest,
    ResetSlamResponse,
    Response,
    ResumeSlamRequest,
    ResumeSlamResponse,
    SaveMapRequest,
    SaveMapResponse,
    SerializeSlamRequest,
    SerializeSlamResponse,
    SetPoseRequest,
    SetPoseResponse,
)
from schemas.sensors import Imu, LaserScan
from schemas.status import Clock, Collision, Diagnostics, SpawnObstacle

M = TypeVar("M", bound=Message)
Req = TypeVar("Req", bound=Message)
Resp = TypeVar("Resp", bound=Response)

_NAME = re.compile(r"^[A-Za-z0-9_\-.]+$")


class KeyNameError(ValueError):
    """A robot, frame or service name that cannot be part of a key."""


def check_name(name: str, what: str) -> str:
    """``name`` if it is one safe key chunk (letters, digits, ``_-.``), else raise."""
    if not _NAME.match(name):
        raise KeyNameError(
            f"{what} {name!r} must be letters, digits, '_', '-' or '.' "
            "(no '/', '*', '$', '?', '#' or spaces)"
        )
    return name


@dataclass(frozen=True)
class Topic(Generic[M]):
    """A published key and the message type it carries.

    ``latched`` topics keep their last sample for subscribers that join late
    (the map, static transforms).
    """

    expr: str
    type: type[M]
    latched: bool = False


@dataclass(frozen=True)
class Service(Generic[Req, Resp]):
    """A queryable key with its request and response types."""

    expr: str
    request: type[Req]
    response: type[Resp]


class Keys:
    """All keys of one robot."""

    def __init__(self, robot: str = "robot") -> None:
        self.robot = check_name(robot, "robot name")
        r = self.robot
        # Base and sensors (Pi side).
        self.cmd_vel = Topic(f"{r}/cmd_vel", TwistStamped)
        self.odom_wheel = Topic(f"{r}/odom/wheel", Odometry)
        self.imu_mpu = Topic(f"{r}/imu/mpu", Imu)
        self.imu_phone = Topic(f"{r}/imu/phone", Imu)
        self.base_state = Topic(f"{r}/base/state", WheelState)
        self.scan = Topic(f"{r}/scan", LaserScan)
        # Estimation.
        self.odom = Topic(f"{r}/odom", Odometry)
        self.odom_laser = Topic(f"{r}/odom/laser", PoseWithCovarianceStamped)
        self.map = Topic(f"{r}/map", OccupancyGrid, latched=True)
        self.map_updates = Topic(f"{r}/map/updates", OccupancyGridUpdate)
        self.slam_pose = Topic(f"{r}/slam/pose", PoseWithCovarianceStamped)
        self.amcl_pose = Topic(f"{r}/amcl/pose", PoseWithCovarianceStamped)
        self.amcl_particles = Topic(f"{r}/amcl/particles", ParticleCloud)
        self.localization = Topic(f"{r}/localization", Localization)
        self.initialpose = Topic(f"{r}/initialpose", PoseWithCovarianceStamped)
        # Navigation.
        self.goal = Topic(f"{r}/goal", PoseStamped)
        self.plan = Topic(f"{r}/plan", Path)
        self.local_plan = Topic(f"{r}/local_plan", Path)
        self.costmap = Topic(f"{r}/costmap/global", OccupancyGrid, latched=True)
        self.local_costmap = Topic(f"{r}/costmap/local", OccupancyGrid)
        self.nav_status = Topic(f"{r}/nav/status", NavStatus)
        self.nav_result = Topic(f"{r}/nav/result", NavResult)
        # Simulation.
        self.clock = Topic(f"{r}/clock", Clock)
        self.sim_truth = Topic(f"{r}/sim/truth", Odometry)
        self.sim_collisions = Topic(f"{r}/sim/collisions", Collision)
        self.sim_teleport = Topic(f"{r}/sim/teleport", PoseStamped)
        self.sim_spawn = Topic(f"{r}/sim/spawn", SpawnObstacle)
        # Queryables.
        self.reset_odometry = Service(
            f"{r}/base/reset_odometry", ResetOdometryRequest, ResetOdometryResponse
        )
        self.set_pose = Service(f"{r}/amcl/set_pose", SetPoseRequest, SetPoseResponse)
        self.fusion_set_pose = Service(
            f"{r}/fusion/set_pose", SetPoseRequest, SetPoseResponse
        )
        self.global_localization = Service(
            f"{r}/amcl/global_localization",
            GlobalLocalizationRequest,
            GlobalLocalizationResponse,
        )
        self.save_map = Service(f"{r}/slam/save_map", SaveMapRequest, SaveMapResponse)
        self.slam_reset = Service(
            f"{r}/slam/reset", ResetSlamRequest, ResetSlamResponse
        )
        self.slam_serialize = Service(
            f"{r}/slam/serialize", SerializeSlamRequest, SerializeSlamResponse
        )
        self.slam_resume = Service(
            f"{r}/slam/resume", ResumeSlamRequest, ResumeSlamResponse
        )
        self.navigate = Service(
            f"{r}/nav/navigate", NavigateToPoseRequest, NavigateToPoseResponse
        )
        self.cancel = Service(f"{r}/nav/cancel", CancelRequest, CancelResponse)

    def tf(self, parent: str, child: str) -> Topic[TransformStamped]:
        """The dynamic transform of ``child`` in ``parent``."""
        parent, child = check_name(parent, "frame"), check_name(child, "frame")
        return Topic(f"{self.robot}/tf/{parent}/{child}", TransformStamped)

    def tf_static(self, parent: str, child: str) -> Topic[TransformStamped]:
        """A transform that never changes (sensor mounts), latched."""
        return Topic(
            f"{self.robot}/tf_static/{check_name(parent, 'frame')}/"
            f"{check_name(child, 'frame')}",
            TransformStamped,
            latched=True,
        )

    @property
    def tf_all(self) -> Topic[TransformStamped]:
        """Every dynamic transform of this robot (for subscribing)."""
        return Topic(f"{self.robot}/tf/*/*", TransformStamped)

    @property
    def tf_static_all(self) -> Topic[TransformStamped]:
        return Topic(f"{self.robot}/tf_static/*/*", TransformStamped, latched=True)

    def status(self, service: str) -> Topic[Diagnostics]:
        """A service's or device's health."""
        return Topic(
            f"{self.robot}/status/{check_name(service, 'service')}", Diagnostics
        )

    def alive(self, service: str = "*") -> str:
        """The liveliness token of ``service`` (``*``: of every service)."""
        name = service if service == "*" else check_name(service, "service")
        return f"{self.robot}/alive/{name}"

    def topics(self) -> list[Topic]:
        """The robot's fixed topics (not the per-frame or per-service ones)."""
        return [v for v in vars(self).values() if isinstance(v, Topic)]

    def services(self) -> list[Service]:
        return [v for v in vars(self).values() if isinstance(v, Service)]

    def resolve(self, name: str) -> Topic:
        """The topic a user means by ``name``: ``scan``, ``robot/scan``, ``tf/a/b``.

        Raises ``KeyNameError`` naming the known topics when nothing matches.
        """
        suffix = name.removeprefix(f"{self.robot}/")
        parts = suffix.split("/")
        if len(parts) == 3 and parts[0] in ("tf", "tf_static"):
            make = self.tf if parts[0] == "tf" else self.tf_static
            return make(parts[1], parts[2])
        if len(parts) == 2 and parts[0] == "status":
            return self.status(parts[1])
        for topic in self.topics():
            if topic.expr == f"{self.robot}/{suffix}":
                return topic
        names = [t.expr.split("/", 1)[1] for t in self.topics()]
        patterns = ("tf/<parent>/<child>", "tf_static/<parent>/<child>")
        raise KeyNameError(
            _unknown("topic", name, self.robot, names, (*patterns, "status/<service>"))
        )

    def service(self, name: str) -> Service:
        """The service a user means by ``name``: ``slam/save_map`` or
        ``robot/slam/save_map``; ``KeyNameError`` naming near matches if none."""
        services = {s.expr.split("/", 1)[1]: s for s in self.services()}
        found = services.get(name.removeprefix(f"{self.robot}/"))
        if found is None:
            raise KeyNameError(_unknown("service", name, self.robot, list(services)))
        return found


def _unknown(
    what: str, name: str, robot: str, names: list[str], patterns: tuple[str, ...] = ()
) -> str:
    """One line for a ``name`` that is no known ``what``: the near matches
    (difflib), else every name there is."""
    near = difflib.get_close_matches(name.removeprefix(f"{robot}/"), names, n=3)
    unknown = f"no {what} {name!r} for robot {robot!r}"
    if near:
        return f"{unknown}; did you mean {' or '.join(near)}?"
    return f"{unknown}; known: {', '.join([*sorted(names), *patterns])}"
