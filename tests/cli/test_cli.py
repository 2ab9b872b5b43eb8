"""The ``mecanav`` command as a user types it, in real child processes."""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import time

import pytest

from tests.conftest import REPO, free_port

pytestmark = pytest.mark.slow


def mecanav(*args: str, timeout_s: float = 30.0) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "mecanav", *args],
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=timeout_s,
    )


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
    assert {"LaserScan", "OccupancyGrid", "Odometry", "NavStatus"} <= set(schema)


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
        time.sleep(1.5)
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
    out = mecanav(
        "run", "console", "--no-multicast", "--listen", f"tcp/127.0.0.1:{free_port()}"
    )
    if out.returncode == 0:
        pytest.skip("the console is part of this build")
    assert out.returncode == 2
    assert "not part of this build" in out.stderr
