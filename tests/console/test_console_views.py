"""Messages as the page sees them: poses with their spread, status, flat points."""

from __future__ import annotations

import math

import numpy as np
import pytest

from schemas import (
    LinkStats,
    NavStatus,
    Pose,
    PoseWithCovariance,
    PoseWithCovarianceStamped,
    WheelState,
)
from services.console.core import base_view, flat_points, nav_view, pose_view
from services.console.core.views import converged


def estimate(var_x: float, var_y: float, var_yaw: float) -> PoseWithCovarianceStamped:
    covariance = [0.0] * 36
    covariance[0], covariance[7], covariance[35] = var_x, var_y, var_yaw
    return PoseWithCovarianceStamped(
        frame_id="map",
        pose=PoseWithCovariance(
            pose=Pose.planar(1.0, 2.0, 0.5), covariance=tuple(covariance)
        ),
    )


def test_a_pose_view_takes_the_larger_xy_deviation_and_the_yaw_one():
    view = pose_view(estimate(0.01, 0.04, 0.0025), "amcl")
    assert (view.x, view.y, view.yaw) == pytest.approx((1.0, 2.0, 0.5))
    assert view.std_xy_m == pytest.approx(0.2)
    assert view.std_yaw_rad == pytest.approx(0.05)
    assert view.frame == "map" and view.source == "amcl"


def test_a_pose_without_covariance_has_unknown_spread_and_convergence():
    message = PoseWithCovarianceStamped(frame_id="map")
    view = pose_view(message, "slam")
    assert view.std_xy_m is None
    assert converged(view, 0.15, 0.17) is None


def test_convergence_needs_both_spreads_inside_their_thresholds():
    tight = pose_view(estimate(0.01, 0.01, 0.01), "amcl")  # 0.1 m, 0.1 rad
    assert converged(tight, 0.15, math.radians(10)) is True
    assert converged(tight, 0.05, math.radians(10)) is False
    assert converged(tight, 0.15, math.radians(5)) is False


def test_flat_points_keep_the_columns_asked_for_rounded():
    rows = np.array([[1.23456, 2.0, 9.0], [3.0, 4.00049, 9.0]], np.float32)
    assert flat_points(rows, 2) == [1.235, 2.0, 3.0, 4.0]


def test_nav_and_base_views_carry_what_the_status_panel_shows():
    nav = nav_view(
        NavStatus(
            state="failed", goal_id="g", goal=Pose.planar(1, 2, 0), error_code="NoPath"
        )
    )
    assert (nav.state, nav.goal_x, nav.goal_y, nav.error_code) == (
        "failed",
        1,
        2,
        "NoPath",
    )
    base = base_view(
        WheelState(link="silent", watchdog_tripped=True, stats=LinkStats(reconnects=3))
    )
    assert (base.link, base.watchdog_tripped, base.reconnects) == ("silent", True, 3)
