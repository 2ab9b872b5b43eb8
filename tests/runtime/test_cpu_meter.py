"""The demo's CPU meter against a child whose CPU time is known."""

import subprocess
import sys

import pytest

from harness.demo.cpu import CpuMeter, Usage, cpu_metrics

# Burn 0.6 s of this process's own CPU time, then idle for a second.
BURN = """
import time
t0 = time.process_time()
while time.process_time() - t0 < 0.6:
    pass
time.sleep(1.0)
"""


def test_meter_reads_a_childs_cpu_time_and_life():
    child = subprocess.Popen([sys.executable, "-c", BURN])
    with CpuMeter(lambda: {"burner-1": child.pid}, period_s=0.05) as meter:
        try:
            child.wait(timeout=30)
        finally:
            child.kill()
    usage = meter.usage()
    assert set(usage) == {"burner"}  # passes add up under the service's name
    u = usage["burner"]
    assert 0.55 <= u.cpu_s <= 0.9  # the interpreter's start-up adds a little
    assert u.alive_s >= 1.5
    assert 5.0 < u.peak_rss_mib < 500.0


def test_meter_skips_a_process_gone_before_its_read():
    child = subprocess.Popen([sys.executable, "-c", "pass"])
    child.wait(timeout=30)
    meter = CpuMeter(lambda: {"gone": child.pid})
    meter.sample()  # reaped: no /proc entry, no error
    assert meter.usage() == {}


def test_sides_and_stack_totals():
    def busy(percent: float) -> Usage:
        return Usage(cpu_s=percent / 100.0 * 10.0, alive_s=10.0, peak_rss_mib=50.0)

    usage = {
        name: busy(p)
        for name, p in {
            "fusion": 4.0,
            "lidar": 1.0,
            "slam": 8.0,
            "planner": 6.0,
            "sim": 12.0,
            "router": 2.0,
            "demo": 30.0,
        }.items()
    }
    m = cpu_metrics(usage)
    assert m["cpu_percent_pi"].value == pytest.approx(5.0)
    assert m["cpu_percent_laptop"].value == pytest.approx(14.0)
    assert m["cpu_percent_sim"].value == pytest.approx(12.0)
    # A router process counts; the demo's own process (harness) does not.
    assert m["cpu_percent_stack"].value == pytest.approx(33.0)
    assert m["cpu_percent_planner"].target == 10.0
    assert m["rss_mib_slam"].value == 50.0


def test_usage_of_an_unseen_service_is_zero_not_a_division_error():
    assert Usage().cpu_percent == 0.0
