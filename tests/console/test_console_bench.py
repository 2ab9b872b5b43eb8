"""The console benchmark runs end to end on a small scenario (no timing asserted)."""

from __future__ import annotations

import math

import pytest

from harness.console.bench import Scenario, run

pytestmark = pytest.mark.slow


def test_the_bench_measures_a_live_console_in_a_child_process():
    lines: list[str] = []
    metrics = run(
        lines.append,
        Scenario(map_side=512, windows=1, window_s=1.0, warmup_s=1.5),
    )
    cpu = metrics["cpu_percent"]
    assert cpu.unit == "% of a core" and cpu.target == 15.0 and cpu.better == "lower"
    assert math.isfinite(cpu.value) and cpu.value >= 0
    assert metrics["live_frame_hz"].value > 0, "the client saw no live frames"
    assert any("window 1/1" in line for line in lines)
