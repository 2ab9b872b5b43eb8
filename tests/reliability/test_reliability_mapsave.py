"""A map save killed at any moment leaves the previous map or the new one.

Child processes save two different maps in turn (``map_saver_child`` forks
them); the test SIGKILLs one at a random moment, 50 times, and after each
kill loads what is on disk: it must be map A or map B exactly (cells,
resolution, origin), never a torn file or a YAML paired with the other
map's image.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from mecanav.mapfile import GridMap, load_map, save_map
from tests.conftest import REPO, wait_until
from tests.reliability.map_saver_child import reliability_maps

pytestmark = [pytest.mark.slow, pytest.mark.timeout(120)]


def _same(a: GridMap, b: GridMap) -> bool:
    return (
        a.cells.shape == b.cells.shape
        and bool(np.array_equal(a.cells, b.cells))
        and abs(a.resolution_m - b.resolution_m) < 1e-9
        and (a.origin.x, a.origin.y) == pytest.approx((b.origin.x, b.origin.y))
        and a.origin.yaw == pytest.approx(b.origin.yaw)
    )


def _seconds_per_save(stem) -> float:
    a, _ = reliability_maps()
    start = time.perf_counter()
    for _ in range(5):
        save_map(a, stem)
    return (time.perf_counter() - start) / 5


def test_a_save_killed_at_random_moments_never_leaves_a_broken_map(tmp_path):
    stem = tmp_path / "lab"
    maps = reliability_maps()
    save_s = _seconds_per_save(stem)
    rng = np.random.default_rng(0)
    found = {0: 0, 1: 0}
    forker = subprocess.Popen(
        [sys.executable, "-m", "tests.reliability.map_saver_child", str(stem)],
        cwd=REPO,
        env={**os.environ, "PYTHONPATH": str(REPO)},
        stdin=subprocess.PIPE,
        stdout=subprocess.PIPE,
        text=True,
    )
    try:
        for iteration in range(50):
            forker.stdin.write("go\n")
            forker.stdin.flush()
            saver = int(forker.stdout.readline())
            # Kill within the first few saves: anywhere inside one of them
            # (a deliberate, random delay).
            time.sleep(float(rng.uniform(0.0, 4 * save_s)))
            os.kill(saver, signal.SIGKILL)
            _wait_gone(saver)
            on_disk = load_map(stem.with_name("lab.yaml"))
            which = [i for i, m in enumerate(maps) if _same(on_disk, m)]
            assert which, f"iteration {iteration}: the map on disk is neither A nor B"
            found[which[0]] += 1
            images = sorted(p.name for p in tmp_path.glob("*.pgm"))
            assert len(images) <= 2, images
    finally:
        forker.kill()
        forker.wait(timeout=10)
    # The kills landed at different moments: both maps were seen on disk.
    assert found[0] > 0 and found[1] > 0, found


def _wait_gone(pid: int, timeout_s: float = 10.0) -> None:
    """Until the killed saver has left (its writes can no longer land)."""
    wait_until(
        f"the killed saver {pid} to go",
        lambda: not os.path.exists(f"/proc/{pid}"),
        timeout_s,
        poll_s=0.001,
    )


def test_a_second_save_uses_the_other_image_name_and_removes_the_first(tmp_path):
    """The YAML commits the save: the new image never overwrites the one the
    current YAML names, and the old one goes once the new YAML is in place."""
    a, b = reliability_maps()
    yaml_a, image_a = save_map(a, tmp_path / "m")
    yaml_b, image_b = save_map(b, tmp_path / "m")
    assert yaml_a == yaml_b and image_a.name == "m.pgm" and image_b.name == "m.1.pgm"
    assert not image_a.exists()
    assert _same(load_map(yaml_b), b)
    _, image_c = save_map(a, tmp_path / "m")
    assert image_c.name == "m.pgm" and not image_b.exists()
    assert not list(tmp_path.glob(".*.tmp"))
