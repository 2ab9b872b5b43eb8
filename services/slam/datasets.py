"""CARMEN logs, Freiburg relations files and the relations metric.

Formats and the metric are those of Kümmerle et al., "On measuring the
accuracy of SLAM algorithms", Autonomous Robots 27(4), 2009, as summarised in
``../shared/datasets/README.md``:

- ``ODOM x y theta tv rv accel ipc_timestamp hostname logger_timestamp``
- ``FLASER n r1 .. rn x y theta odom_x odom_y odom_theta ipc_timestamp host logger``
  covering 180° from -90°; a range of 80 m or more means no return.
- relations ``t1 t2 x y z roll pitch yaw``: pose at ``t2`` in the frame of ``t1``.
"""

from __future__ import annotations

import gzip
import math
import zlib
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from mecanav.geometry import yaw_of
from mecanav.se2 import Pose2, between, compose, inverse, wrap_angle
from mecanav.shared_data import find_shared

NO_RETURN_M = 80.0


class DatasetError(ValueError):
    """A log or relations file that does not parse: says file, line and why."""


@dataclass(frozen=True, slots=True)
class LaserLog:
    """The scans of a log: one row per FLASER record, in file order.

    ``ranges_m`` is (S, N) with ``inf`` for no return; ``angles_rad`` (N,);
    ``odom_xyyaw`` (S, 3) the odometry pose attached to each scan.
    """

    stamps_ns: np.ndarray
    ranges_m: np.ndarray
    angles_rad: np.ndarray
    odom_xyyaw: np.ndarray

    @property
    def duration_s(self) -> float:
        return float(self.stamps_ns[-1] - self.stamps_ns[0]) * 1e-9

    def odometry(self) -> Odometry:
        """The odometry the scans carry, as a track to look up between them."""
        xyyaw = self.odom_xyyaw.copy()
        xyyaw[:, 2] = np.unwrap(xyyaw[:, 2])
        return Odometry(self.stamps_ns, xyyaw)


@dataclass(frozen=True, slots=True)
class Odometry:
    """Odometry poses ``xyyaw`` (M, 3), yaw unwrapped, at ``stamps_ns`` (M,) sorted."""

    stamps_ns: np.ndarray
    xyyaw: np.ndarray

    @staticmethod
    def none() -> Odometry:
        return Odometry(np.zeros(0, np.int64), np.zeros((0, 3)))

    def at(self, stamp_ns: int) -> Pose2 | None:
        """The pose interpolated at ``stamp_ns``; None outside the stamps."""
        t = self.stamps_ns
        if len(t) == 0 or stamp_ns < t[0] or stamp_ns > t[-1]:
            return None
        x, y, yaw = (float(np.interp(stamp_ns, t, self.xyyaw[:, k])) for k in range(3))
        return Pose2(x, y, math.remainder(yaw, math.tau))


@dataclass(frozen=True, slots=True)
class Relations:
    """Reference relative poses: ``rel_xyyaw[k]`` is ``t2_ns[k]`` in ``t1_ns[k]``."""

    t1_ns: np.ndarray
    t2_ns: np.ndarray
    rel_xyyaw: np.ndarray


@dataclass(frozen=True, slots=True)
class RelationsError:
    """The metric: mean and sample std of |translation| (m) and |angle| (deg) of
    ``E = (P(t1)⁻¹ P(t2)) R⁻¹``, and of their squares, over ``count`` relations."""

    trans_mean_m: float
    trans_std_m: float
    rot_mean_deg: float
    rot_std_deg: float
    trans_sq_mean_m2: float
    trans_sq_std_m2: float
    rot_sq_mean_deg2: float
    rot_sq_std_deg2: float
    count: int
    skipped: int


def find_datasets(start: str | Path | None = None) -> Path:
    """``shared/datasets`` beside the repository (:func:`find_shared`)."""
    return find_shared("datasets", start or __file__)


def stamp_ns(text: str) -> int:
    """Parse a decimal seconds stamp exactly into integer nanoseconds."""
    whole, _, frac = text.partition(".")
    sign = -1 if whole.startswith("-") else 1
    return int(whole) * 1_000_000_000 + sign * int((frac + "000000000")[:9])


def flaser_angles(n: int) -> np.ndarray:
    """Beam angles of an n-beam FLASER record: 180° from -90°.

    An odd count includes both ends (361 → 0.5° steps, -90°..+90°); an even
    count is a ROS-style half-open fan (180 → 1° steps, -90°..+89°), matching
    ``angle_increment`` in the Intel bag.
    """
    step = math.pi / (n - 1) if n % 2 else math.pi / n
    return -0.5 * math.pi + np.arange(n) * step


def _open(path: Path):
    if path.suffix == ".gz":
        return gzip.open(path, "rt")
    return path.open("r")


# What reading a file that is no text (or a broken .gz) raises.
_NOT_TEXT = (UnicodeDecodeError, gzip.BadGzipFile, EOFError, zlib.error)


def _not_text(path: Path, err: Exception) -> DatasetError:
    return DatasetError(
        f"{path}: expected a text file (or one gzipped): {err} "
        "(is it a log of another format?)"
    )


def _read_text(path: Path) -> str:
    try:
        return path.read_text()
    except _NOT_TEXT as err:
        raise _not_text(path, err) from err


def _records(path: Path, tag: str) -> Iterator[tuple[int, str, list[str]]]:
    """``(line number, line, tokens)`` of each line of a CARMEN log that
    starts with ``tag``; a file that is no text is a ``DatasetError``."""
    try:
        with _open(path) as f:
            for lineno, line in enumerate(f, 1):
                if line.startswith(tag):
                    yield lineno, line, line.split()
    except _NOT_TEXT as err:
        raise _not_text(path, err) from err


def read_carmen(path: str | Path) -> LaserLog:
    """Read the FLASER records of a CARMEN log (plain or ``.gz``)."""
    path = Path(path)
    stamps: list[int] = []
    ranges: list[np.ndarray] = []
    odom: list[tuple[float, float, float]] = []
    n_beams: int | None = None
    for lineno, line, tok in _records(path, "FLASER"):
        try:
            n = int(tok[1])
            r = np.array(tok[2 : 2 + n], dtype=np.float64)
            tail = tok[2 + n :]
            odom.append((float(tail[3]), float(tail[4]), float(tail[5])))
            stamps.append(stamp_ns(tail[6]))
        except (IndexError, ValueError) as exc:
            raise DatasetError(
                f"{path}:{lineno}: expected FLASER n r1..rn x y theta odom_x "
                f"odom_y odom_theta ipc_timestamp ..., got {line[:60]!r}"
            ) from exc
        if len(r) != n or n_beams not in (None, n):
            raise DatasetError(
                f"{path}:{lineno}: expected {n_beams or n} ranges, got {len(r)} "
                f"(header says {n})"
            )
        n_beams = n
        r[r >= NO_RETURN_M] = np.inf
        ranges.append(r)
    if n_beams is None:
        raise DatasetError(f"{path}: expected FLASER records, found none")
    return LaserLog(
        stamps_ns=np.array(stamps, dtype=np.int64),
        ranges_m=np.vstack(ranges),
        angles_rad=flaser_angles(n_beams),
        odom_xyyaw=np.array(odom, dtype=np.float64),
    )


def read_odometry(path: str | Path) -> tuple[np.ndarray, np.ndarray]:
    """The ODOM records of a CARMEN log: ``(stamps_ns (M,), xyyaw (M, 3))``."""
    path = Path(path)
    stamps: list[int] = []
    poses: list[tuple[float, float, float]] = []
    for lineno, line, tok in _records(path, "ODOM"):
        try:
            poses.append((float(tok[1]), float(tok[2]), float(tok[3])))
            stamps.append(stamp_ns(tok[7]))
        except (IndexError, ValueError) as exc:
            raise DatasetError(
                f"{path}:{lineno}: expected ODOM x y theta tv rv accel "
                f"ipc_timestamp ..., got {line[:60]!r}"
            ) from exc
    return np.array(stamps, dtype=np.int64), np.array(poses).reshape(-1, 3)


def read_relations(path: str | Path) -> Relations:
    """Read a relations file; ``#`` lines are comments."""
    path = Path(path)
    t1: list[int] = []
    t2: list[int] = []
    rel: list[tuple[float, float, float]] = []
    for lineno, line in enumerate(_read_text(path).splitlines(), 1):
        if not line.strip() or line.lstrip().startswith("#"):
            continue
        tok = line.split()
        try:
            t1.append(stamp_ns(tok[0]))
            t2.append(stamp_ns(tok[1]))
            rel.append((float(tok[2]), float(tok[3]), float(tok[7])))
        except (IndexError, ValueError) as exc:
            raise DatasetError(
                f"{path}:{lineno}: expected t1 t2 x y z roll pitch yaw, got {line!r}"
            ) from exc
    return Relations(
        t1_ns=np.array(t1, dtype=np.int64),
        t2_ns=np.array(t2, dtype=np.int64),
        rel_xyyaw=np.array(rel, dtype=np.float64).reshape(-1, 3),
    )


def read_tum(path: str | Path) -> tuple[np.ndarray, np.ndarray]:
    """A TUM trajectory (``stamp_s x y z qx qy qz qw`` per line, ``#`` comments)
    as ``(stamps_ns (N,), xyyaw (N, 3))``; yaw from the quaternion, z ignored."""
    path = Path(path)
    stamps: list[int] = []
    poses: list[tuple[float, float, float]] = []
    for lineno, line in enumerate(_read_text(path).splitlines(), 1):
        if not line.strip() or line.lstrip().startswith("#"):
            continue
        tok = line.split()
        try:
            yaw = yaw_of([float(c) for c in tok[4:8]])  # qx qy qz qw
            poses.append((float(tok[1]), float(tok[2]), yaw))
            stamps.append(stamp_ns(tok[0]))
        except (IndexError, ValueError) as exc:
            raise DatasetError(
                f"{path}:{lineno}: expected stamp_s x y z qx qy qz qw, got {line!r}"
            ) from exc
    order = np.argsort(stamps, kind="stable")
    return (
        np.array(stamps, dtype=np.int64)[order],
        np.array(poses, dtype=np.float64).reshape(-1, 3)[order],
    )


def _lookup(stamps_ns: np.ndarray, query_ns: np.ndarray, tolerance_ns: int):
    """Index of the scan stamp matching each query within the tolerance, or -1."""
    i = np.clip(np.searchsorted(stamps_ns, query_ns), 1, len(stamps_ns) - 1)
    left = stamps_ns[i - 1]
    right = stamps_ns[i]
    pick = np.where(np.abs(query_ns - left) <= np.abs(right - query_ns), i - 1, i)
    ok = np.abs(stamps_ns[pick] - query_ns) <= tolerance_ns
    return np.where(ok, pick, -1)


def relation_errors(
    stamps_ns: np.ndarray,
    xyyaw: np.ndarray,
    relations: Relations,
    tolerance_ns: int = 10_000,
) -> tuple[np.ndarray, np.ndarray, int]:
    """``|E.translation|`` (m) and ``|E.angle|`` (deg) of each relation with
    both stamps in the trajectory, and how many were skipped.

    Poses are looked up by scan stamp; ``tolerance_ns`` absorbs the MIT CSAIL
    relations' stamps, printed to 10 µs while its log has 1 µs (Intel's match
    exactly). Relations with a stamp outside the trajectory are skipped, so a
    prefix of a log is scored on the relations inside it.
    """
    if len(stamps_ns) < 2:
        raise DatasetError(f"expected a trajectory of 2+ poses, got {len(stamps_ns)}")
    i1 = _lookup(stamps_ns, relations.t1_ns, tolerance_ns)
    i2 = _lookup(stamps_ns, relations.t2_ns, tolerance_ns)
    ok = (i1 >= 0) & (i2 >= 0)
    if not ok.any():
        raise DatasetError("no relation has both stamps in the trajectory")
    est = between(xyyaw[i1[ok]], xyyaw[i2[ok]])
    err = compose(est, inverse(relations.rel_xyyaw[ok]))
    trans = np.hypot(err[:, 0], err[:, 1])
    rot = np.degrees(np.abs(wrap_angle(err[:, 2])))
    return trans, rot, int((~ok).sum())


def relations_error(
    stamps_ns: np.ndarray,
    xyyaw: np.ndarray,
    relations: Relations,
    tolerance_ns: int = 10_000,
) -> RelationsError:
    """The relations metric of a trajectory (scan stamps, sorted, and poses):
    :func:`relation_errors` summed up."""
    trans, rot, skipped = relation_errors(stamps_ns, xyyaw, relations, tolerance_ns)
    ddof = 1 if len(trans) > 1 else 0
    return RelationsError(
        trans_mean_m=float(trans.mean()),
        trans_std_m=float(trans.std(ddof=ddof)),
        rot_mean_deg=float(rot.mean()),
        rot_std_deg=float(rot.std(ddof=ddof)),
        trans_sq_mean_m2=float((trans**2).mean()),
        trans_sq_std_m2=float((trans**2).std(ddof=ddof)),
        rot_sq_mean_deg2=float((rot**2).mean()),
        rot_sq_std_deg2=float((rot**2).std(ddof=ddof)),
        count=len(trans),
        skipped=skipped,
    )
