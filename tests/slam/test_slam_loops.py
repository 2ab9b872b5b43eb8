"""Loop closures on a real log: a wrong closure put into a real map is
switched off."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from mecanav.se2 import between
from services.slam.core import Slam
from services.slam.core.graph import PoseGraph
from services.slam.datasets import find_datasets, read_carmen
from services.slam.replay import Scan, feed, sick_config

DATASETS = find_datasets(Path(__file__).resolve().parents[2])
INTEL_LOG = DATASETS / "intel" / "intel.recon.clf.gz"


@pytest.mark.skipif(not INTEL_LOG.exists(), reason=f"no Intel log at {INTEL_LOG}")
def test_a_wrong_closure_put_into_a_real_map_is_switched_off():
    """The graph of the Intel lab's first 1500 scans, and a closure claiming
    that a keyframe sits 1.2 m and 10° from where its loop says: the back
    end switches it off and the map stays where it was, to 2 cm."""
    log = read_carmen(INTEL_LOG)
    slam = Slam(sick_config())
    scans = (
        Scan(int(log.stamps_ns[i]), log.ranges_m[i], log.angles_rad)
        for i in range(1500)
    )
    feed(slam, scans, log.odometry())
    slam.optimize()
    cfg = slam.cfg.optimizer
    graph = PoseGraph.restore(cfg, slam.state().graph)
    honest = graph.optimize()
    assert graph.loop_count > 10
    a, j = 10, graph.size - 20
    truth = between(honest[a], honest[j])
    graph.add_loop(a, j, truth + np.array([1.0, -0.6, np.radians(10.0)]))
    after = graph.optimize()
    assert graph.state().loop_active[-1] == np.False_
    assert np.hypot(*(after[:, :2] - honest[:, :2]).T).max() < 0.02
