"""A transform buffer: the pose of one frame in another at a time, interpolated.

Errors (all ``TransformError``, a ``LookupError``)::

    TransformError
    ├── UnknownFrame       a frame nobody has published
    ├── NotConnected       both frames known, no chain of transforms joins them
    └── ExtrapolationError the time lies outside what the buffer holds
                           (beyond the tolerance)
"""

from __future__ import annotations

import bisect
import threading
from collections import deque
from dataclasses import dataclass, field

import numpy as np

from mecanav.geometry import Transform
from schemas import TransformStamped


class TransformError(LookupError):
    """A transform that cannot be answered."""


class UnknownFrame(TransformError):
    pass


class NotConnected(TransformError):
    pass


class ExtrapolationError(TransformError):
    pass


def to_transform(msg: TransformStamped) -> Transform:
    t, q = msg.translation, msg.rotation
    return Transform(np.array([t.x, t.y, t.z]), np.array([q.x, q.y, q.z, q.w]))


@dataclass
class _Edge:
    """The history of one child frame's transform in its parent."""

    parent: str
    static: bool
    stamps: deque[int] = field(default_factory=deque)
    transforms: deque[Transform] = field(default_factory=deque)

    def at(self, stamp_ns: int, tolerance_ns: int, child: str) -> Transform:
        if self.static:
            return self.transforms[-1]
        stamps = self.stamps
        if stamp_ns <= stamps[0]:
            if stamps[0] - stamp_ns > tolerance_ns:
                raise ExtrapolationError(
                    f"{self.parent}->{child} at {stamp_ns} ns is "
                    f"{(stamps[0] - stamp_ns) / 1e9:.3f} s before the oldest "
                    f"transform held ({stamps[0]} ns)"
                )
            return self.transforms[0]
        if stamp_ns >= stamps[-1]:
            if stamp_ns - stamps[-1] > tolerance_ns:
                raise ExtrapolationError(
                    f"{self.parent}->{child} at {stamp_ns} ns is "
                    f"{(stamp_ns - stamps[-1]) / 1e9:.3f} s after the newest "
                    f"transform ({stamps[-1]} ns): is its publisher running?"
                )
            return self.transforms[-1]
        i = bisect.bisect_right(stamps, stamp_ns)
        t0, t1 = stamps[i - 1], stamps[i]
        f = (stamp_ns - t0) / (t1 - t0)
        return self.transforms[i - 1].interpolate(self.transforms[i], f)


class TransformBuffer:
    """Holds recent transforms of a frame tree and answers lookups.

    Parameters
    ----------
    cache_s:
        How much history each dynamic transform keeps, seconds.
    tolerance_s:
        How far past the newest (or before the oldest) sample a lookup may
        reach and still get the nearest transform, seconds.
    """

    def __init__(self, cache_s: float = 10.0, tolerance_s: float = 0.1) -> None:
        self._cache_ns = int(cache_s * 1e9)
        self._tolerance_ns = int(tolerance_s * 1e9)
        self._edges: dict[str, _Edge] = {}
        self._lock = threading.Lock()

    def add(self, msg: TransformStamped, static: bool = False) -> None:
        """Record ``msg``; a child gets one parent (a frame tree, as in tf2)."""
        child = msg.child_frame_id
        with self._lock:
            edge = self._edges.get(child)
            if edge is None or edge.parent != msg.frame_id or edge.static != static:
                edge = self._edges[child] = _Edge(parent=msg.frame_id, static=static)
            if edge.stamps and msg.stamp_ns < edge.stamps[-1]:
                i = bisect.bisect_right(edge.stamps, msg.stamp_ns)
                edge.stamps.insert(i, msg.stamp_ns)
                edge.transforms.insert(i, to_transform(msg))
            else:
                edge.stamps.append(msg.stamp_ns)
                edge.transforms.append(to_transform(msg))
            if static:
                while len(edge.stamps) > 1:
                    edge.stamps.popleft()
                    edge.transforms.popleft()
            while edge.stamps[-1] - edge.stamps[0] > self._cache_ns:
                edge.stamps.popleft()
                edge.transforms.popleft()

    def newest_stamp_ns(self, child: str) -> int | None:
        """The stamp of the newest transform of ``child`` in its parent (None
        for an unknown or static frame)."""
        with self._lock:
            edge = self._edges.get(child)
            if edge is None or edge.static:
                return None
            return edge.stamps[-1]

    def frames(self) -> set[str]:
        with self._lock:
            return set(self._edges) | {e.parent for e in self._edges.values()}

    def _chain_to_root(self, frame: str) -> list[str]:
        chain = [frame]
        while chain[-1] in self._edges:
            chain.append(self._edges[chain[-1]].parent)
            if len(chain) > 64:
                raise NotConnected(f"the frame tree has a loop through {frame!r}")
        return chain

    def lookup(self, parent: str, child: str, stamp_ns: int) -> Transform:
        """The pose of ``child`` in ``parent`` at ``stamp_ns``.

        Walks both frames up to their common ancestor, interpolating each
        edge at ``stamp_ns``.
        """
        with self._lock:
            known = set(self._edges) | {e.parent for e in self._edges.values()}
            for frame in (parent, child):
                if frame not in known:
                    raise UnknownFrame(
                        f"frame {frame!r} is unknown; known frames: {sorted(known)}"
                    )
            up_child = self._chain_to_root(child)
            up_parent = self._chain_to_root(parent)
            common = next((f for f in up_child if f in set(up_parent)), None)
            if common is None:
                raise NotConnected(
                    f"no chain of transforms joins {parent!r} and {child!r} "
                    f"(roots {up_parent[-1]!r} and {up_child[-1]!r})"
                )
            common_in_child = self._through(up_child, common, stamp_ns)
            common_in_parent = self._through(up_parent, common, stamp_ns)
        return common_in_parent.inverse() @ common_in_child

    def _through(self, chain: list[str], ancestor: str, stamp_ns: int) -> Transform:
        """The pose of ``chain[0]`` in ``ancestor``, composed edge by edge."""
        pose = Transform.identity()
        for frame in chain[: chain.index(ancestor)]:
            edge = self._edges[frame]
            pose = edge.at(stamp_ns, self._tolerance_ns, frame) @ pose
        return pose
