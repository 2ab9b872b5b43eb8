"""How the simulator bench turns per-world trials into the contract's figures."""

from __future__ import annotations

import math

import numpy as np
import pytest

from services.amcl.bench import combined
from services.amcl.simbench import SimFigures, SimPlan


def figures(xy_m, global_m, wrong, kidnap_m) -> SimFigures:
    return SimFigures(
        xy_m=np.array(xy_m),
        yaw_rad=np.radians(np.array(xy_m) * 10.0),
        global_m=np.array(global_m),
        global_wrong=np.array(wrong),
        kidnap_m=np.array(kidnap_m),
        wall_s=100.0,
        hiccups={"sim": 0, "base_driver": 0, "amcl": 0, "collisions": 0},
        failures=(),
    )


@pytest.fixture
def metrics():
    return combined(
        {
            "lab": figures([0.02, 0.04], [1.0, 2.0], [False, False], [1.0, 3.0]),
            "office_loop": figures(
                [0.03, 0.05, 0.07], [4.0, math.inf], [False, True], [8.0, 12.0]
            ),
        },
        SimPlan(),
    )


def test_each_world_keeps_its_own_figures_under_its_prefix(metrics):
    assert metrics["lab_tracking_error_mean_m"].value == pytest.approx(0.03)
    assert metrics["office_loop_tracking_error_mean_m"].value == pytest.approx(0.05)
    assert metrics["lab_global_success_rate"].value == 1.0
    assert metrics["office_loop_global_success_rate"].value == 0.5
    assert metrics["office_loop_global_confidently_wrong"].value == 1
    assert metrics["lab_kidnap_recovery_m"].value == 2.0


def test_contract_figures_are_the_worst_world_and_pooled_trials(metrics):
    assert metrics["tracking_error_mean_m"].value == pytest.approx(0.05)
    assert metrics["tracking_error_max_m"].value == pytest.approx(0.07)
    assert metrics["tracking_error_mean_deg"].value == pytest.approx(0.5)
    assert metrics["kidnap_recovery_m"].value == 10.0
    # 3 of 4 trials over both worlds converged within the budget.
    assert metrics["global_success_rate"].value == 0.75
    assert metrics["global_trials"].value == 4
    assert metrics["global_confidently_wrong"].value == 1
    assert metrics["global_converge_m_median"].value == 2.0
    assert metrics["sim_bench_wall_s"].value == 200.0
    assert metrics["global_success_rate"].target == 0.9
