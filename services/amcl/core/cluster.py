"""Pose histogram bins and amcl's clustering of particles into pose hypotheses."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

from mecanav.se2 import Pose2, wrap_angle


def bin_indices(
    particles: np.ndarray, bin_xy_m: float, bin_yaw_rad: float
) -> np.ndarray:
    """Integer histogram cell (N×3: ix, iy, iyaw) of each pose; yaw cells wrap."""
    n_yaw = max(int(round(2.0 * np.pi / bin_yaw_rad)), 1)
    ix = np.floor(particles[:, 0] / bin_xy_m).astype(np.int64)
    iy = np.floor(particles[:, 1] / bin_xy_m).astype(np.int64)
    iyaw = np.floor((particles[:, 2] + np.pi) / (2.0 * np.pi) * n_yaw).astype(np.int64)
    return np.column_stack([ix, iy, iyaw % n_yaw])


def bin_keys(cells: np.ndarray) -> np.ndarray:
    """One int64 key per histogram cell (N×3 from :func:`bin_indices`)."""
    ix = cells[:, 0] - cells[:, 0].min()
    iy = cells[:, 1] - cells[:, 1].min()
    ny = int(iy.max()) + 1
    n_yaw = int(cells[:, 2].max()) + 1
    return (ix * ny + iy) * n_yaw + cells[:, 2]


def cluster_labels(
    particles: np.ndarray, bin_xy_m: float, bin_yaw_rad: float
) -> np.ndarray:
    """Cluster id (N,) per particle: connected occupied bins, 26-neighbourhood.

    amcl clusters the leaves of its kd-tree the same way (``pf_kdtree_cluster``);
    here the heading neighbourhood also wraps across ±π.
    """
    n_yaw = max(int(round(2.0 * np.pi / bin_yaw_rad)), 1)
    cells = bin_indices(particles, bin_xy_m, bin_yaw_rad)
    # Offset by one so the -1 neighbours of the lowest bins stay non-negative.
    ix = cells[:, 0] - cells[:, 0].min() + 1
    iy = cells[:, 1] - cells[:, 1].min() + 1
    ny = int(iy.max()) + 2
    keys = (ix * ny + iy) * n_yaw + cells[:, 2]
    uniq, inverse = np.unique(keys, return_inverse=True)
    u_yaw = uniq % n_yaw
    u_xy = uniq // n_yaw
    u_iy = u_xy % ny
    u_ix = u_xy // ny
    src: list[np.ndarray] = []
    dst: list[np.ndarray] = []
    # Half of the 26 neighbours suffice: the graph is undirected.
    for ddx in (-1, 0, 1):
        for ddy in (-1, 0, 1):
            for dyaw in (-1, 0, 1):
                if (ddx, ddy, dyaw) <= (0, 0, 0):
                    continue
                nk = ((u_ix + ddx) * ny + (u_iy + ddy)) * n_yaw + (u_yaw + dyaw) % n_yaw
                pos = np.minimum(np.searchsorted(uniq, nk), uniq.size - 1)
                found = uniq[pos] == nk
                src.append(np.flatnonzero(found))
                dst.append(pos[found])
    s = np.concatenate(src)
    d = np.concatenate(dst)
    graph = coo_matrix((np.ones(s.size), (s, d)), shape=(uniq.size, uniq.size))
    _, bin_label = connected_components(graph, directed=False)
    return bin_label[inverse]


@dataclass(frozen=True, eq=False)
class Cluster:
    """One pose hypothesis: weight share, weighted mean and covariance (x, y, yaw)."""

    weight: float
    mean: Pose2
    covariance: np.ndarray
    count: int

    @property
    def xy_std_m(self) -> float:
        """The position spread along its widest direction."""
        return float(np.sqrt(max(np.linalg.eigvalsh(self.covariance[:2, :2]).max(), 0)))

    @property
    def yaw_std_rad(self) -> float:
        return float(np.sqrt(max(self.covariance[2, 2], 0.0)))


def weighted_stats(particles: np.ndarray, weights: np.ndarray) -> Cluster:
    """Weighted mean (circular for yaw) and covariance of particles (N×3)."""
    w = weights / weights.sum()
    mx = float(w @ particles[:, 0])
    my = float(w @ particles[:, 1])
    myaw = float(np.arctan2(w @ np.sin(particles[:, 2]), w @ np.cos(particles[:, 2])))
    res = np.column_stack(
        [
            particles[:, 0] - mx,
            particles[:, 1] - my,
            wrap_angle(particles[:, 2] - myaw),
        ]
    )
    cov = (res * w[:, None]).T @ res
    return Cluster(
        weight=float(weights.sum()),
        mean=Pose2(x=mx, y=my, yaw=myaw),
        covariance=cov,
        count=int(len(particles)),
    )


def clusters(
    particles: np.ndarray,
    weights: np.ndarray,
    bin_xy_m: float,
    bin_yaw_rad: float,
    min_weight: float = 1.0,
) -> list[Cluster]:
    """The pose hypotheses, heaviest first: the heaviest cluster always, and
    every other holding at least ``min_weight`` of the (normalised) weight."""
    labels = cluster_labels(particles, bin_xy_m, bin_yaw_rad)
    totals = np.bincount(labels, weights=weights)
    shares = totals / totals.sum()
    order = np.argsort(-shares, kind="stable")
    keep = [int(order[0])] + [int(k) for k in order[1:] if shares[k] >= min_weight]
    found = []
    for k in keep:
        members = labels == k
        stats = weighted_stats(particles[members], weights[members])
        found.append(
            Cluster(
                weight=float(shares[k]),
                mean=stats.mean,
                covariance=stats.covariance,
                count=stats.count,
            )
        )
    return found
