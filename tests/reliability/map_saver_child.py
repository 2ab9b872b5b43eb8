"""A process that forks savers on request: each saves two maps in turn,
forever, until it is killed.

``python -m tests.reliability.map_saver_child STEM`` imports once, then for
each line on stdin forks a saver that alternates ``reliability_maps()`` A and
B at ``STEM`` with ``mecanav.mapfile.save_map``, and prints the saver's pid.
Forking from one warm process makes 50 kills cost milliseconds each, not an
interpreter start.
"""

from __future__ import annotations

import os
import signal
import sys

import numpy as np

from mecanav.mapfile import GridMap, MapOrigin, save_map


def reliability_maps() -> tuple[GridMap, GridMap]:
    """Two maps that differ in every field a torn save could mix up."""
    rng = np.random.default_rng(0)
    a = GridMap(
        cells=rng.choice(np.array([-1, 0, 100], dtype=np.int8), size=(400, 600)),
        resolution_m=0.05,
        origin=MapOrigin(x=-10.0, y=-5.0),
    )
    b = GridMap(
        cells=rng.choice(np.array([-1, 0, 100], dtype=np.int8), size=(700, 300)),
        resolution_m=0.025,
        origin=MapOrigin(x=1.5, y=2.5, yaw=0.25),
    )
    return a, b


def _save_forever(maps: tuple[GridMap, GridMap], stem: str) -> None:
    i = 0
    while True:
        save_map(maps[i % 2], stem)
        i += 1


def main(stem: str) -> None:
    maps = reliability_maps()
    signal.signal(signal.SIGCHLD, signal.SIG_IGN)  # killed savers reap themselves
    for _ in sys.stdin:
        pid = os.fork()
        if pid == 0:
            _save_forever(maps, stem)
        print(pid, flush=True)


if __name__ == "__main__":
    main(sys.argv[1])
