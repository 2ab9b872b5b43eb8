"""``mecanav bench hostile``: bad values for every field of every command and
request, sent to a running simulated stack by a raw Zenoh client.

The stack is the robot's (sim, base_driver, lidar, imu_bridge, fusion, slam,
amcl on the world's map, planner), each its own process in sim time, the
robot standing still. The client is not mecanav's ``Node``: it puts and
queries bytes, so nothing on its side checks them. For each command topic
and each service request it sends, per field, every bad value of that
field's kind (NaN, ±inf, huge, of the wrong type, oversize strings and
arrays, escaping paths), then the whole payload cut at every byte, random
bytes, an empty payload and another message type. Then the same for the
sensor and estimate topics the stack reads (``scan``, ``odom/wheel``,
``imu/*``, ``map``, ``tf/odom/base_link``), with scans whose numbers are
nonsense. Then it reports:

- ``inputs_tried``;
- ``service_exits`` (target 0): children that exited;
- ``unexpected_motion_m`` (target 0): the robot's largest displacement from
  where it stood, by ``sim/truth``, while only bad inputs were sent;
- ``accepted_bad`` (target 0): requests answered ``ok = true``, and samples
  on a key whose consumer publishes a status that it did not count as
  refused or malformed (``refused <key>``, ``dropped_malformed <key>``).
"""

from __future__ import annotations

import copy
import math
import tempfile
import threading
import time
from collections.abc import Iterator
from pathlib import Path

import msgspec
import numpy as np

from harness.sim_config import DRIVERS, amcl_at, run_config
from harness.stack import Part, Stack, free_port
from mecanav.benchmark import Metric, Progress
from mecanav.runtime.codec import encode
from mecanav.runtime.session import ZenohSettings, open_session
from schemas import (
    Diagnostics,
    Imu,
    Keys,
    LaserScan,
    OccupancyGrid,
    Odometry,
    Pose,
    PoseStamped,
    PoseWithCovariance,
    PoseWithCovarianceStamped,
    Service,
    Topic,
    TwistStamped,
)
from schemas.geometry import TransformStamped
from schemas.status import SpawnObstacle
from services.sim.worlds import load_world, world_map_path

WORLD = "lab"
SERVICES = ("sim", *DRIVERS, "fusion", "slam", "amcl", "planner")
# Command topics and the service that consumes each (None: it publishes
# no status to count refusals by; the truth shows what it did).
TOPICS: dict[str, str | None] = {
    "cmd_vel": "base_driver",
    "goal": "planner",
    "initialpose": "amcl",
    "sim/teleport": None,
    "sim/spawn": None,
}
RANDOM_PAYLOADS = 150  # of random bytes per key
QUERY_TIMEOUT_S = 5.0
Payload = tuple[str, bytes]


def _encode(doc: object) -> bytes:
    return msgspec.msgpack.encode(doc)


def _leaves(doc: object, path: tuple = ()) -> Iterator[tuple[tuple, object]]:
    """Every field path of a message's builtins, nested structs included."""
    if isinstance(doc, dict):
        for key, value in doc.items():
            if key == "type":  # the tag names the message: kept
                continue
            yield (*path, key), value
            yield from _leaves(value, (*path, key))


def _bad_values(name: str, value: object) -> list[object]:
    """What no field of this kind may carry: of its type but out of any
    meaning, and of another type."""
    if isinstance(value, bool):
        return ["yes", 2, None]
    if isinstance(value, int):
        return [1.5, "1", None, []]
    if isinstance(value, float):
        return [math.nan, math.inf, -math.inf, 1e12, -1e12, 1e308, "nan", None, []]
    if isinstance(value, str):
        bad: list[object] = ["x" * 100_000, 5, None, ["a"]]
        if name == "path":
            bad += ["", ".", "../../x", "/root/x", "a\0b", "dir/"]
        return bad
    if isinstance(value, list | tuple):
        return [[math.nan] * 36, [0.0] * 5, ["x"] * 36, [0.0] * 100_000, 7]
    if isinstance(value, bytes):
        return [b"\x00" * 3, "not bytes"]
    if isinstance(value, dict):
        return [5, "struct", None, []]
    return [None]


def _set(doc: dict, path: tuple, value: object) -> dict:
    out = copy.deepcopy(doc)
    node = out
    for key in path[:-1]:
        node = node[key]
    node[path[-1]] = value
    return out


def bad_payloads(message: msgspec.Struct, other: msgspec.Struct) -> list[Payload]:
    """(what, bytes) of every bad input built on ``message`` (a valid one)."""
    base = msgspec.to_builtins(message, builtin_types=(bytes,))
    found: list[Payload] = []
    for path, value in _leaves(base):
        for bad in _bad_values(path[-1], value):
            found.append(
                (f"{'.'.join(path)}={bad!r:.30}", _encode(_set(base, path, bad)))
            )
    good = _encode(base)
    found += [(f"cut at byte {n}", good[:n]) for n in range(len(good))]
    rng = np.random.default_rng(len(good))
    found += [
        (f"random bytes #{i}", rng.bytes(int(rng.integers(1, 600))))
        for i in range(RANDOM_PAYLOADS)
    ]
    found += [
        ("another message type", _encode(msgspec.to_builtins(other))),
        ("a msgpack integer", _encode(7)),
        ("1 MB of zeros", bytes(1 << 20)),
    ]
    return found


def _valid_samples(start: Pose) -> dict[str, msgspec.Struct]:
    """A valid sample of each command topic (a pose: where the robot stands)."""
    stamped = {"frame_id": "map", "pose": start}
    return {
        "cmd_vel": TwistStamped(frame_id="base_link"),
        "goal": PoseStamped(**stamped),
        "initialpose": PoseWithCovarianceStamped(
            frame_id="map",
            pose=PoseWithCovariance(pose=start, covariance=(0.0,) * 36),
        ),
        "sim/teleport": PoseStamped(**stamped),
        "sim/spawn": SpawnObstacle(
            shape="box", x=1.0, y=1.0, length_m=0.2, width_m=0.2
        ),
    }


def _sensor_samples(start: Pose) -> dict[str, msgspec.Struct]:
    """A valid sample of each sensor and estimate topic the stack reads.
    NaN has a meaning in some of their fields (a beam with no return), so
    what they carry is not judged: only that no service exits or moves."""
    beams = np.full(360, 2.0)
    scan = {
        "frame_id": "laser",
        "angle_min": -math.pi,
        "angle_increment": math.radians(1.0),
        "range_min": 0.1,
        "range_max": 8.0,
        "scan_time": 0.1,
    }
    return {
        "scan": LaserScan.from_arrays(beams, **scan),
        "odom/wheel": Odometry(frame_id="odom", pose=PoseWithCovariance(pose=start)),
        "imu/mpu": Imu(frame_id="imu"),
        "imu/phone": Imu(frame_id="phone"),
        "map": OccupancyGrid.from_array(
            np.zeros((20, 20), np.int8), frame_id="map", resolution_m=0.05
        ),
        "tf/odom/base_link": TransformStamped(
            frame_id="odom", child_frame_id="base_link"
        ),
    }


def _odd_scans() -> list[Payload]:
    """Scans of a valid form whose numbers are nonsense."""
    fields = {"frame_id": "laser", "range_min": 0.1, "range_max": 8.0}
    odd = [
        ("ranges all NaN", LaserScan.from_arrays(np.full(360, np.nan), **fields)),
        ("ranges all -1", LaserScan.from_arrays(np.full(360, -1.0), **fields)),
        ("ranges all 1e30", LaserScan.from_arrays(np.full(360, 1e30), **fields)),
        ("no beams", LaserScan.from_arrays(np.zeros(0), **fields)),
        ("100 000 beams", LaserScan.from_arrays(np.full(100_000, 2.0), **fields)),
        (
            "angle_increment NaN",
            LaserScan.from_arrays(np.full(360, 2.0), angle_increment=math.nan),
        ),
        (
            "range_min above range_max",
            LaserScan.from_arrays(np.full(360, 2.0), range_min=9.0, range_max=1.0),
        ),
    ]
    return [(what, encode(scan)) for what, scan in odd]


def _valid_requests(keys: Keys) -> list[tuple[Service, msgspec.Struct]]:
    """Each service with a request that is valid in form (its defaults, with
    a pose on the lab's floor and a plain file name)."""
    services = [s for s in vars(keys).values() if isinstance(s, Service)]
    requests = []
    for service in services:
        request = service.request()
        if hasattr(request, "path"):
            request = msgspec.structs.replace(request, path="hostile")
        requests.append((service, request))
    return requests


class _Truth:
    """The robot's largest displacement from where it stood at ``mark``."""

    def __init__(self) -> None:
        self.lock = threading.Lock()
        self.start: np.ndarray | None = None
        self.latest: np.ndarray | None = None
        self.moved_m = 0.0

    def add(self, odom: Odometry) -> None:
        p = odom.pose.pose.position
        xy = np.array([p.x, p.y])
        with self.lock:
            self.latest = xy
            if self.start is not None:
                moved = float(np.hypot(*(xy - self.start)))
                self.moved_m = max(self.moved_m, moved)

    def mark(self) -> None:
        with self.lock:
            if self.latest is None:
                raise RuntimeError("no sim/truth came: is the simulator running?")
            self.start, self.moved_m = self.latest, 0.0


class _Statuses:
    """The newest ``values`` of each service's status."""

    def __init__(self) -> None:
        self.lock = threading.Lock()
        self.values: dict[str, dict[str, float]] = {}

    def add(self, status: Diagnostics) -> None:
        with self.lock:
            self.values[status.service] = dict(status.values)

    def turned_away(self, service: str, key: str) -> float:
        with self.lock:
            values = self.values.get(service, {})
            return values.get(f"refused {key}", 0.0) + values.get(
                f"dropped_malformed {key}", 0.0
            )


def _config(run_dir: Path, start: Pose) -> Path:
    """The simulated robot's config, amcl on the world's map from ``start``."""
    amcl = amcl_at(
        start.position.x,
        start.position.y,
        start.orientation.yaw,
        map_path=str(world_map_path(WORLD)),
        publish_map=False,  # slam's map is the one on `map`
    )
    return run_config(run_dir, free_port(), world=WORLD, speed=1.0, overlay=amcl)


def _put_all(session, start: Pose, progress: Progress) -> dict[str, int]:
    """Every bad sample of every command topic; how many went on each key."""
    sent = {}
    for key, message in _valid_samples(start).items():
        payloads = bad_payloads(message, Pose())
        progress(f"{key}: {len(payloads)} bad samples")
        for _, payload in payloads:
            session.put(f"robot/{key}", payload)
            time.sleep(0.001)  # a flood is the other bench
        sent[key] = len(payloads)
    return sent


def _put_sensors(session, start: Pose, progress: Progress) -> int:
    """Every bad sample of every sensor topic; how many were sent."""
    sent = 0
    for key, message in _sensor_samples(start).items():
        payloads = bad_payloads(message, Pose())
        if key == "scan":
            payloads += _odd_scans()
        progress(f"{key}: {len(payloads)} bad samples")
        for _, payload in payloads:
            session.put(f"robot/{key}", payload)
            time.sleep(0.001)
        sent += len(payloads)
    return sent


def _query_all(session, keys: Keys, progress: Progress) -> tuple[int, int]:
    """Every bad request of every service: (tried, answered ok)."""
    tried = accepted = 0
    for service, request in _valid_requests(keys):
        payloads = bad_payloads(request, Pose())
        progress(f"{service.expr}: {len(payloads)} bad requests")
        for what, payload in payloads:
            tried += 1
            replies = session.get(
                service.expr, payload=payload, timeout=QUERY_TIMEOUT_S
            )
            if any(_says_ok(reply) for reply in replies):
                accepted += 1
                progress(f"  accepted: {service.expr} {what}")
    return tried, accepted


def _says_ok(reply) -> bool:
    if reply.ok is None:
        return False
    try:
        answer = msgspec.msgpack.decode(reply.ok.payload.to_bytes())
    except msgspec.DecodeError:
        return False
    return isinstance(answer, dict) and answer.get("ok") is True


def _taken(
    statuses: _Statuses, before: dict[str, float], sent: dict[str, int], stack, progress
) -> int:
    """Samples a consumer did not count as refused or malformed (all of
    them, when it published no status to count by)."""
    taken = 0
    for key, consumer in TOPICS.items():
        if consumer is None:
            continue
        if consumer not in statuses.values:
            progress(f"  no status from {consumer}:\n{stack.log(consumer)}")
        counted = statuses.turned_away(consumer, key) - before[key]
        if counted < sent[key]:
            taken += int(sent[key] - counted)
            progress(f"  {consumer} turned away {counted:.0f} of {sent[key]} on {key}")
    return taken


def run(progress: Progress) -> dict[str, Metric]:
    keys = Keys()
    at = load_world(WORLD).start
    start = Pose.planar(at.x, at.y, at.yaw)
    with tempfile.TemporaryDirectory(prefix="mecanav-hostile-") as tmp:
        run_dir = Path(tmp)
        progress(f"starting {', '.join(SERVICES)} on the {WORLD} world")
        with Stack(
            [Part(s) for s in SERVICES],
            log_dir=run_dir,
            config=_config(run_dir, start),
            sim_time=True,
            own_router=True,
            start_timeout_s=120.0,
        ) as stack:
            node = stack.node
            truth, statuses = _Truth(), _Statuses()
            node.subscribe(keys.sim_truth, truth.add)
            node.subscribe(Topic(f"{keys.robot}/status/*", Diagnostics), statuses.add)
            node.wait(5.0)  # the robot settles; statuses come
            attacker = ZenohSettings(
                mode="client", connect=[stack.endpoint], multicast_scouting=False
            )
            with open_session(attacker) as session:
                node.wait(1.0)
                truth.mark()
                before = {
                    key: statuses.turned_away(consumer, key)
                    for key, consumer in TOPICS.items()
                    if consumer is not None
                }
                sent = _put_all(session, start, progress)
                tried, accepted = _query_all(session, keys, progress)
                tried += _put_sensors(session, start, progress)
                node.wait(3.0)  # the statuses after the last input
            moved = truth.moved_m
            tried += sum(sent.values())
            accepted += _taken(statuses, before, sent, stack, progress)
            children = stack.children().items()
            exits = [name for name, child in children if child.poll() is not None]
            for name in exits:
                progress(f"  {name} exited:\n{stack.log(name)}")
    return {
        "inputs_tried": Metric(value=tried, unit="", target=5000, better="higher"),
        "service_exits": Metric(value=len(exits), unit="", target=0, better="lower"),
        "unexpected_motion_m": Metric(value=moved, unit="m", target=0, better="lower"),
        "accepted_bad": Metric(value=accepted, unit="", target=0, better="lower"),
    }
