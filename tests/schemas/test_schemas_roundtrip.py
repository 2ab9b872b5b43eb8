"""Every message round-trips through msgpack; bulk arrays stay numpy buffers."""

from __future__ import annotations

import msgspec
import numpy as np
import pytest

import schemas
from mecanav.runtime.codec import any_decoder, decoder, encode
from schemas import (
    Imu,
    LaserScan,
    OccupancyGrid,
    ParticleCloud,
    Pose,
    PoseWithCovariance,
    Quaternion,
    Vector3,
)


@pytest.mark.parametrize(
    "message_type", schemas.MESSAGE_TYPES, ids=lambda t: t.__name__
)
def test_every_message_round_trips_with_defaults(message_type):
    message = message_type()
    assert decoder(message_type).decode(encode(message)) == message
    assert any_decoder().decode(encode(message)) == message


def test_a_populated_imu_round_trips_exactly():
    imu = Imu(
        stamp_ns=1_700_000_000_123_456_789,
        frame_id="base_link",
        orientation=Quaternion.from_yaw(0.3),
        orientation_covariance=(0.001,) * 9,
        angular_velocity=Vector3(z=0.5),
        linear_acceleration=Vector3(z=9.81),
    )
    assert decoder(Imu).decode(encode(imu)) == imu


def test_laser_scan_of_360_beams_round_trips_as_numpy_views():
    rng = np.random.default_rng(0)
    ranges = rng.uniform(0.13, 8.0, 360).astype(np.float32)
    ranges[::17] = np.inf
    scan = LaserScan.from_arrays(
        ranges,
        rng.uniform(0, 255, 360),
        stamp_ns=5,
        frame_id="laser",
        angle_min=0.0,
        angle_increment=np.deg2rad(1.0),
    )
    back = decoder(LaserScan).decode(encode(scan))
    assert isinstance(back.ranges, bytes)
    assert isinstance(back.ranges_m, np.ndarray)
    assert back.ranges_m.dtype == np.float32
    np.testing.assert_array_equal(back.ranges_m, ranges)
    assert back.angles_rad[90] == pytest.approx(np.pi / 2)


def test_occupancy_grid_2048_squared_round_trips_without_python_lists():
    cells = np.random.default_rng(1).integers(-1, 101, (2048, 2048), dtype=np.int8)
    grid = OccupancyGrid.from_array(cells, resolution_m=0.05, frame_id="map")
    payload = encode(grid)
    assert len(payload) < cells.size + 200
    back = decoder(OccupancyGrid).decode(payload)
    assert back.cells_array.shape == (2048, 2048)
    np.testing.assert_array_equal(back.cells_array, cells)


def test_grid_whose_size_disagrees_with_its_cells_is_refused():
    with pytest.raises(ValueError, match="3 x 3"):
        OccupancyGrid(width=3, height=3, cells=b"\x00" * 8)


@pytest.mark.parametrize(
    "bad",
    [
        LaserScan(ranges=b"\x00" * 8),
        OccupancyGrid(width=2, height=2, cells=b"\x00" * 4),
        ParticleCloud(poses=b"\x00" * 24),
    ],
    ids=["scan", "grid", "particles"],
)
def test_a_payload_whose_arrays_do_not_fit_fails_to_decode(bad):
    """__post_init__ runs on decode, so such a payload is malformed, not a crash."""
    raw = msgspec.msgpack.decode(encode(bad))
    for field in type(bad).array_fields:
        raw[field] = raw[field][:-1]
    with pytest.raises(msgspec.ValidationError):
        decoder(type(bad)).decode(msgspec.msgpack.encode(raw))


def test_particle_cloud_carries_rows_of_x_y_yaw_and_weights():
    poses = np.arange(12, dtype=np.float32).reshape(4, 3)
    cloud = ParticleCloud.from_array(
        poses, weights=np.full(4, 0.25, np.float32).tobytes()
    )
    back = decoder(ParticleCloud).decode(encode(cloud))
    np.testing.assert_array_equal(back.poses_array, poses)
    np.testing.assert_array_equal(back.weights_array, np.full(4, 0.25))


def test_wrong_message_type_is_a_validation_error_naming_the_tag():
    with pytest.raises(msgspec.ValidationError, match=r"\$\.type"):
        decoder(LaserScan).decode(encode(Imu()))


def test_old_reader_ignores_a_field_added_later_and_new_reader_defaults_it():
    class ScanV1(msgspec.Struct, kw_only=True, tag="LaserScan", tag_field="type"):
        stamp_ns: int = 0
        frame_id: str = ""

    newer = LaserScan(stamp_ns=7, frame_id="laser", range_max=8.0)
    assert msgspec.msgpack.decode(encode(newer), type=ScanV1) == ScanV1(
        stamp_ns=7, frame_id="laser"
    )
    older = msgspec.msgpack.encode(ScanV1(stamp_ns=7, frame_id="laser"))
    assert decoder(LaserScan).decode(older) == LaserScan(stamp_ns=7, frame_id="laser")


def test_planar_pose_helpers_agree_on_yaw():
    pose = Pose.planar(1.0, 2.0, -2.5)
    assert pose.to_2d().yaw == pytest.approx(-2.5)
    assert PoseWithCovariance().covariance_matrix.shape == (6, 6)


def test_json_schema_covers_every_message():
    _, components = msgspec.json.schema_components(schemas.MESSAGE_TYPES)
    for message_type in schemas.MESSAGE_TYPES:
        assert message_type.__name__ in components
