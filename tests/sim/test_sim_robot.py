"""Mecanum kinematics, motors, slip, encoders and collisions of the simulated base.

Kinematics: the seed thesis §2.2 and its Arduino code (v1 = vx − vy − (a+b)ω, …).
Motor: first-order step response θ(t) = ω∞ (t − τ (1 − e^(−t/τ))).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from mecanav.robot import RobotDescription
from mecanav.se2 import Pose2, Twist2
from services.sim.config import SimConfig, SlipConfig, SlipPatch
from services.sim.core import (
    Circle,
    CommandError,
    MovingBox,
    Simulation,
    WorldError,
    forward_kinematics,
    inverse_kinematics,
)
from tests.sim.conftest import open_world

ROBOT = RobotDescription()
K_M = ROBOT.half_wheelbase_m + ROBOT.half_track_m


def _wheel_angle(cfg: SimConfig, pwm: float, t_s: float) -> float:
    motor = cfg.motor
    w_inf = motor.full_pwm_speed_rad_s * pwm / 255.0
    tau = motor.time_constant_s
    return w_inf * (t_s - tau * (1.0 - math.exp(-t_s / tau)))


def _run(sim: Simulation, pwm, seconds: float):
    out = None
    for _ in range(round(seconds / sim.dt_s)):
        out = sim.step(np.asarray(pwm, dtype=float))
    return out


def test_inverse_then_forward_kinematics_is_the_identity():
    twist = Twist2(vx=0.3, vy=-0.2, wz=0.7)
    wheels = inverse_kinematics(twist, K_M)
    np.testing.assert_allclose(
        wheels, [0.3 + 0.2 - 0.14, 0.3 - 0.2 + 0.14, 0.3 - 0.2 - 0.14, 0.3 + 0.2 + 0.14]
    )
    back = forward_kinematics(wheels, K_M)
    assert (back.vx, back.vy, back.wz) == pytest.approx((0.3, -0.2, 0.7))


@pytest.mark.parametrize(
    ("signs", "axis"),
    [
        ((1, 1, 1, 1), "x"),  # forward
        ((-1, 1, 1, -1), "y"),  # strafe left
        ((-1, 1, -1, 1), "yaw"),  # turn counter-clockwise
    ],
)
def test_wheel_commands_give_the_closed_form_body_motion_without_slip(
    no_slip, signs, axis
):
    sim = Simulation(open_world(), Pose2(), no_slip)
    pwm = 128.0
    out = _run(sim, [s * pwm for s in signs], 2.0)
    rim = ROBOT.wheel_radius_m * _wheel_angle(no_slip, pwm, 2.0)
    expected = {
        "x": (rim, 0.0, 0.0),
        "y": (0.0, rim, 0.0),
        "yaw": (0.0, 0.0, rim / K_M),
    }
    got = (out.pose.x, out.pose.y, math.remainder(out.pose.yaw, 2 * math.pi))
    want = expected[axis]
    if axis == "yaw":
        want = (0.0, 0.0, math.remainder(want[2], 2 * math.pi))
    assert got == pytest.approx(want, abs=1e-9)


def test_encoders_count_48960_per_wheel_turn(no_slip):
    sim = Simulation(open_world(), Pose2(), no_slip)
    out = _run(sim, [200.0] * 4, 1.5)
    angle = _wheel_angle(no_slip, 200.0, 1.5)
    expected = math.floor(angle / (2 * math.pi) * 48_960)
    np.testing.assert_array_equal(out.encoder_counts, [expected] * 4)
    assert out.encoder_counts.dtype == np.int64


def test_pwm_inside_the_dead_band_does_not_move_the_robot(no_slip):
    sim = Simulation(open_world(), Pose2(), no_slip)
    out = _run(sim, [9.0, -9.0, 5.0, 0.0], 1.0)
    assert out.pose == Pose2()
    np.testing.assert_array_equal(out.encoder_counts, [0, 0, 0, 0])


def test_bad_pwm_is_refused_with_the_values():
    sim = Simulation(open_world(), Pose2(), SimConfig())
    with pytest.raises(CommandError, match="-255..255"):
        sim.step(np.array([0.0, 300.0, 0.0, 0.0]))
    with pytest.raises(CommandError, match="4 finite values"):
        sim.step(np.array([0.0, 0.0]))


def test_collision_stops_the_robot_at_the_wall_and_reports_once(no_slip):
    sim = Simulation(open_world(wall_x_m=3.0), Pose2(x=1.0), no_slip)
    events = []
    xs = []
    for _ in range(800):
        out = sim.step(np.full(4, 255.0))
        xs.append(out.pose.x)
        if out.collision is not None:
            events.append(out.collision)
    front = max(xs) + ROBOT.footprint.length_m / 2
    assert front < 3.0  # never into the wall
    assert front > 3.0 - 0.05  # but right up against it
    assert len(events) == 1 and events[0].kind == "map"
    assert events[0].robot_speed_m_s > 0.3  # driven into it near full speed
    assert out.in_contact and out.twist == Twist2()


def test_a_mover_walking_into_the_robot_at_rest_is_told_apart(no_slip):
    """The walking person comes to the robot; the robot never moves."""
    person = MovingBox(
        waypoints=((3.0, 0.0), (-3.0, 0.0)), length_m=0.3, width_m=0.3, speed_m_s=0.5
    )
    sim = Simulation(open_world(moving=[person]), Pose2(y=0.0), no_slip)
    events = []
    for _ in range(int(6.0 / sim.dt_s)):
        out = sim.step(np.zeros(4))
        if out.collision is not None:
            events.append(out.collision)
    assert events and events[0].kind == "moving_box"
    assert events[0].robot_speed_m_s < 1e-9


def test_a_yielding_mover_waits_a_gap_short_of_the_robot_then_walks_on(no_slip):
    """A person (yields) walks at the robot, stops 10 cm short, and walks on
    along its timetable once the robot has driven out of its way."""
    person = MovingBox(
        waypoints=((3.0, 0.0), (-3.0, 0.0)),
        length_m=0.3,
        width_m=0.3,
        speed_m_s=0.5,
        yields=True,
    )
    world = open_world(moving=[person])
    sim = Simulation(world, Pose2(), no_slip)
    for _ in range(int(6.0 / sim.dt_s)):
        out = sim.step(np.zeros(4))
        assert out.collision is None
    mx, _ = world.moving_centres(np.array([sim.t_s]))
    gap = mx[0, 0] - 0.15 - ROBOT.footprint.length_m / 2
    assert 0.05 < gap < 0.1 + 1e-9
    # Strafe out of the way (+y) and the person walks past.
    for _ in range(int(3.0 / sim.dt_s)):
        out = sim.step(np.array([-150.0, 150.0, 150.0, -150.0]))
    assert out.pose.y > 0.4
    for _ in range(int(3.0 / sim.dt_s)):
        sim.step(np.zeros(4))
    mx, _ = world.moving_centres(np.array([sim.t_s]))
    assert mx[0, 0] < -0.3


def test_collision_with_an_obstacle_missing_from_the_map(no_slip):
    world = open_world(circles=[Circle(x=2.0, y=0.0, radius_m=0.3)])
    sim = Simulation(world, Pose2(), no_slip)
    out = _run(sim, [150.0] * 4, 5.0)
    assert out.in_contact
    assert out.pose.x + 0.2 < 2.0 - 0.3 + 1e-9


def test_start_pose_inside_an_obstacle_is_refused():
    with pytest.raises(WorldError, match="footprint touches map"):
        Simulation(open_world(wall_x_m=1.0), Pose2(x=0.9), SimConfig())


def _odometry_distance(counts: np.ndarray) -> float:
    return float(np.mean(counts)) * ROBOT.metres_per_count


def test_default_slip_makes_wheel_odometry_overestimate_by_a_few_percent():
    sim = Simulation(open_world(), Pose2(), SimConfig(seed=3))
    out = _run(sim, [150.0] * 4, 8.0)
    ratio = _odometry_distance(out.encoder_counts) / math.hypot(out.pose.x, out.pose.y)
    assert 1.005 < ratio < 1.05
    assert abs(out.pose.y) > 1e-4  # uneven slip also pushes the robot sideways


def test_slippery_patch_loses_more_ground_than_normal_floor():
    patch = SlipPatch(x_min=-1.0, y_min=-1.0, x_max=50.0, y_max=1.0, slip_mean=0.3)
    plain = SimConfig(slip=SlipConfig(mean=0.02, std=0.0))
    icy = SimConfig(slip=SlipConfig(mean=0.02, std=0.0, patches=[patch]))
    distances = []
    for cfg in (plain, icy):
        out = _run(Simulation(open_world(), Pose2(), cfg), [150.0] * 4, 3.0)
        distances.append(out.pose.x / _odometry_distance(out.encoder_counts))
    # Ground/encoder distance is 1 − slip (to encoder quantisation); on the
    # patch the slip relaxes from 0.02 towards 0.3 with the 0.5 s time constant.
    assert distances[0] == pytest.approx(0.98, abs=1e-4)
    assert 0.70 < distances[1] < 0.76


class WheelSpeedPid:
    """TEST DOUBLE for the firmware's per-wheel PID (the real one is C++).

    PI on wheel speed measured from encoder count differences, PWM out.
    """

    def __init__(self, kp: float, ki: float, dt_s: float) -> None:
        self.kp, self.ki, self.dt_s = kp, ki, dt_s
        self.integral = np.zeros(4)
        self.last_counts = np.zeros(4, dtype=np.int64)

    def pwm(self, target_m_s: np.ndarray, counts: np.ndarray) -> np.ndarray:
        speed = (counts - self.last_counts) * ROBOT.metres_per_count / self.dt_s
        self.last_counts = counts
        error = target_m_s - speed
        self.integral = np.clip(self.integral + error * self.dt_s, -2.0, 2.0)
        return np.clip(self.kp * error + self.ki * self.integral, -255, 255)


def test_wheel_speed_targets_through_a_pid_double_give_the_commanded_twist(no_slip):
    sim = Simulation(open_world(), Pose2(), no_slip)
    pid = WheelSpeedPid(kp=200.0, ki=2000.0, dt_s=sim.dt_s)
    target = Twist2(vx=0.3, vy=0.1, wz=0.0)
    wheels = inverse_kinematics(target, K_M)
    counts = np.zeros(4, dtype=np.int64)
    start = None
    for i in range(400):
        out = sim.step(pid.pwm(wheels, counts))
        counts = out.encoder_counts
        if i == 199:
            start = out.pose
    vx = (out.pose.x - start.x) / 2.0
    vy = (out.pose.y - start.y) / 2.0
    assert (vx, vy) == pytest.approx((0.3, 0.1), abs=0.005)
