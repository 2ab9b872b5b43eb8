"""A second process for the transport tests: ``python peer.py ROLE PORT``.

It listens on tcp/127.0.0.1:PORT, prints ``ready`` once set up, and plays one
role until killed or done:

- ``scans N``: publish N LaserScans at 100 Hz, ranges all equal to i.
- ``latched``: publish one map on the latched key, then wait.
- ``server DELAY_S``: answer save_map after DELAY_S seconds.
- ``alive``: hold a liveliness token.
- ``garbage N``: publish raw garbage, then N good scans, alternating.
"""

from __future__ import annotations

import sys
import time

import numpy as np
import zenoh

from mecanav.runtime import Call, Node, ZenohSettings, stop_on_signals
from schemas import LaserScan, OccupancyGrid, SaveMapResponse


def scan(i: int) -> LaserScan:
    return LaserScan.from_arrays(np.full(360, float(i), np.float32), stamp_ns=i)


def main(role: str, port: int, arg: str | None) -> None:
    settings = ZenohSettings(listen=[f"tcp/127.0.0.1:{port}"], multicast_scouting=False)
    with Node(f"peer_{role}", settings) as node:
        stop_on_signals(node.stop)
        match role:
            case "scans" | "garbage":
                publisher = node.publisher(node.keys.scan)
                raw = node.session.declare_publisher(node.keys.scan.expr)
                print("ready", flush=True)
                # Until the subscriber (that connects after "ready") is matched.
                deadline = time.monotonic() + 30.0
                while not raw.matching_status.matching:
                    if time.monotonic() > deadline:
                        sys.exit("no subscriber on scan within 30 s")
                    node.wait(0.01)  # the poll interval
                for i in range(int(arg)):
                    if role == "garbage":
                        raw.put(b"\xc1 not msgpack")
                        raw.put(zenoh.ZBytes(b"\x81\xa4type\xa3Imu"))
                    publisher.put(scan(i))
                    time.sleep(0.01)  # paced: 100 Hz
                node.wait(5.0)
            case "latched":
                grid = OccupancyGrid.from_array(
                    np.eye(4, dtype=np.int8) * 100, frame_id="map"
                )
                node.publish(node.keys.map, grid)
                print("ready", flush=True)
                node.wait(30.0)
            case "server":
                delay_s = float(arg)
                print("ready", flush=True)
                for event in node.inputs(node.keys.save_map):
                    match event:
                        case Call(request=request):
                            time.sleep(delay_s)  # deliberate: a slow service
                            event.reply(
                                SaveMapResponse(yaml_path=request.path + ".yaml")
                            )
            case "alive":
                print("ready", flush=True)
                node.wait(60.0)


if __name__ == "__main__":
    main(sys.argv[1], int(sys.argv[2]), sys.argv[3] if len(sys.argv) > 3 else None)
