"""``mecanav bench``'s names are exactly the benchmarks the harness has."""

from __future__ import annotations

import importlib.util

from mecanav.cli import BENCH_MODULES, BENCHES
from tests.conftest import REPO


def test_every_bench_name_has_a_module_and_every_bench_module_a_name():
    modules = {
        name: BENCH_MODULES.get(name, f"harness.{name}.bench") for name in BENCHES
    }
    missing = [m for m in modules.values() if importlib.util.find_spec(m) is None]
    assert missing == []
    on_disk = {p.parent.name for p in (REPO / "harness").glob("*/bench.py")}
    assert on_disk <= set(BENCHES)
    assert "explore" not in BENCHES and "imu_bridge" not in BENCHES
