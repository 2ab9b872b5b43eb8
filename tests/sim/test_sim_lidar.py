"""Delta-2A frames, checked by a tiny independent reader written from
docs/devices.md."""

from __future__ import annotations

import math
import struct

import numpy as np
import pytest

from mecanav.se2 import Pose2
from services.sim.config import SimConfig, SimLidarConfig, SlipConfig
from services.sim.core import Circle, Simulation, encode_frame
from services.sim.core.lidar import checksum
from tests.sim.conftest import open_world


def read_frame(data: bytes) -> dict:
    """Parse one 0xAD frame per docs/devices.md; asserts every invariant."""
    assert data[0] == 0xAA
    length = struct.unpack(">H", data[1:3])[0]
    assert data[1] == 0 and 6 <= length <= 250
    assert len(data) == length + 2
    assert data[3] in (0, 1) and data[4] == 0x61 and data[5] == 0xAD
    param_len = struct.unpack(">H", data[6:8])[0]
    assert length == 8 + param_len
    total = 0
    for b in data[:length]:
        total = (total + b) & 0xFFFF
    assert struct.unpack(">H", data[length : length + 2])[0] == total
    speed = data[8] * 0.05
    offset = struct.unpack(">h", data[9:11])[0] * 0.01
    start = struct.unpack(">H", data[11:13])[0] * 0.01
    n = (param_len - 5) // 3
    samples = [
        (data[13 + 3 * i], struct.unpack(">H", data[14 + 3 * i : 16 + 3 * i])[0] / 4.0)
        for i in range(n)
    ]
    return {"speed": speed, "offset": offset, "start": start, "samples": samples}


def test_checksum_matches_the_vendor_speed_error_frame():
    # docs/devices.md: AA 00 09 00 61 AE 00 01 69 02 2C -> sum 0x022C.
    frame = bytes.fromhex("AA00090061AE000169022C")
    assert checksum(frame[:9]) == 0x022C


def test_encoded_frame_reads_back_with_the_vendor_layout():
    data = encode_frame(
        start_centideg=27000,
        speed_byte=130,
        quality=np.array([0, 70, 84], dtype=np.uint8),
        distance_units=np.array([0, 8506, 9080]),
        protocol_version=1,
        offset_centideg=135,
    )
    frame = read_frame(data)
    assert frame["speed"] == pytest.approx(6.5)
    assert frame["offset"] == pytest.approx(1.35)
    assert frame["start"] == pytest.approx(270.0)
    # The worked example's second and third samples: 2126.5 mm and 2270.0 mm.
    assert frame["samples"] == [(0, 0.0), (70, 2126.5), (84, 2270.0)]


def _quiet_lidar(**kw) -> SimConfig:
    lidar = SimLidarConfig(
        range_noise_m=0.0,
        range_noise_per_m=0.0,
        dropout_probability=0.0,
        grazing_dropout_probability=0.0,
        **kw,
    )
    return SimConfig(slip=SlipConfig(mean=0.0, std=0.0), lidar=lidar)


def test_a_turn_is_16_valid_frames_with_start_angles_0_to_337_5():
    cfg = _quiet_lidar()
    world = open_world(size_m=12.0, circles=[Circle(x=1.5, y=1.0, radius_m=0.3)])
    sim = Simulation(world, Pose2(), cfg)
    frames = []
    while len(frames) < 32:
        frames.extend(sim.step(np.zeros(4)).lidar_frames)
    starts = [read_frame(f.data)["start"] for f in frames[:16]]
    assert starts == pytest.approx([22.5 * k for k in range(16)])
    # Reference: the laser at (-0.1, 0) turned -90°, device angles clockwise.
    device = np.radians(np.arange(368) * 360.0 / 368)
    truth = world.cast(
        np.full(368, -0.1), np.zeros(368), -np.pi / 2 - device, np.zeros(368), 8.0
    ).range_m
    for k, frame in enumerate(frames):
        decoded = read_frame(frame.data)
        assert decoded["speed"] == pytest.approx(7.0)
        assert len(decoded["samples"]) == 23
        expected = truth[(k % 16) * 23 : (k % 16 + 1) * 23]
        for (quality, dist_mm), want in zip(decoded["samples"], expected, strict=True):
            if np.isfinite(want):
                assert quality == 180
                assert dist_mm == pytest.approx(want * 1000.0, abs=0.13)
            else:
                assert (quality, dist_mm) == (0, 0.0)
    assert np.isfinite(truth).sum() > 10  # the post is in view
    # The stamps advance by one frame period: 23 samples at 7 Hz x 368 per turn.
    period_ns = 23 / (7.0 * 368) * 1e9
    steps = np.diff([f.stamp_ns for f in frames])
    np.testing.assert_allclose(steps, period_ns, atol=1)


def test_sample_angles_turn_clockwise_from_the_laser_mount():
    # A wall 3 m ahead of the robot (+x). The laser is turned −90°, so the
    # wall is at laser yaw +90°, i.e. device angle 270° when angles run clockwise.
    cfg = _quiet_lidar()
    sim = Simulation(open_world(wall_x_m=2.9), Pose2(), cfg)
    frames = []
    while len(frames) < 16:
        frames.extend(sim.step(np.zeros(4)).lidar_frames)
    ranges = np.concatenate([f.range_m for f in frames[:16]])
    angles = np.arange(368) * 360.0 / 368
    nearest = angles[np.nanargmin(ranges)]
    assert nearest == pytest.approx(270.0, abs=1.0)
    assert np.nanmin(ranges) == pytest.approx(2.9 + 0.1, abs=1e-3)


def _one_turn(sim: Simulation) -> np.ndarray:
    frames = []
    while len(frames) < 16:
        frames.extend(sim.step(np.zeros(4)).lidar_frames)
    return np.concatenate([f.range_m for f in frames[:16]])


@pytest.mark.parametrize(("grazing", "max_angle_deg"), [(0.0, 82.1), (1.0, 75.0)])
def test_out_of_range_and_grazing_samples_read_zero(grazing, max_angle_deg):
    # A long wall 1.1 m from the laser: a beam φ off the normal reads 1.1/cos φ,
    # in range up to φ = acos(1.1/8) = 82.1°; grazing dropouts cut it at 75°.
    lidar = SimLidarConfig(
        range_noise_m=0.0,
        range_noise_per_m=0.0,
        dropout_probability=0.0,
        grazing_dropout_probability=grazing,
    )
    cfg = SimConfig(lidar=lidar)
    ranges = _one_turn(Simulation(open_world(size_m=40.0, wall_x_m=1.0), Pose2(), cfg))
    valid = ranges[np.isfinite(ranges)]
    assert valid.max() <= 8.0 and valid.min() == pytest.approx(1.1, abs=1e-3)
    widest = math.degrees(math.acos(1.1 / valid.max()))
    assert widest == pytest.approx(max_angle_deg, abs=1.5)


def test_dropouts_follow_the_configured_probability():
    def finite_count(p: float) -> int:
        lidar = SimLidarConfig(dropout_probability=p, grazing_dropout_probability=p)
        world = open_world(size_m=6.0, wall_x_m=2.0)
        sim = Simulation(world, Pose2(), SimConfig(lidar=lidar))
        return sum(int(np.isfinite(_one_turn(sim)).sum()) for _ in range(5))

    assert finite_count(0.2) / finite_count(0.0) == pytest.approx(0.8, abs=0.05)


def test_a_spinning_robot_smears_the_turn():
    # The robot turns while the head spins: each sample is cast from its own pose,
    # so a wall seen through a rotating robot is not where a still robot sees it.
    cfg = _quiet_lidar()
    still = Simulation(open_world(wall_x_m=2.0), Pose2(), cfg)
    turning = Simulation(open_world(wall_x_m=2.0), Pose2(), cfg)
    a, b = [], []
    while len(a) < 32:
        a.extend(still.step(np.zeros(4)).lidar_frames)
        b.extend(turning.step(np.array([-255.0, 255.0, -255.0, 255.0])).lidar_frames)
    ra = np.concatenate([f.range_m for f in a[16:32]])
    rb = np.concatenate([f.range_m for f in b[16:32]])
    assert np.nanmax(np.abs(ra - rb)) > 0.1
    assert math.isfinite(np.nanmin(rb))


def test_each_sample_matches_ray_casting_from_the_pose_at_its_own_time():
    # Turning and driving in the lab: every valid sample must agree with a cast
    # from the robot's true pose at that sample's time, within 4 σ of the
    # range noise model (σ = 0.01 m + 0.002 · r).
    from services.sim.worlds import load_world

    lab = load_world("lab")
    cfg = SimConfig(lidar=SimLidarConfig(dropout_probability=0.0))
    sim = Simulation(lab.world, lab.start, cfg)
    stamps, xs, ys, yaws = [0], [lab.start.x], [lab.start.y], [lab.start.yaw]
    frames = []
    for _ in range(150):
        out = sim.step(np.array([40.0, 160.0, 40.0, 160.0]))
        stamps.append(out.stamp_ns)
        xs.append(out.pose.x)
        ys.append(out.pose.y)
        yaws.append(yaws[-1] + math.remainder(out.pose.yaw - yaws[-1], 2 * math.pi))
        frames.extend(out.lidar_frames)
    assert not out.in_contact and abs(yaws[-1] - yaws[0]) > 1.0
    n = 23
    residuals, sigmas = [], []
    for frame in frames[16:]:
        k = frame.start_centideg // 2250
        i = np.arange(n)
        j = (frame.stamp_ns * 7.0 * 368 / 1e9) - (n - 1) + i  # global sample index
        t_ns = np.round(j / (7.0 * 368) * 1e9)
        x = np.interp(t_ns, stamps, xs)
        y = np.interp(t_ns, stamps, ys)
        yaw = np.interp(t_ns, stamps, yaws)
        ox, oy = x - 0.1 * np.cos(yaw), y - 0.1 * np.sin(yaw)
        device = (k * n + i) * 2 * math.pi / 368
        truth = lab.world.cast(ox, oy, yaw - math.pi / 2 - device, t_ns * 1e-9, 8.5)
        ok = np.isfinite(frame.range_m)
        residuals.append(frame.range_m[ok] - truth.range_m[ok])
        sigmas.append(0.01 + 0.002 * truth.range_m[ok])
    res = np.concatenate(residuals) / np.concatenate(sigmas)
    assert res.size > 1000
    assert np.mean(np.abs(res) < 4.0) > 0.999
    assert np.std(res) == pytest.approx(1.0, abs=0.1)
