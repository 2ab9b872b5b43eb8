"""The soak's memory figures: medians over windows of readings, not two instants."""

from __future__ import annotations

from harness.sim.soak import RssSampler, _growth, service_rss_kb


def test_a_window_median_ignores_a_transient_peak():
    rss = RssSampler()
    rss.samples = [{"planner": kb} for kb in (100, 150, 100, 101, 190, 102)]
    assert rss.window_kb(0, 3) == {"planner": 100}
    assert rss.window_kb(3, 6) == {"planner": 102}
    assert rss.peak_kb() == {"planner": 190}
    assert _growth(rss.window_kb(0, 3), rss.window_kb(3, 6)) == {"planner": 2.0}


def test_a_service_missing_from_some_readings_is_judged_on_the_rest():
    rss = RssSampler()
    rss.samples = [{"amcl": 50, "planner": 80}, {"planner": 90}, {"amcl": 70}]
    assert rss.window_kb(0, 3) == {"amcl": 60, "planner": 85}


def test_the_sampler_reads_only_services_this_process_started():
    assert service_rss_kb() == {}
