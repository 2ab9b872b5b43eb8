"""amcl's clustering and the pose estimate as the best cluster's weighted stats."""

from __future__ import annotations

import numpy as np
import pytest

from services.amcl.core import cluster_labels, clusters

BIN_XY = 0.5
BIN_YAW = np.radians(10.0)


def test_two_separate_groups_are_two_clusters_and_the_heavier_wins():
    rng = np.random.default_rng(0)
    a = np.column_stack(
        [rng.normal(1, 0.05, 300), rng.normal(1, 0.05, 300), rng.normal(0, 0.02, 300)]
    )
    b = np.column_stack(
        [rng.normal(4, 0.05, 200), rng.normal(3, 0.05, 200), rng.normal(2, 0.02, 200)]
    )
    p = np.vstack([a, b])
    labels = cluster_labels(p, BIN_XY, BIN_YAW)
    assert len(set(labels[:300])) == 1 and len(set(labels[300:])) == 1
    assert labels[0] != labels[-1]
    w = np.concatenate([np.full(300, 1.0), np.full(200, 3.0)])
    w /= w.sum()
    found = clusters(p, w, BIN_XY, BIN_YAW, min_weight=0.2)
    assert [c.count for c in found] == [200, 300]  # heaviest first
    assert found[1].weight == pytest.approx(300 / 900)
    assert len(clusters(p, w, BIN_XY, BIN_YAW, min_weight=0.5)) == 1
    best = found[0]
    assert best.count == 200
    assert best.weight == pytest.approx(600 / 900)
    assert best.mean.x == pytest.approx(b[:, 0].mean(), abs=1e-9)
    np.testing.assert_allclose(best.covariance[0, 0], b[:, 0].var(), rtol=1e-9)


def test_a_cluster_across_plus_minus_pi_is_one_cluster_with_a_circular_mean():
    rng = np.random.default_rng(1)
    yaw = np.concatenate([rng.uniform(3.0, np.pi, 100), rng.uniform(-np.pi, -3.0, 100)])
    p = np.column_stack([np.full(200, 2.0), np.full(200, 2.0), yaw])
    assert len(set(cluster_labels(p, BIN_XY, BIN_YAW))) == 1
    (best,) = clusters(p, np.full(200, 1 / 200), BIN_XY, BIN_YAW)
    assert abs(abs(best.mean.yaw) - np.pi) < 0.03
    assert np.sqrt(best.covariance[2, 2]) < 0.15
