"""Navigation messages: odometry, maps, pose sets, paths and navigation state."""

from __future__ import annotations

from typing import Annotated, ClassVar, Literal, Self

import msgspec
import numpy as np

from schemas.arrays import FLOAT32, INT8, pack, view
from schemas.geometry import Pose, Pose2D, PoseWithCovariance, TwistWithCovariance
from schemas.message import Stamped


class Odometry(Stamped, frozen=True, kw_only=True):
    """Pose of ``child_frame_id`` in ``frame_id``; twist in ``child_frame_id``."""

    child_frame_id: str = "base_link"
    pose: PoseWithCovariance = PoseWithCovariance()
    twist: TwistWithCovariance = TwistWithCovariance()


class OccupancyGrid(Stamped, frozen=True, kw_only=True):
    """A 2D grid map, as ROS ``nav_msgs/OccupancyGrid``.

    ``cells`` is int8, row-major, ``height`` rows of ``width``; row 0 is the
    lowest y. Values: -1 unknown, 0 free … 100 occupied. ``origin`` is the
    pose of cell (0, 0)'s outer corner in ``frame_id``.
    """

    width: Annotated[int, msgspec.Meta(ge=0)] = 0
    height: Annotated[int, msgspec.Meta(ge=0)] = 0
    resolution_m: float = 0.05
    origin: Pose2D = Pose2D()
    cells: bytes = b""

    array_fields: ClassVar[dict[str, tuple[np.dtype, int]]] = {"cells": (INT8, 1)}

    def __post_init__(self) -> None:
        # Runs on decode too: a grid whose cells do not fit is malformed.
        if len(self.cells) != self.width * self.height:
            raise ValueError(
                f"grid says {self.width} x {self.height} cells, "
                f"carries {len(self.cells)}"
            )

    @classmethod
    def from_array(cls, cells: np.ndarray, **fields) -> Self:
        """A grid holding the 2D int8 array ``cells`` (rows = y)."""
        height, width = cells.shape
        return cls(width=width, height=height, cells=pack(cells, INT8), **fields)

    @property
    def cells_array(self) -> np.ndarray:
        """The cells as a read-only ``(height, width)`` int8 view."""
        return view(self.cells, INT8).reshape(self.height, self.width)


class OccupancyGridUpdate(Stamped, frozen=True, kw_only=True):
    """A changed rectangle of a grid, as ROS ``map_msgs/OccupancyGridUpdate``."""

    x: int = 0
    y: int = 0
    width: int = 0
    height: int = 0
    cells: bytes = b""

    array_fields: ClassVar[dict[str, tuple[np.dtype, int]]] = {"cells": (INT8, 1)}

    def __post_init__(self) -> None:
        if len(self.cells) != self.width * self.height:
            raise ValueError(
                f"update says {self.width} x {self.height} cells, "
                f"carries {len(self.cells)}"
            )

    @property
    def cells_array(self) -> np.ndarray:
        return view(self.cells, INT8).reshape(self.height, self.width)


class PoseArray(Stamped, frozen=True, kw_only=True):
    """Planar poses as float32 ``(n, 3)`` rows of (x, y, yaw)."""

    poses: bytes = b""

    array_fields: ClassVar[dict[str, tuple[np.dtype, int]]] = {"poses": (FLOAT32, 3)}

    def __post_init__(self) -> None:
        if len(self.poses) % (3 * FLOAT32.itemsize):
            raise ValueError(
                f"poses hold {len(self.poses)} bytes, not (x, y, yaw) rows"
            )

    @classmethod
    def from_array(cls, poses: np.ndarray, **fields) -> Self:
        return cls(poses=pack(poses, FLOAT32), **fields)

    @property
    def poses_array(self) -> np.ndarray:
        return view(self.poses, FLOAT32, 3)


class ParticleCloud(PoseArray, frozen=True, kw_only=True):
    """AMCL's particles: poses as in ``PoseArray`` and one float32 weight each."""

    weights: bytes = b""

    array_fields: ClassVar[dict[str, tuple[np.dtype, int]]] = {
        "poses": (FLOAT32, 3),
        "weights": (FLOAT32, 1),
    }

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.weights and len(self.weights) * 3 != len(self.poses):
            raise ValueError(
                f"{len(self.weights) // 4} weights for "
                f"{len(self.poses) // 12} particles"
            )

    @property
    def weights_array(self) -> np.ndarray:
        return view(self.weights, FLOAT32)


class Path(PoseArray, frozen=True, kw_only=True):
    """A planned path: planar poses in order, first = start."""


NavState = Literal[
    "idle", "planning", "following", "rotating", "succeeded", "failed", "cancelled"
]


LocalizationState = Literal["localizing", "ambiguous", "converged", "lost"]


class Hypothesis(msgspec.Struct, frozen=True, kw_only=True):
    """One place the robot may be: a cluster of the localizer's belief."""

    pose: Pose2D = Pose2D()
    weight: float = 0.0
    xy_std_m: float = 0.0
    yaw_std_rad: float = 0.0


class Localization(Stamped, frozen=True, kw_only=True):
    """What a localizer knows of the robot's pose in ``frame_id``.

    ``state``: ``converged`` — one place, and the scans agree with it: the
    only state anything may act on; ``localizing`` — searching, or the
    scans fit it too poorly for now; ``ambiguous`` — several places explain
    the scans (``hypotheses``, heaviest first); ``lost`` — the scans
    contradicted the pose it tracked, and a global search is on. ``fit`` is
    the share of the scan's returns the map explains from the estimate (NaN
    where the localizer does not measure it: SLAM, whose map the scans make).
    Published with every scan the localizer takes.
    """

    source: str = ""
    state: LocalizationState = "localizing"
    hypotheses: list[Hypothesis] = []
    fit: float = 0.0
    message: str = ""


class NavStatus(Stamped, frozen=True, kw_only=True):
    """Where navigation stands, published whenever it changes and at 1 Hz."""

    goal_id: str = ""
    state: NavState = "idle"
    goal: Pose = Pose()
    distance_remaining_m: float = 0.0
    error_code: str = ""
    message: str = ""
    recoveries: int = 0
    """Recovery behaviours run for this goal so far; ``state`` stays
    ``following`` while one runs (added after ``state``'s values were fixed)."""
    recovering: bool = False


class NavResult(Stamped, frozen=True, kw_only=True):
    """How a navigation goal ended, with the final pose error."""

    goal_id: str = ""
    state: NavState = "succeeded"
    error_code: str = ""
    message: str = ""
    final_error_m: float = 0.0
    final_yaw_error_rad: float = 0.0
