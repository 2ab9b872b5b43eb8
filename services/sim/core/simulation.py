"""The Simulation: one fixed-step loop over robot, world and sensors, seeded.

Each :meth:`Simulation.step` takes the four wheel PWMs the firmware would
write and returns what the hardware would report in that step: encoder
counts, MPU6050 and phone samples when they are due, finished Delta-2A
frames, a collision event on first contact, and the ground truth. All
randomness comes from one ``np.random.Generator`` seeded by ``SimConfig.seed``
(split per subsystem), so equal seeds and commands give bitwise-equal runs.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

import numpy as np

from mecanav.robot import RobotDescription
from mecanav.se2 import Pose2, Twist2, integrate

from ..config import SimConfig
from .errors import CommandError, WorldError
from .imu import ImuSample, Motion, Mpu6050, Phone
from .lidar import Delta2A, LidarFrame
from .robot import MecanumBase
from .world import ContactKind, World


@dataclass(frozen=True, slots=True)
class CollisionEvent:
    """The robot touched something at ``stamp_ns``; ``kind`` says what.

    ``robot_speed_m_s`` bounds how fast any point of the footprint was
    driven at the contact (translation plus turn rate × the half-diagonal):
    about zero when a moving obstacle walked into a robot standing still.
    """

    stamp_ns: int
    pose: Pose2
    kind: ContactKind
    index: int
    robot_speed_m_s: float


@dataclass(frozen=True, slots=True)
class StepOutput:
    """What one step produced (sensor fields are None / empty when not due).

    ``encoder_counts`` (4,) int64 in wheel order 1..4, positive when the wheel
    rolls the robot forward; ``twist`` is the true body twist.
    """

    stamp_ns: int
    pose: Pose2
    twist: Twist2
    encoder_counts: np.ndarray
    mpu: ImuSample | None
    phone: ImuSample | None
    lidar_frames: tuple[LidarFrame, ...]
    collision: CollisionEvent | None
    in_contact: bool


def footprint_samples(length_m: float, width_m: float, spacing_m: float) -> np.ndarray:
    """(K, 2) points covering a centred rectangle, at most ``spacing_m`` apart."""
    nx = max(2, math.ceil(length_m / spacing_m) + 1)
    ny = max(2, math.ceil(width_m / spacing_m) + 1)
    gx, gy = np.meshgrid(
        np.linspace(-length_m / 2, length_m / 2, nx),
        np.linspace(-width_m / 2, width_m / 2, ny),
    )
    return np.column_stack([gx.ravel(), gy.ravel()])


class Simulation:
    """The robot in a world, stepped at ``cfg.dt_s``.

    Parameters
    ----------
    world : the world (map + obstacles).
    start : the robot's start pose in the world frame.
    cfg : simulator settings (the seed among them).
    robot : the shared robot description (geometry, encoders, mounts).
    """

    def __init__(
        self,
        world: World,
        start: Pose2,
        cfg: SimConfig,
        robot: RobotDescription | None = None,
    ) -> None:
        self.world = world
        self.cfg = cfg
        self.robot = robot if robot is not None else RobotDescription()
        rng = np.random.default_rng(cfg.seed)
        base_rng, mpu_rng, phone_rng, lidar_rng = rng.spawn(4)
        self.base = MecanumBase(self.robot, cfg.motor, cfg.slip, base_rng)
        self.mpu = Mpu6050(cfg.mpu, self.robot.imu, start.yaw, mpu_rng)
        self.phone = Phone(cfg.phone, self.robot.phone.resolved(), phone_rng)
        self.lidar = Delta2A(cfg.lidar, lidar_rng)
        self.dt_ns = round(cfg.dt_s * 1e9)
        self.dt_s = self.dt_ns * 1e-9
        self.t_ns = 0
        self.pose = start
        self.twist = Twist2()
        self.in_contact = False
        self._debounce_ns = round(cfg.collision_debounce_s * 1e9)
        self._last_contact_ns = -self._debounce_ns - 1
        fp = self.robot.footprint
        self._samples = footprint_samples(
            fp.length_m, fp.width_m, world.grid.resolution_m / 2
        )
        self._v_world = (0.0, 0.0)
        self._mpu_period_ns = round(1e9 / cfg.mpu.rate_hz)
        self._phone_period_ns = round(1e9 / cfg.phone.rate_hz)
        self._next_mpu_ns = self._mpu_period_ns
        self._next_phone_ns = self._phone_period_ns
        self._batch = cfg.lidar.frames_per_batch
        frame_s = cfg.lidar.samples_per_frame * self.lidar.sample_period_s
        keep = math.ceil((self._batch * frame_s + self.dt_s) / self.dt_s) + 2
        self._history: deque[tuple[int, float, float, float]] = deque(maxlen=keep)
        self._history.append((0, start.x, start.y, start.yaw))
        self._schedules = [self.lidar.next_frame(i) for i in range(self._batch)]
        contact = world.footprint_contact(
            start, fp.length_m, fp.width_m, 0.0, self._samples
        )
        if contact is not None:
            raise WorldError(
                f"start pose ({start.x:.2f}, {start.y:.2f}): expected free space, "
                f"the footprint touches {contact.kind} {contact.index}"
            )

    @property
    def t_s(self) -> float:
        return self.t_ns * 1e-9

    def teleport(self, pose: Pose2) -> None:
        """Put the robot down at ``pose`` at once (a kidnap), keeping its wheels.

        Encoders, odometry and the gyros see nothing; the DMP's and phone's
        absolute yaw follow the new heading, as when the robot is carried.
        The lidar's pose history restarts at ``pose``, so no beam is cast
        from a point between the two places.

        Raises
        ------
        CommandError : ``pose`` is not finite or the footprint there touches
            something (the robot is not moved).
        """
        if not all(math.isfinite(v) for v in (pose.x, pose.y, pose.yaw)):
            raise CommandError(f"teleport: expected a finite pose, got {pose}")
        fp = self.robot.footprint
        contact = self.world.footprint_contact(
            pose, fp.length_m, fp.width_m, self.t_s, self._samples
        )
        if contact is not None:
            raise CommandError(
                f"teleport to ({pose.x:.2f}, {pose.y:.2f}): expected free space, "
                f"the footprint touches {contact.kind} {contact.index}"
            )
        self.pose = pose
        self._history.clear()
        self._history.append((self.t_ns, pose.x, pose.y, pose.yaw))

    def step(self, pwm: np.ndarray) -> StepOutput:
        """Advance one ``dt_s`` with the four wheel PWMs (−255..255) held."""
        fp = self.robot.footprint
        angles_before = self.base.wheel_angle_rad
        twist = self.base.step(pwm, self.dt_s, self.pose)
        candidate = integrate(self.pose, twist, self.dt_s)
        t_ns = self.t_ns + self.dt_ns
        self.world.hold_yielding_movers(
            candidate, fp.length_m, fp.width_m, t_ns * 1e-9, self.dt_s
        )
        contact = self.world.footprint_contact(
            candidate, fp.length_m, fp.width_m, t_ns * 1e-9, self._samples
        )
        collision = None
        if contact is not None:
            driven_m_s = math.hypot(twist.vx, twist.vy) + abs(twist.wz) * 0.5 * (
                math.hypot(fp.length_m, fp.width_m)
            )
            self.base.stall(angles_before)
            twist = Twist2()
            quiet_ns = t_ns - self._last_contact_ns
            if quiet_ns > self._debounce_ns:
                collision = CollisionEvent(
                    stamp_ns=t_ns,
                    pose=self.pose,
                    kind=contact.kind,
                    index=contact.index,
                    robot_speed_m_s=driven_m_s,
                )
            self.in_contact = True
            self._last_contact_ns = t_ns
        else:
            self.in_contact = False
            self.pose = candidate
        self.twist = twist
        self.t_ns = t_ns

        c, s = math.cos(self.pose.yaw), math.sin(self.pose.yaw)
        v_world = (c * twist.vx - s * twist.vy, s * twist.vx + c * twist.vy)
        motion = Motion(
            yaw=self.pose.yaw,
            wz_rad_s=twist.wz,
            ax_m_s2=(v_world[0] - self._v_world[0]) / self.dt_s,
            ay_m_s2=(v_world[1] - self._v_world[1]) / self.dt_s,
        )
        self._v_world = v_world
        last_yaw = self._history[-1][3]
        yaw_unwrapped = last_yaw + math.remainder(self.pose.yaw - last_yaw, 2 * math.pi)
        self._history.append((t_ns, self.pose.x, self.pose.y, yaw_unwrapped))

        mpu = None
        if t_ns >= self._next_mpu_ns:
            mpu = self.mpu.sample(t_ns, t_ns * 1e-9, motion)
            self._next_mpu_ns += self._mpu_period_ns
        phone = None
        if t_ns >= self._next_phone_ns:
            phone = self.phone.sample(t_ns, motion)
            self._next_phone_ns += self._phone_period_ns
        frames: list[LidarFrame] = []
        while self._schedules[-1].t_ns[-1] <= t_ns:
            frames.extend(self._measure_batch())
        return StepOutput(
            stamp_ns=t_ns,
            pose=self.pose,
            twist=twist,
            encoder_counts=self.base.encoder_counts(),
            mpu=mpu,
            phone=phone,
            lidar_frames=tuple(frames),
            collision=collision,
            in_contact=self.in_contact,
        )

    def _poses_at(self, t_ns: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Robot (x, y, yaw) at recent times, linearly interpolated between steps."""
        hist = np.array(self._history)
        t = np.asarray(t_ns, dtype=float)
        return (
            np.interp(t, hist[:, 0], hist[:, 1]),
            np.interp(t, hist[:, 0], hist[:, 2]),
            np.interp(t, hist[:, 0], hist[:, 3]),
        )

    def _measure_batch(self) -> list[LidarFrame]:
        """Cast every beam of the pending frames at once, then read each frame."""
        scheds = self._schedules
        mount = self.robot.laser
        t_ns = np.concatenate([sc.t_ns for sc in scheds])
        beam = np.concatenate([sc.beam_angle_rad for sc in scheds])
        x, y, yaw = self._poses_at(t_ns)
        c, s = np.cos(yaw), np.sin(yaw)
        ox = x + c * mount.x - s * mount.y
        oy = y + s * mount.x + c * mount.y
        hits = self.world.cast(
            ox,
            oy,
            yaw + mount.yaw + beam,
            t_ns * 1e-9,
            self.cfg.lidar.max_range_m + 0.5,
        )
        frames = self.lidar.measure(scheds, hits)
        first = scheds[-1].index + 1
        self._schedules = [self.lidar.next_frame(first + i) for i in range(self._batch)]
        return frames
