"""Built-in worlds, world files, their errors, and the sim config section."""

from __future__ import annotations

import math
from pathlib import Path

import msgspec
import numpy as np
import pytest

from mecanav.robot import RobotDescription
from mecanav.se2 import Pose2
from services.sim.config import SimConfig
from services.sim.core import Simulation, World, footprint_samples
from services.sim.worlds import WorldFileError, list_worlds, load_world
from services.sim.worlds.generate import generate

WORLDS = Path(__file__).resolve().parents[2] / "services" / "sim" / "worlds"


def test_the_four_built_in_worlds_are_listed():
    assert list_worlds() == ["flat", "lab", "office_loop", "warehouse"]


@pytest.mark.parametrize("name", ["flat", "lab", "office_loop", "warehouse"])
def test_every_built_in_world_loads_and_its_start_is_free(name):
    loaded = load_world(name)
    assert loaded.grid.resolution_m == 0.05
    assert loaded.grid.cells.size < 400 * 400
    sim = Simulation(loaded.world, loaded.start, SimConfig())
    out = sim.step(np.zeros(4))
    assert not out.in_contact


def test_lab_is_about_8_by_6_metres_with_a_table_in_the_middle():
    lab = load_world("lab")
    free = lab.grid.cells == 0
    ys, xs = np.nonzero(free)
    width = (xs.max() - xs.min() + 1) * 0.05
    height = (ys.max() - ys.min() + 1) * 0.05
    assert (width, height) == pytest.approx((8.0, 6.0), abs=0.1)
    # The table: a beam from (1, 3) along +x stops at x = 2.8.
    hits = lab.world.cast(
        np.array([1.0]), np.array([3.0]), np.array([0.0]), np.zeros(1), 8.0
    )
    assert hits.range_m[0] == pytest.approx(1.8, abs=0.05)


def test_office_loop_centre_line_is_about_30_metres():
    loaded = load_world("office_loop")
    # Corridor 1.2 m wide round an 8.6 x 4.1 m block inside 11 x 6.5 m.
    centre = 2 * ((11.0 - 1.2) + (6.5 - 1.2))
    assert centre == pytest.approx(30.2)
    assert loaded.world.cast(
        np.array([0.6]), np.array([3.25 + 1.0]), np.array([0.0]), np.zeros(1), 8.0
    ).range_m[0] == pytest.approx(0.6, abs=0.06)


def test_regenerating_the_maps_gives_the_committed_bytes(tmp_path):
    for written in generate(tmp_path):
        assert written.read_bytes() == (WORLDS / written.name).read_bytes(), (
            written.name
        )


def test_a_world_file_with_obstacles_loads(tmp_path):
    (tmp_path / "w.toml").write_text(
        'map = "%s"\n[start]\nx = 1.0\ny = 1.0\nyaw = 0.5\n'
        "[[circles]]\nx = 3.0\ny = 3.0\nradius_m = 0.2\n"
        "[[moving_boxes]]\nwaypoints = [[2.0, 2.0], [4.0, 2.0]]\n"
        "length_m = 0.3\nwidth_m = 0.3\nspeed_m_s = 0.5\n" % (WORLDS / "lab.yaml")
    )
    loaded = load_world(tmp_path / "w.toml")
    assert loaded.start == Pose2(x=1.0, y=1.0, yaw=0.5)
    assert loaded.name == "w"
    assert len(loaded.world.circles) == 1 and len(loaded.world.moving) == 1
    x, _ = loaded.world.moving_centres(np.array([0.0, 1.0, 5.0]))
    np.testing.assert_allclose(x[:, 0], [2.0, 2.5, 3.5])  # walks back after 4 s


@pytest.mark.parametrize(
    ("body", "field", "reason"),
    [
        ("[start]\nx = 1.0\ny = 1.0\n", "map", "missing required field"),
        ('map = "lab.yaml"\n[start]\nx = "one"\ny = 1.0\n', "start.x", "Expected"),
        (
            'map = "lab.yaml"\n[start]\nx = 1.0\ny = 1.0\n[[circles]]\n'
            "x = 1.0\ny = 1.0\nradius_m = -2.0\n",
            "circles[0].radius_m",
            ">",
        ),
        (
            'map = "lab.yaml"\n[start]\nx = 1.0\ny = 1.0\ncolour = 3\n',
            "start.colour",
            "unknown field",
        ),
        ('map = "nowhere.yaml"\n[start]\nx = 1.0\ny = 1.0\n', "map", "not found"),
        ('map = "lab.yaml"\n[start\n', "toml", ""),
    ],
)
def test_a_bad_world_file_names_the_file_and_the_field(tmp_path, body, field, reason):
    for f in ("lab.yaml", "lab.pgm"):
        (tmp_path / f).write_bytes((WORLDS / f).read_bytes())
    path = tmp_path / "bad.toml"
    path.write_text(body)
    with pytest.raises(WorldFileError) as err:
        load_world(path)
    assert err.value.field == field
    assert str(path) in str(err.value) and reason in str(err.value)


def test_an_unknown_world_name_lists_the_built_in_ones():
    with pytest.raises(WorldFileError, match="office_loop"):
        load_world("moon_base")


def test_sim_config_decodes_from_toml_and_refuses_typos():
    cfg = msgspec.toml.decode(
        b"seed = 4\n[lidar]\nrotation_hz = 6.0\n[slip]\nmean = 0.05\n", type=SimConfig
    )
    assert cfg.seed == 4 and cfg.lidar.rotation_hz == 6.0 and cfg.slip.mean == 0.05
    assert cfg.motor.full_pwm_speed_rad_s == pytest.approx(320 * 2 * math.pi / 60)
    with pytest.raises(
        msgspec.ValidationError, match=r"unknown field `rotation_hzz` - at `\$\.lidar`"
    ):
        msgspec.toml.decode(b"[lidar]\nrotation_hzz = 6.0\n", type=SimConfig)
    with pytest.raises(msgspec.ValidationError, match=r"\$\.lidar\.rotation_hz"):
        msgspec.toml.decode(b"[lidar]\nrotation_hz = 20.0\n", type=SimConfig)


def test_truth_occupancy_adds_obstacles_and_follows_the_moving_box():
    from services.sim.core import Box, MovingBox
    from tests.sim.conftest import open_world

    mover = MovingBox(
        waypoints=((0.0, 0.0), (4.0, 0.0)), length_m=0.5, width_m=0.5, speed_m_s=1.0
    )
    world = open_world(
        size_m=10.0,
        boxes=[Box(x=-2.0, y=2.0, length_m=1.0, width_m=0.5)],
        moving=[mover],
    )
    at0 = world.occupancy_at(0.0)
    at2 = world.occupancy_at(2.0)

    def cell(x: float, y: float) -> tuple[int, int]:
        return int((y + 5.0) / 0.05), int((x + 5.0) / 0.05)

    assert at0[cell(-2.0, 2.0)] == 100 and at2[cell(-2.0, 2.0)] == 100
    assert at0[cell(0.0, 0.0)] == 100 and at0[cell(2.0, 0.0)] == 0
    assert at2[cell(0.0, 0.0)] == 0 and at2[cell(2.0, 0.0)] == 100
    # A 1.0 x 0.5 m box covers 20 x 10 cells; the map itself is untouched.
    assert (at0 == 100).sum() == 200 + 100
    assert (world.grid.cells == 100).sum() == 0


@pytest.mark.parametrize("name", list_worlds())
def test_moving_obstacles_never_run_over_a_robot_at_its_start(name):
    """A robot that stands still at the start is never hit (one full cycle of
    every mover, every 0.1 s), and the movers stay clear of the map's walls."""
    loaded = load_world(name)
    world = loaded.world
    fp = RobotDescription().footprint
    samples = footprint_samples(fp.length_m, fp.width_m, 0.025)
    cycle_s = max((m._cum[-1] / m.speed_m_s for m in world.moving), default=0.0)
    for t in np.arange(0.0, cycle_s, 0.1):
        contact = world.footprint_contact(
            loaded.start, fp.length_m, fp.width_m, t, samples
        )
        assert contact is None, (t, contact)
    walls = World(loaded.grid)  # the map alone: a mover as if it were a robot
    for mover in world.moving:
        box = footprint_samples(mover.length_m, mover.width_m, 0.025)
        x, y = mover.centres_at(np.arange(0.0, cycle_s, 0.1))
        for cx, cy in zip(x.tolist(), y.tolist(), strict=True):
            pose = Pose2(x=cx, y=cy, yaw=mover.yaw)
            contact = walls.footprint_contact(
                pose, mover.length_m, mover.width_m, 0.0, box
            )
            assert contact is None, (name, cx, cy)
