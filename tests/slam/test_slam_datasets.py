"""CARMEN reader, relations reader and the relations metric (Kümmerle et al. 2009)."""

from __future__ import annotations

import gzip
import math

import numpy as np
import pytest

from mecanav.se2 import compose
from services.slam.datasets import (
    DatasetError,
    Relations,
    read_carmen,
    read_odometry,
    read_relations,
    relations_error,
    stamp_ns,
)

LOG = """\
# CARMEN log written by hand for the test
PARAM robot_width 0.5 nohost 0
ODOM 0.000000 0.000000 -0.002458 0.000000 0.000000 0.000000 976052857.337284 nohost 0.0
FLASER 4 1.00 2.50 80.00 81.91 0.1 0.2 0.3 0.0 0.0 -0.002458 976052857.337530 nohost 0.0
ODOM 0.100000 0.050000 0.010000 0.1 0.0 0.0 976052857.400000 nohost 0.0
FLASER 4 1.10 2.40 3.00 79.99 0.0 0.0 0.0 0.1 0.05 0.01 976052857.537530 nohost 0.0
"""


def test_stamp_parsing_is_exact_to_the_nanosecond():
    assert stamp_ns("976052857.337530") == 976_052_857_337_530_000
    assert stamp_ns("1134864645.90321") == 1_134_864_645_903_210_000
    assert stamp_ns("12") == 12_000_000_000


@pytest.mark.parametrize("gz", [False, True])
def test_reader_parses_flaser_ranges_odometry_and_stamps(tmp_path, gz):
    path = tmp_path / ("log.clf.gz" if gz else "log.clf")
    if gz:
        with gzip.open(path, "wt") as f:
            f.write(LOG)
    else:
        path.write_text(LOG)
    log = read_carmen(path)
    assert log.stamps_ns.tolist() == [976052857337530000, 976052857537530000]
    # 80 m and above mean "no return"; 79.99 is a real reading.
    assert log.ranges_m[0, :2].tolist() == [1.0, 2.5]
    assert np.isinf(log.ranges_m[0, 2:]).all()
    assert log.ranges_m[1, 3] == pytest.approx(79.99)
    # Four beams over 180 degrees from -90: 45 degree steps (even count, ROS-style fan).
    np.testing.assert_allclose(np.degrees(log.angles_rad), [-90, -45, 0, 45])
    np.testing.assert_allclose(log.odom_xyyaw[1], [0.1, 0.05, 0.01])
    assert log.duration_s == pytest.approx(0.2)
    stamps, odom = read_odometry(path)
    assert stamps.tolist() == [976052857337284000, 976052857400000000]
    np.testing.assert_allclose(odom[1], [0.1, 0.05, 0.01])


def test_reader_uses_half_degree_steps_for_361_beams(tmp_path):
    ranges = " ".join(["1.0"] * 361)
    path = tmp_path / "csail.clf"
    path.write_text(f"FLASER 361 {ranges} 0 0 0 0 0 0 1.5 host 1.5\n")
    angles = read_carmen(path).angles_rad
    assert angles[0] == pytest.approx(-math.pi / 2)
    assert angles[-1] == pytest.approx(math.pi / 2)
    assert angles[1] - angles[0] == pytest.approx(math.radians(0.5))


def test_reader_names_file_and_line_of_a_broken_record(tmp_path):
    path = tmp_path / "bad.clf"
    path.write_text("FLASER 3 1.0 2.0 x 0 0 0 0 0 0 1.0 host 1.0\n")
    with pytest.raises(DatasetError, match="bad.clf:1"):
        read_carmen(path)


def test_relations_reader_skips_comments_and_keeps_x_y_yaw(tmp_path):
    path = tmp_path / "r.relations"
    path.write_text(
        "# t1 t2 x y z roll pitch yaw\n"
        "976052896.784509 976052905.167303 -0.153130 -0.051420 0 0 0 -2.405850\n"
    )
    rel = read_relations(path)
    assert rel.t1_ns.tolist() == [976052896784509000]
    np.testing.assert_allclose(rel.rel_xyyaw, [[-0.15313, -0.05142, -2.40585]])


def _trajectory(n: int, rng: np.random.Generator):
    stamps = np.arange(n, dtype=np.int64) * 100_000_000 + 10**18
    xyyaw = np.column_stack(
        [rng.uniform(-5, 5, n), rng.uniform(-5, 5, n), rng.uniform(-3, 3, n)]
    )
    return stamps, xyyaw


def _relations_of(stamps, xyyaw, pairs) -> Relations:
    from mecanav.se2 import between

    i, j = np.array(pairs).T
    return Relations(
        t1_ns=stamps[i], t2_ns=stamps[j], rel_xyyaw=between(xyyaw[i], xyyaw[j])
    )


def test_metric_is_zero_for_the_poses_the_relations_came_from():
    rng = np.random.default_rng(0)
    stamps, xyyaw = _trajectory(50, rng)
    rel = _relations_of(stamps, xyyaw, [(0, 1), (3, 40), (10, 11), (49, 2)])
    err = relations_error(stamps, xyyaw, rel)
    assert err.trans_mean_m == pytest.approx(0.0, abs=1e-12)
    assert err.rot_mean_deg == pytest.approx(0.0, abs=1e-9)
    assert err.count == 4 and err.skipped == 0


def test_metric_is_frame_invariant_and_reports_a_known_constant_error():
    """Each pose t2 is placed at P1 · δ · R, so E = (P1⁻¹P2) R⁻¹ = δ exactly:
    |t| = 5 cm (3-4-5) and 2° for every relation, zero spread; moving the
    whole trajectory rigidly changes nothing."""
    rng = np.random.default_rng(1)
    stamps, truth = _trajectory(40, rng)
    pairs = [(2 * k, 2 * k + 1) for k in range(20)]
    rel = _relations_of(stamps, truth, pairs)
    est = truth.copy()
    delta = np.array([0.03, 0.04, math.radians(2.0)])
    even, odd = np.arange(0, 40, 2), np.arange(1, 40, 2)
    est[odd] = compose(truth[even], compose(delta, rel.rel_xyyaw))
    est = compose(np.array([10.0, -3.0, 1.0]), est)
    err = relations_error(stamps, est, rel)
    assert err.trans_mean_m == pytest.approx(0.05, abs=1e-9)
    assert err.trans_std_m == pytest.approx(0.0, abs=1e-9)
    assert err.rot_mean_deg == pytest.approx(2.0, abs=1e-9)
    assert err.trans_sq_mean_m2 == pytest.approx(0.0025, abs=1e-12)
    assert err.rot_sq_mean_deg2 == pytest.approx(4.0, abs=1e-9)


def test_metric_skips_relations_outside_the_trajectory_and_matches_within_10us():
    rng = np.random.default_rng(2)
    stamps, xyyaw = _trajectory(20, rng)
    rel = _relations_of(stamps, xyyaw, [(0, 5), (5, 10)])
    shifted = Relations(
        t1_ns=np.r_[rel.t1_ns + 4_000, 2 * 10**18],
        t2_ns=np.r_[rel.t2_ns - 5_000, 2 * 10**18 + 1],
        rel_xyyaw=np.vstack([rel.rel_xyyaw, [[0.0, 0.0, 0.0]]]),
    )
    err = relations_error(stamps, xyyaw, shifted)
    assert err.count == 2 and err.skipped == 1
    assert err.trans_mean_m == pytest.approx(0.0, abs=1e-12)
