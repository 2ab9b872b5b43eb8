"""A whole SLAM session as plain arrays, and the check that its parts fit."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from services.slam.core.errors import StateError
from services.slam.core.graph import GraphState
from services.slam.core.submap import SubmapState


@dataclass(frozen=True, slots=True)
class SlamState:
    """A whole session as arrays, enough to go on mapping exactly where it stopped.

    The graph and submaps (which hold the map); per scan its stamp, its
    keyframe ``anchor`` (-1 before the first) and its pose ``rel`` in that
    keyframe; per keyframe the distance ``travel_m`` driven to it; the
    ``active`` submaps' indices; the tracked ``pose``, the odometry pose of the
    last scan (``last_odom``, None without odometry) and the last motion.
    """

    graph: GraphState
    submaps: list[SubmapState]
    active: list[int]
    stamps_ns: np.ndarray
    anchor: np.ndarray
    rel: np.ndarray
    travel_m: np.ndarray
    pose: np.ndarray
    last_odom: np.ndarray | None
    last_delta: np.ndarray
    closures_pending: int
    loop_searches: int
    optimizations: int


def check_state(state: SlamState) -> None:
    """Raise ``StateError`` unless the arrays of ``state`` fit together."""
    n_kf = len(state.graph.estimate)
    n_scans = len(state.stamps_ns)
    g = state.graph
    shapes = {
        "stamps_ns": (state.stamps_ns, (n_scans,)),
        "anchor": (state.anchor, (n_scans,)),
        "travel_m": (state.travel_m, (n_kf,)),
        "edge_kind": (g.edge_kind, (len(g.edge_kind),)),
        "loop_active": (g.loop_active, (len(g.loop_active),)),
        "pose": (state.pose, (3,)),
        "last_delta": (state.last_delta, (3,)),
        "rel": (state.rel, (n_scans, 3)),
        "estimate": (g.estimate, (n_kf, 3)),
        "solver values": (g.values, (n_kf, 4)),
        "prior": (g.prior, (3,)),
        "edge_ij": (g.edge_ij, (len(g.edge_kind), 2)),
        "edge_rel": (g.edge_rel, (len(g.edge_kind), 3)),
        "loop_ij": (g.loop_ij, (len(g.loop_active), 2)),
        "loop_rel": (g.loop_rel, (len(g.loop_active), 3)),
    }
    if state.last_odom is not None:
        shapes["last_odom"] = (state.last_odom, (3,))
    for s in state.submaps:
        k = len(s.keyframes)
        shapes[f"submap {s.index} keyframes"] = (s.keyframes, (k,))
        shapes[f"submap {s.index} local_xy"] = (s.local_xy, (k, 2))
        shapes[f"submap {s.index} prob"] = (s.prob, s.logodds.shape)
        for name in ("origin_xy", "known_min", "known_max"):
            shapes[f"submap {s.index} {name}"] = (getattr(s, name), (2,))
    problems = [
        f"{name} of shape {a.shape}, expected {shape}"
        for name, (a, shape) in shapes.items()
        if a.shape != shape
    ]
    problems += [
        f"submap {s.index} grid of {s.logodds.ndim} dimensions"
        for s in state.submaps
        if s.logodds.ndim != 2
    ]
    if n_scans and (state.anchor.max() >= n_kf or state.anchor.min() < -1):
        problems.append(f"scan anchors outside the {n_kf} keyframes")
    for name, ij in (("edge", g.edge_ij), ("loop", g.loop_ij)):
        if len(ij) and (ij.min() < 0 or ij.max() >= n_kf):
            problems.append(f"{name}s between nodes outside the {n_kf} keyframes")
    if any(s.index != k for k, s in enumerate(state.submaps)):
        problems.append("submaps not numbered 0, 1, … in order")
    if any(not 0 <= a < len(state.submaps) for a in state.active):
        problems.append(f"active submaps {state.active} outside the submaps")
    if any(s.anchor >= n_kf or len(s.keyframes) == 0 for s in state.submaps):
        problems.append("a submap without keyframes or anchored outside the graph")
    if problems:
        raise StateError("inconsistent SLAM state: " + "; ".join(problems))
