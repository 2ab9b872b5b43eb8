"""The ``mecanav`` command as a user types it, in real child processes."""

from __future__ import annotations

import gzip
import itertools
import json
import signal
import subprocess
import sys
from importlib.util import find_spec

import numpy as np
import pytest

from mecanav.config import SERVICES
from mecanav.mapfile import load_map
from mecanav.runtime import ZenohSettings
from mecanav.runtime.session import open_session
from tests.cli.commands import mecanav
from tests.conftest import REPO, SHARED, free_port, wait_matched

pytestmark = pytest.mark.slow


def test_config_print_shows_the_seed_defaults():
    out = mecanav("config", "--print")
    assert out.returncode == 0, out.stderr
    assert "counts_per_rev = 48960" in out.stdout
    assert 'name = "robot"' in out.stdout


def test_a_bad_config_file_stops_with_file_field_and_reason(tmp_path):
    path = tmp_path / "robot.toml"
    path.write_text("[robot]\nhalf_track_m = -1\n")
    out = mecanav("config", "--print", "--config", str(path))
    assert out.returncode == 2
    assert str(path) in out.stderr
    assert "$.robot.half_track_m" in out.stderr


def test_json_schema_lists_every_message():
    out = mecanav("schemas", "--json-schema")
    schema = json.loads(out.stdout)
    assert {"LaserScan", "OccupancyGrid", "Odometry", "NavStatus"} <= set(
        schema["$defs"]
    )


def test_pub_reaches_echo_in_another_process():
    port = free_port()
    router = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "mecanav",
            "router",
            "--no-multicast",
            "--listen",
            f"tcp/127.0.0.1:{port}",
        ],
        cwd=REPO,
        stderr=subprocess.PIPE,
        text=True,
    )
    flags = ["--mode", "client", "--connect", f"tcp/127.0.0.1:{port}"]
    try:
        echo = subprocess.Popen(
            [
                sys.executable,
                "-m",
                "mecanav",
                "echo",
                "cmd_vel",
                "-n",
                "1",
                "--timeout",
                "20",
                *flags,
            ],
            cwd=REPO,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )

        def listening() -> None:
            assert echo.poll() is None, echo.stderr.read()

        probe = ZenohSettings(
            mode="client",
            connect=[f"tcp/127.0.0.1:{port}"],
            multicast_scouting=False,
            connect_timeout_s=30.0,
        )
        with open_session(probe) as session:
            wait_matched(
                session,
                "robot/cmd_vel",
                "mecanav echo to subscribe to cmd_vel",
                check=listening,
            )
        published = mecanav(
            "pub", "cmd_vel", '{"twist": {"linear": {"y": 0.3}}}', "-n", "5", *flags
        )
        assert published.returncode == 0, published.stderr
        out, err = echo.communicate(timeout=25)
        assert echo.returncode == 0, err
        message = json.loads(out.splitlines()[0])
        assert message["type"] == "TwistStamped"
        assert message["twist"]["linear"]["y"] == 0.3
        assert message["stamp_ns"] > 0
    finally:
        router.send_signal(signal.SIGTERM)
        assert router.wait(timeout=10) == 0, "router did not stop cleanly on SIGTERM"


def test_pub_with_json_that_does_not_fit_the_topic_says_so():
    out = mecanav(
        "pub",
        "cmd_vel",
        '{"twist": 3}',
        "--no-multicast",
        "--listen",
        f"tcp/127.0.0.1:{free_port()}",
    )
    assert out.returncode == 2
    assert "TwistStamped" in out.stderr and "$.twist" in out.stderr


def test_run_of_a_service_missing_from_the_build_says_so_plainly(tmp_path):
    missing = [s for s in SERVICES if find_spec(f"services.{s}.node") is None]
    if not missing:
        pytest.skip("every service is part of this build")
    out = mecanav(
        "run", missing[0], "--no-multicast", "--listen", f"tcp/127.0.0.1:{free_port()}"
    )
    assert out.returncode == 2
    assert "not part of this build" in out.stderr


def test_slam_replay_maps_a_carmen_log_into_map_server_files(tmp_path):
    log = tmp_path / "short.clf"
    intel = SHARED / "datasets" / "intel" / "intel.recon.clf.gz"
    if not intel.exists():
        pytest.skip(f"{intel} is not there (the shared datasets sit beside the repo)")
    with gzip.open(intel, "rt") as lines:
        log.write_text("".join(itertools.islice(lines, 1500)))
    out = mecanav("slam", "replay", str(log), "--out", str(tmp_path / "out"))
    assert out.returncode == 0, out.stderr
    assert "scans mapped" in out.stderr
    grid = load_map(tmp_path / "out" / "map.yaml")
    assert (grid.cells == 100).sum() > 200 and (grid.cells == 0).sum() > 2000
    assert (tmp_path / "out" / "trajectory.tum").read_text().count("\n") > 100


def test_goal_needs_three_numbers_or_a_waypoints_file(tmp_path):
    done = mecanav("goal", "1", "2")
    assert done.returncode == 2 and "expected X Y YAW" in done.stderr
    broken = tmp_path / "route.toml"
    broken.write_text("[[waypoints]]\nx = 1.0\n")
    done = mecanav("goal", "--waypoints", str(broken))
    assert done.returncode == 2
    assert "route.toml" in done.stderr and "`y`" in done.stderr


@pytest.mark.parametrize(
    ("args", "says"),
    [
        (("bench", "lidar", "--speed", "3"), "`bench lidar` has no --speed flag"),
        (("bench", "missions", "--speed", "nan"), "--speed must be a number above 0"),
        (("bench", "budget", "--speed", "0"), "--speed must be a number above 0"),
        (("bench", "amcl", "--sim-hours", "1"), "`bench amcl` has no --sim-hours"),
        (("bench", "amcl", "--datasets", "."), "`bench amcl` has no --datasets"),
        (("bench", "slam", "--maps", "."), "`bench slam` has no --maps"),
        (("bench", "amcl", "--maps", "no/maps"), "--maps: expected a folder"),
        (
            ("bench", "slam", "--datasets", "no/such/folder"),
            "--datasets: expected a folder, got no/such/folder",
        ),
    ],
)
def test_a_bench_flag_it_does_not_take_is_refused_before_it_starts(args, says):
    out = mecanav(*args)
    assert out.returncode == 2
    assert says in out.stderr


@pytest.mark.parametrize("name", ["log.bag", "log.clf", "log.clf.gz", "log.mcap"])
def test_slam_replay_of_a_file_of_random_bytes_says_so_in_one_line(tmp_path, name):
    log_file = tmp_path / name
    log_file.write_bytes(np.random.default_rng(3).bytes(5000))
    done = mecanav("slam", "replay", str(log_file), "--out", str(tmp_path / "out"))
    assert done.returncode == 2
    assert "Traceback" not in done.stderr
    lines = [line for line in done.stderr.splitlines() if "ERROR" in line]
    assert len(lines) == 1 and str(log_file) in lines[0], done.stderr


def test_eval_of_files_that_are_no_text_says_so_in_one_line(tmp_path):
    junk = tmp_path / "junk.relations"
    junk.write_bytes(bytes(range(256)) * 4)
    done = mecanav("eval", "relations", str(junk), str(junk))
    assert done.returncode == 2 and "Traceback" not in done.stderr
    assert f"{junk}: expected a text file" in done.stderr
