"""``mecanav bench budget``: what the demo's stack costs, per service, at 1x.

The demo in the lab (explore 150 simulated seconds with SLAM, save the map,
AMCL from no pose, four goals) with every service's CPU and peak memory read
from ``/proc`` (``harness.demo.cpu``). Beside the budget it reports the
demo's own figures, so a lean stack is seen to still do the job, and the
machine's load average, so a busy machine's figures are seen as such.
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

from mecanav.benchmark import Metric, Progress

from .run import DemoOptions, run_demo

EXPLORE_BUDGET_S = 150.0
QUALITY = (
    "map_agreement",
    "localization_converged",
    "localization_error_m",
    "goals_reached",
    "goals_total",
    "final_error_median_m",
    "collisions",
    "wall_s",
)


def run(progress: Progress, speed: float = 1.0) -> dict[str, Metric]:
    load_before = os.getloadavg()[0]
    with tempfile.TemporaryDirectory(prefix="mecanav-budget-") as tmp:
        demo = run_demo(
            DemoOptions(
                world="lab",
                speed=speed,
                out=Path(tmp),
                headless=True,
                explore_budget_s=EXPLORE_BUDGET_S,
            ),
            progress,
        )
    metrics = {k: v for k, v in demo.items() if k.startswith(("cpu_", "rss_"))}
    metrics.update((k, demo[k]) for k in QUALITY)
    metrics["load_average_1m_before"] = Metric(value=load_before, unit="")
    metrics["load_average_1m_after"] = Metric(value=os.getloadavg()[0], unit="")
    metrics["speed"] = Metric(value=speed, unit="x")
    return metrics
