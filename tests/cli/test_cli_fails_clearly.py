"""The ``mecanav`` command failing as a new user meets it: one clear line, the
right exit code, in seconds. Real child processes, loopback only."""

from __future__ import annotations

import json
import subprocess
import time

import jsonschema
import msgspec
import numpy as np
import pytest

from mecanav import __version__
from mecanav.benchmark import version
from schemas import (
    MESSAGE_TYPES,
    LaserScan,
    Odometry,
    Pose,
    PoseWithCovariance,
    Twist,
    TwistStamped,
    Vector3,
)
from tests.cli.commands import mecanav
from tests.conftest import free_port

pytestmark = pytest.mark.slow


def alone() -> list[str]:
    """Flags of a peer that meets no one: its own loopback port, no scouting."""
    return ["--no-multicast", "--listen", f"tcp/127.0.0.1:{free_port()}"]


def errors(out: subprocess.CompletedProcess) -> list[str]:
    assert "Traceback" not in out.stderr, out.stderr
    return [line for line in out.stderr.splitlines() if " ERROR " in line]


def test_pub_refuses_a_misspelt_field_and_names_it():
    out = mecanav("pub", "cmd_vel", '{"twist": {"linaer": {"x": 0.2}}}', *alone())
    assert out.returncode == 2
    (line,) = errors(out)
    assert "unknown field `linaer`" in line and "`linear`" in line
    assert "$.twist" in line


def test_call_refuses_a_misspelt_field_and_names_it():
    out = mecanav("call", "slam/save_map", '{"paht": "map"}', *alone())
    assert out.returncode == 2
    (line,) = errors(out)
    assert "unknown field `paht`" in line and "`path`" in line


@pytest.mark.parametrize(
    ("args", "says"),
    [
        (("echo", "scna"), "no topic 'scna' for robot 'robot'; did you mean scan?"),
        (("pub", "cmd_vle", "{}"), "did you mean cmd_vel?"),
        (("pub", "foo/bar", "{}"), "no topic 'foo/bar' for robot 'robot'; known: "),
        (("call", "nav/navgate"), "did you mean nav/navigate?"),
    ],
)
def test_an_unknown_key_is_one_line_with_its_near_matches(args, says):
    out = mecanav(*args, *alone())
    assert out.returncode == 2
    (line,) = errors(out)
    assert says in line


def test_echo_that_receives_nothing_before_its_timeout_exits_1():
    out = mecanav("echo", "cmd_vel", "--timeout", "1", *alone())
    assert out.returncode == 1
    (line,) = errors(out)
    assert "nothing on robot/cmd_vel in 1 s" in line


def test_echo_says_when_no_router_or_peer_answers():
    out = mecanav("echo", "scan", "-n", "1", "--timeout", "5", *alone())
    assert out.returncode == 1
    assert "no Zenoh router or peer answers" in out.stderr
    assert "got 0 of 1 messages on robot/scan in 5 s" in out.stderr


def test_goal_without_a_planner_names_the_failure_once():
    out = mecanav("goal", "1", "2", "0", *alone())
    assert out.returncode == 3
    (line,) = errors(out)
    assert line.count("Unavailable") == 1, line


def test_ls_check_without_a_router_says_so_in_seconds():
    dead = f"tcp/127.0.0.1:{free_port()}"  # nothing listens there
    started = time.monotonic()
    out = mecanav("ls", "--check", "planner", "--mode", "client", "--connect", dead)
    took_s = time.monotonic() - started
    assert out.returncode == 3
    (line,) = errors(out)
    assert f"no Zenoh router answers at {dead}" in line
    assert "TLS" not in line and ".rs" not in line
    assert took_s < 8.0  # 2 s of connecting, the rest Python starting


def test_version_prints_the_package_version_and_git_describe():
    out = mecanav("--version")
    assert out.returncode == 0, out.stderr
    assert out.stdout.startswith(f"mecanav {__version__}")
    described = version()
    if described != __version__:
        assert f"({described})" in out.stdout


def test_config_prints_without_a_flag():
    out = mecanav("config")
    assert out.returncode == 0, out.stderr
    assert "counts_per_rev = 48960" in out.stdout


def test_schemas_prints_one_schema_that_resolves_and_fits_real_messages():
    out = mecanav("schemas")
    assert out.returncode == 0, out.stderr
    document = json.loads(out.stdout)
    jsonschema.Draft202012Validator.check_schema(document)
    refs = set(_refs(document))
    assert refs, "no $ref at all"
    assert refs <= {f"#/$defs/{name}" for name in document["$defs"]}
    validator = jsonschema.Draft202012Validator(document)
    messages = [t() for t in MESSAGE_TYPES] + [
        LaserScan.from_arrays(np.array([1.0, 2.5]), stamp_ns=5, frame_id="laser"),
        Odometry(
            stamp_ns=7,
            frame_id="odom",
            pose=PoseWithCovariance(pose=Pose.planar(1.0, 2.0, 0.5)),
        ),
        TwistStamped(stamp_ns=1, twist=Twist(linear=Vector3(x=0.2))),
    ]
    for message in messages:
        validator.validate(json.loads(msgspec.json.encode(message)))
    with pytest.raises(jsonschema.ValidationError):
        validator.validate({"type": "LaserScan", "ranges": 5})
    with pytest.raises(jsonschema.ValidationError):
        validator.validate({"type": "NoSuchMessage"})


def _refs(node):
    if isinstance(node, dict):
        for key, value in node.items():
            if key == "$ref":
                yield value
            else:
                yield from _refs(value)
    elif isinstance(node, list):
        for item in node:
            yield from _refs(item)


def test_network_commands_keep_their_join_to_themselves_unless_verbose():
    quiet = mecanav("ls", *alone())
    assert quiet.returncode == 0, quiet.stderr
    assert "joined as" not in quiet.stderr
    verbose = mecanav("ls", "-v", *alone())
    assert "cli joined as robot/alive/cli" in verbose.stderr


def test_up_help_shows_the_services_and_no_empty_choice():
    out = mecanav("up", "--help")
    assert out.returncode == 0
    assert "[]" not in out.stdout
    assert "base_driver" in out.stdout and "SERVICE" in out.stdout
    refused = mecanav("up", "nope")
    assert refused.returncode == 2
    assert "invalid service 'nope'" in refused.stderr and "planner" in refused.stderr


def test_an_enum_value_in_the_config_is_refused_with_the_allowed_ones(tmp_path):
    path = tmp_path / "robot.toml"
    path.write_text('[lidar]\nmodel = "fast"\n')
    out = mecanav("config", "--config", str(path))
    assert out.returncode == 2
    (line,) = errors(out)
    assert "$.lidar.model" in line
    assert "(allowed: 'delta2a', 'ld06', 'rplidar')" in line


def test_an_enum_value_in_a_message_is_refused_with_the_allowed_ones():
    out = mecanav("pub", "status/cli", '{"level": "fine"}', *alone())
    assert out.returncode == 2
    (line,) = errors(out)
    assert "(allowed: 'error', 'ok', 'stale', 'warn')" in line


def test_a_request_of_the_wrong_type_is_refused_with_the_one_it_takes():
    out = mecanav("call", "slam/save_map", '{"type": "SaveMap"}', *alone())
    assert out.returncode == 2
    (line,) = errors(out)
    assert "$.type" in line and "(allowed: 'SaveMapRequest')" in line


def test_a_slam_minimum_range_above_its_maximum_is_refused_with_the_section(
    tmp_path,
):
    path = tmp_path / "robot.toml"
    path.write_text("[slam]\nlaser_min_dist = 8.0\n")
    out = mecanav("config", "--config", str(path))
    assert out.returncode == 2
    (line,) = errors(out)
    assert str(path) in line and "$.slam" in line
    assert "laser_min_dist (8) must be below laser_max_dist (7.5)" in line
