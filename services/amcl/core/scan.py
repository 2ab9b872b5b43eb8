"""A laser scan as the filter takes it, and amcl's choice of beams to use."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mecanav.se2 import Pose2

from .errors import ScanError


@dataclass(frozen=True, eq=False)
class Scan:
    """One laser scan in the laser frame.

    Attributes
    ----------
    ranges_m : float32 (M,), metres; ``inf`` or ``nan`` means no return.
    angles_rad : (M,), bearing of each beam in the laser frame.
    range_min_m, range_max_m : the sensor's limits.
    """

    ranges_m: np.ndarray
    angles_rad: np.ndarray
    range_min_m: float
    range_max_m: float


@dataclass(frozen=True, eq=False)
class SelectedBeams:
    """The beams one update uses, with their end points in ``base_link``.

    ``range_m`` holds ``range_max_m`` for beams without a return (amcl's
    convention); ``end_x_m`` / ``end_y_m`` are the end points of every beam
    in ``base_link`` and ``is_return`` marks real returns.
    """

    range_m: np.ndarray
    bearing_rad: np.ndarray
    range_max_m: float
    end_x_m: np.ndarray
    end_y_m: np.ndarray
    is_return: np.ndarray
    mount: Pose2


def select_beams(scan: Scan, max_beams: int, mount: Pose2) -> SelectedBeams:
    """Pick at most ``max_beams`` evenly spaced beams, as amcl does.

    amcl steps through the scan by ``(M - 1) // (max_beams - 1)`` (at least 1)
    and reads readings at or below ``range_min`` as ``range_max``.

    Raises
    ------
    ScanError : arrays of different lengths, an empty scan, or bad limits.
    """
    ranges = np.asarray(scan.ranges_m, dtype=np.float64)
    angles = np.asarray(scan.angles_rad, dtype=np.float64)
    if ranges.ndim != 1 or ranges.shape != angles.shape or ranges.size == 0:
        raise ScanError(
            f"scan: expected ranges and angles of one equal length, got "
            f"{ranges.shape} and {angles.shape}"
        )
    if not (0.0 <= scan.range_min_m < scan.range_max_m < np.inf):
        raise ScanError(
            f"scan: expected 0 <= range_min < range_max < inf, got "
            f"{scan.range_min_m} and {scan.range_max_m}"
        )
    step = max((ranges.size - 1) // (max_beams - 1), 1)
    r = ranges[::step][:max_beams]
    b = angles[::step][:max_beams]
    is_return = np.isfinite(r) & (r > scan.range_min_m) & (r < scan.range_max_m)
    r = np.where(is_return, r, scan.range_max_m)
    a = mount.yaw + b
    return SelectedBeams(
        range_m=r,
        bearing_rad=b,
        range_max_m=float(scan.range_max_m),
        end_x_m=mount.x + r * np.cos(a),
        end_y_m=mount.y + r * np.sin(a),
        is_return=is_return,
        mount=mount,
    )
