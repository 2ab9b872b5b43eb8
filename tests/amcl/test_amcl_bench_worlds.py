"""How the simulator bench turns per-world trials into the contract's figures."""

from __future__ import annotations

import math

import numpy as np
import pytest

from harness.amcl.bench import combined
from harness.amcl.simbench import SimFigures, SimPlan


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


# Each world's own figures, under its prefix.
PER_WORLD = {
    "lab_tracking_error_mean_m": 0.03,
    "office_loop_tracking_error_mean_m": 0.05,
    "lab_global_success_rate": 1.0,
    "office_loop_global_success_rate": 0.5,
    "office_loop_global_confidently_wrong": 1,
    "lab_kidnap_recovery_m": 2.0,
}
# The worst world's tracking and kidnap; global trials pooled (3 of 4
# converged within the budget over both worlds).
CONTRACT = {
    "tracking_error_mean_m": 0.05,
    "tracking_error_max_m": 0.07,
    "tracking_error_mean_deg": 0.5,
    "kidnap_recovery_m": 10.0,
    "global_success_rate": 0.75,
    "global_trials": 4,
    "global_confidently_wrong": 1,
    "global_converge_m_median": 2.0,
    "sim_bench_wall_s": 200.0,
}


@pytest.mark.parametrize("name", PER_WORLD)
def test_each_world_keeps_its_own_figures_under_its_prefix(metrics, name):
    assert metrics[name].value == pytest.approx(PER_WORLD[name])


@pytest.mark.parametrize("name", CONTRACT)
def test_contract_figures_are_the_worst_world_and_pooled_trials(metrics, name):
    assert metrics[name].value == pytest.approx(CONTRACT[name])


def test_contract_figures_keep_the_issues_targets(metrics):
    assert metrics["global_success_rate"].target == 0.9
    assert metrics["kidnap_recovery_m"].target == 15.0
