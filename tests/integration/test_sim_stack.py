"""The simulator with the real Pi-side drivers as processes, on loopback, in sim time.

sim (firmware in the loop) + base_driver + lidar + imu_bridge, each its own
process on private pty paths and ports, at 2× real time; the test's node is
the Zenoh router and follows the simulator's clock. It drives a scripted
``cmd_vel`` sequence in simulated time and checks each driver's output
against ``sim/truth``: wheel odometry within the slip model's error, every
scan against ray casting from the true pose within the lidar noise model,
the phone's yaw within its rotation-vector noise.
"""

from __future__ import annotations

import math
import threading

import numpy as np
import pytest

from harness.sim_config import DRIVERS, run_config
from harness.stack import Part, Stack
from mecanav.config import MecanavConfig, load_config
from mecanav.device_clock import ClockParams
from mecanav.runtime import Node
from mecanav.se2 import wrap_angle
from schemas import ResetOdometryRequest, Twist, TwistStamped, Vector3
from services.sim.worlds import HERE, load_world
from tests.conftest import free_port, wait_until

pytestmark = [
    pytest.mark.slow,
    pytest.mark.timeout(90),
    pytest.mark.needs_firmware,
]

SPEED = 2.0
CMD_PERIOD_NS = 50_000_000
# (vx, vy, wz, seconds): forward, strafe left, turn, diagonal; rest between.
SCRIPT = (
    (0.3, 0.0, 0.0, 3.0),
    (0.0, 0.2, 0.0, 2.0),
    (0.0, 0.0, 0.5, 2.0),
    (0.2, -0.15, 0.0, 2.5),
)
REST_S = 1.0
# A world of the lab's map and one box walking across the far end of the room.
WORLD = f"""
map = "{HERE / "lab.yaml"}"
[start]
x = 1.0
y = 1.0
yaw = 0.0
[[moving_boxes]]
waypoints = [[5.5, 4.6], [7.0, 4.6]]
length_m = 0.4
width_m = 0.3
speed_m_s = 0.4
"""


class Recorder:
    """Every message of the checked topics, in arrival order (Zenoh threads)."""

    def __init__(self, node: Node) -> None:
        self.lock = threading.Lock()
        self.truth, self.odom, self.scans, self.phone, self.states = [], [], [], [], []
        self.collisions = []
        for topic, store in (
            (node.keys.sim_truth, self.truth),
            (node.keys.odom_wheel, self.odom),
            (node.keys.scan, self.scans),
            (node.keys.imu_phone, self.phone),
            (node.keys.base_state, self.states),
            (node.keys.sim_collisions, self.collisions),
        ):
            node.subscribe(topic, lambda m, store=store: self._add(store, m))

    def _add(self, store: list, message) -> None:
        with self.lock:
            store.append(message)

    def latest(self, store: list):
        with self.lock:
            return store[-1] if store else None


class Truth:
    """sim/truth as arrays, interpolated at any stamp (yaw unwrapped)."""

    def __init__(self, messages) -> None:
        self.t = np.array([m.stamp_ns for m in messages], dtype=float)
        poses = [m.pose.pose.to_2d() for m in messages]
        self.x = np.array([p.x for p in poses])
        self.y = np.array([p.y for p in poses])
        self.yaw = np.unwrap([p.yaw for p in poses])
        self.wz = np.array([m.twist.twist.angular.z for m in messages])
        self.v = np.array(
            [
                math.hypot(m.twist.twist.linear.x, m.twist.twist.linear.y)
                for m in messages
            ]
        )

    def at(self, stamp_ns):
        t = np.asarray(stamp_ns, dtype=float)
        return (
            np.interp(t, self.t, self.x),
            np.interp(t, self.t, self.y),
            np.interp(t, self.t, self.yaw),
        )

    def speed_near(self, stamp_ns: float, window_ns: float) -> tuple[float, float]:
        """Largest |v| and |wz| within ``window_ns`` of ``stamp_ns``."""
        near = np.abs(self.t - stamp_ns) <= window_ns
        if not near.any():
            return 0.0, 0.0
        return float(self.v[near].max()), float(np.abs(self.wz[near]).max())


def _wait(what: str, ready, stack: Stack, timeout_s: float = 40.0) -> None:
    wait_until(
        what, ready, timeout_s, poll_s=0.05, check=stack.check, details=stack.logs
    )


def _drive(node: Node, vx: float, vy: float, wz: float, seconds: float) -> None:
    """Publish cmd_vel every 50 ms of simulated time for ``seconds`` of it."""
    pub = node.publisher(node.keys.cmd_vel)
    cmd = TwistStamped(twist=Twist(linear=Vector3(x=vx, y=vy), angular=Vector3(z=wz)))
    now = node.clock.now_ns()
    end = now + round(seconds * 1e9)
    while now < end:
        pub.put(cmd)
        assert node.clock.sleep_until(now + CMD_PERIOD_NS, threading.Event())
        now = node.clock.now_ns()


def _phone_clock_fitted_ns(first_phone_ns: int) -> int:
    """When imu_bridge's phone clock fit spans its window, surely: the first
    bucket's minimum lies within one bucket of the first sample."""
    params = ClockParams()
    return first_phone_ns + round((params.min_span_s + params.bucket_s) * 1e9)


def _relative(origin, x, y, yaw):
    """A world pose in the frame of ``origin`` (x, y, yaw)."""
    ox, oy, oyaw = origin
    c, s = math.cos(oyaw), math.sin(oyaw)
    dx, dy = x - ox, y - oy
    return c * dx + s * dy, -s * dx + c * dy, wrap_angle(yaw - oyaw)


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    """Run the stack once through the script; every test checks one driver."""
    run_dir = tmp_path_factory.mktemp("sim_stack")
    (run_dir / "world.toml").write_text(WORLD)
    config_path = run_config(
        run_dir, free_port(), world=str(run_dir / "world.toml"), speed=SPEED
    )
    parts = [Part(service) for service in ("sim", *DRIVERS)]
    with Stack(
        parts, log_dir=run_dir, config=config_path, sim_time=True, own_router=True
    ) as stack:
        node = stack.node
        rec = Recorder(node)
        node.publisher(node.keys.cmd_vel)
        _wait(
            "base_driver connected, scans and phone samples flowing",
            lambda: (
                (s := rec.latest(rec.states)) is not None
                and s.link == "connected"
                and rec.latest(rec.scans) is not None
                and rec.latest(rec.phone) is not None
            ),
            stack,
        )
        node.call(node.keys.reset_odometry, ResetOdometryRequest(), timeout_s=5.0)
        # At rest until the phone's clock is fitted, so that every turn is
        # stamped by the fit and not by the smallest offset seen before it,
        # which one late step of a starved machine's followed clock sets.
        # REST_S more after it: a sample of the first leg's start stamped a
        # few ms early is still after the fit.
        fitted_ns = _phone_clock_fitted_ns(rec.phone[0].stamp_ns)
        rest_s = max(0.0, (fitted_ns - node.clock.now_ns()) / 1e9) + REST_S
        _drive(node, 0.0, 0.0, 0.0, rest_s)
        origin = rec.latest(rec.truth).pose.pose.to_2d()
        legs = []
        for vx, vy, wz, seconds in SCRIPT:
            _drive(node, vx, vy, wz, seconds)
            _drive(node, 0.0, 0.0, 0.0, REST_S)
            legs.append((rec.latest(rec.odom), rec.latest(rec.truth)))
        # Backwards, then silence: base_driver's own cmd_vel timeout stops it.
        _drive(node, -0.3, 0.0, 0.0, 1.0)
        last_cmd_ns = node.clock.now_ns()
        assert node.clock.sleep_until(last_cmd_ns + 1_500_000_000, threading.Event())
        stack.check()
        with rec.lock:
            recorded = {
                name: list(getattr(rec, name))
                for name in ("truth", "scans", "phone", "states", "collisions")
            }
    return {
        "config": load_config(config_path),
        "world": load_world(run_dir / "world.toml"),
        "origin": (origin.x, origin.y, origin.yaw),
        "legs": legs,
        "last_cmd_ns": last_cmd_ns,
        **recorded,
        "truth": Truth(recorded["truth"]),
    }


def test_wheel_odometry_tracks_the_truth_within_the_slip_models_error(run):
    """Each leg ends at rest. Odometry counts wheel turns, the ground moved
    (1 − s) of them: s is 2 % ± 3 % (0.5 s correlation) per wheel, so the
    position error stays within (|mean| + 3 σ √(2τ/T)) of the path, T the
    shortest leg, plus 1 cm of quantisation and timing; the heading comes
    from the DMP (drift ~2e-4 rad/s) and is held to 0.02 rad.
    """
    config: MecanavConfig = run["config"]
    slip = config.sim.slip
    t_leg = min(seconds for *_, seconds in SCRIPT)
    per_m = abs(slip.mean) + 3 * slip.std * math.sqrt(
        2 * slip.correlation_time_s / t_leg
    )
    path_m = 0.0
    previous = (0.0, 0.0)
    for odom, truth in run["legs"]:
        t = truth.pose.pose.to_2d()
        x, y, yaw = _relative(run["origin"], t.x, t.y, t.yaw)
        path_m += math.hypot(x - previous[0], y - previous[1])
        previous = (x, y)
        o = odom.pose.pose.to_2d()
        error_m = math.hypot(o.x - x, o.y - y)
        assert error_m < per_m * path_m + 0.01, (error_m, path_m, (o.x, o.y), (x, y))
        assert abs(wrap_angle(o.yaw - yaw)) < 0.02
    assert path_m > 1.8  # the robot really drove the script
    # Slip loses ground: on the first leg (straight ahead) the wheels claim more.
    odom, truth = run["legs"][0]
    t = truth.pose.pose.to_2d()
    assert odom.pose.pose.to_2d().x > _relative(run["origin"], t.x, t.y, t.yaw)[0]
    states = run["states"]
    assert all(s.link == "connected" for s in states[-50:])
    assert not run["collisions"]


def test_the_drivers_timeouts_run_on_simulated_time(run):
    """At 2× real time: base_driver re-sends commands every 50 ms of sim time,
    so the firmware's 300 ms watchdog never trips once connected; when
    cmd_vel stops, the driver's timeout (on its sim clock) commands
    zero, and the robot stops that timeout (0.25 s) + a tick + the ramp down
    later in sim time, not 0.25 s of wall time (0.5 s of sim time) later.
    """
    connected = [s for s in run["states"] if s.link == "connected"]
    # Tripped from boot until the first command (firmware README), never after.
    armed = next(i for i, s in enumerate(connected) if not s.watchdog_tripped)
    assert not any(s.watchdog_tripped for s in connected[armed:])
    truth: Truth = run["truth"]
    after = (truth.t > run["last_cmd_ns"]) & (truth.v < 0.005)
    stopped_s = (truth.t[after][0] - run["last_cmd_ns"]) * 1e-9
    timeout_s = run["config"].base_driver.cmd_vel_timeout_s
    assert timeout_s - 0.05 < stopped_s < timeout_s + 0.3, stopped_s
    final = [s for s in connected if s.stamp_ns > run["last_cmd_ns"] + 1e9]
    assert final and all(s.targets_mps == (0.0, 0.0, 0.0, 0.0) for s in final)


def test_each_scan_matches_ray_casting_from_the_true_pose(run):
    """Beam k (laser frame, counter-clockwise) against rays cast from the
    laser's true pose at the beam's own time. Each beam is one sample at its
    own angle (native bins; 0.1° is left for rounding), and the stamp (the
    turn's first frame's arrival less a frame's sweep) lies up to ~20 ms
    off the measurement (the simulator's 10 ms steps and clock), so each
    beam is compared with the rays over ±(0.1° + |wz|·70 ms) and accepted
    within 3 σ(r) = 3 (0.01 + 0.002 r) plus |v|·70 ms. Dropouts (no return)
    are allowed, but a return where there is nothing is not.
    """
    config: MecanavConfig = run["config"]
    lidar = config.sim.lidar
    mount = config.robot.laser
    truth: Truth = run["truth"]
    world = run["world"].world
    scans = [s for s in run["scans"] if truth.t[0] <= s.stamp_ns <= truth.t[-1]]
    assert len(scans) > 40  # ~7 Hz over the script
    late_s = 0.07
    fractions = []
    for scan in scans:
        ranges = scan.ranges_m.astype(float)
        n = ranges.shape[0]
        angles = scan.angle_min + scan.angle_increment * np.arange(n)
        # Clockwise head: the laser angle a was measured at device angle 2π − a.
        device = (-angles) % (2 * math.pi)
        t_beam = (
            scan.stamp_ns
            - late_s / 2 * 1e9
            + device / (2 * math.pi) * (scan.scan_time * 1e9)
        )
        v, wz = truth.speed_near(scan.stamp_ns, 0.3e9)
        half = math.radians(0.1) + wz * late_s
        offsets = np.linspace(-half, half, 5)
        x, y, yaw = truth.at(t_beam)
        c, s = np.cos(yaw), np.sin(yaw)
        ox = x + c * mount.x - s * mount.y
        oy = y + s * mount.x + c * mount.y
        cast = np.stack(
            [
                world.cast(
                    ox, oy, yaw + mount.yaw + angles + d, t_beam * 1e-9, 9.0
                ).range_m
                for d in offsets
            ]
        )
        lo, hi = cast.min(axis=0), cast.max(axis=0)
        valid = np.isfinite(ranges)
        sigma = lidar.range_noise_m + lidar.range_noise_per_m * ranges
        tol = 3 * sigma + v * late_s
        ok = (ranges >= lo - tol) & (ranges <= hi + tol)
        fractions.append(ok[valid].mean())
        assert valid.sum() > 0.5 * n  # the lab's walls are all in range
    fractions = np.array(fractions)
    assert np.median(fractions) > 0.99
    assert fractions.min() > 0.95, fractions.min()


def test_phone_yaw_matches_the_truth_within_its_noise(run):
    """Rotation-vector noise 5 mrad per axis (σ); stamps mapped from the
    phone's clock lie within a few 10 ms clock ticks of the truth's, worth
    |wz|·30 ms, once the clock estimate spans its 10 s — the script starts
    only then. Before, its offset is the smallest seen, which one late step
    of a loaded machine's simulated clock (README: up to ~70 ms behind)
    sets, but the robot stands still and a late stamp costs nothing. Where
    the robot does not turn the errors are the noise alone: their RMS is
    within twice its σ."""
    truth: Truth = run["truth"]
    noise = run["config"].sim.phone.rotation_noise_rad
    fitted_ns = _phone_clock_fitted_ns(run["phone"][0].stamp_ns)
    checked, turning_before_fit, unturning = 0, 0, []
    for imu in run["phone"]:
        if not truth.t[0] <= imu.stamp_ns <= truth.t[-1]:
            continue
        _, _, yaw = truth.at(imu.stamp_ns)
        _, wz = truth.speed_near(imu.stamp_ns, 0.1e9)
        error = abs(wrap_angle(imu.orientation.yaw - float(yaw)))
        before_fit = imu.stamp_ns < fitted_ns
        turning_before_fit += before_fit and wz >= 0.01
        late_s = 0.07 if before_fit else 0.03
        assert error < 6 * noise + wz * late_s, (imu.stamp_ns, error)
        checked += 1
        if wz < 0.01:  # a 70 ms late stamp costs under 1 mrad
            unturning.append(error)
    assert turning_before_fit == 0
    assert checked > 500  # 50 Hz over ~20 s of simulated time
    assert len(unturning) > 300, len(unturning)  # it turns for 2 s of ~20
    assert np.sqrt(np.mean(np.square(unturning))) < 2 * noise
