"""Return-to-start and path errors of fused and wheel-only odometry on a loop.

Two scorings. :func:`start_aligned_errors` (the simulator's lab loop) puts
the estimate's frame on the truth's at the start — the pose each reports at
``start_ns`` is made the same — and measures from there, as a robot that
knows where it set off would: the return error is the distance between the
estimated and the true pose at the end, the path RMSE is over every
estimate between. :func:`true_heading_return_error` splits the wheel
odometry's share off: its velocities turned into the world with the true
heading, the return error a perfect heading would leave (slip's share).
:func:`lab_loop_errors` (the generated loop) fuses recorded wheel odometry
and IMU messages itself and compares each estimate with the truth after the
rigid SE(2) transform that fits it best (least squares, Umeyama 1991
"Least-squares estimation of transformation parameters between two point
patterns", without scale): the path RMSE is the absolute trajectory error
of that fit, and the return error is the difference between the estimated
and the true start-to-end displacement, rotated by the same fit (when the
robot really returns to its start, the distance between the estimate's
start and end).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import msgspec
import numpy as np

from services.fusion.config import FusionConfig
from services.fusion.core.ekf import Ekf
from services.fusion.core.measurements import (
    ImuMeasurement,
    Measurement,
    OdomMeasurement,
)


class TruthPath(msgspec.Struct, frozen=True, kw_only=True):
    """Ground truth of ``base_link`` in the world: (N,) arrays, stamps rising."""

    stamp_ns: np.ndarray
    x_m: np.ndarray
    y_m: np.ndarray
    yaw_rad: np.ndarray


class LoopErrors(msgspec.Struct, frozen=True, kw_only=True):
    """The fusion benchmark's figures for one loop (names as docs/benchmarks.md)."""

    return_error_fused_m: float
    return_error_wheel_m: float
    return_error_ratio: float
    path_rmse_fused_m: float
    path_rmse_wheel_m: float
    messages: int


class PlanarPath(msgspec.Struct, frozen=True, kw_only=True):
    """An estimate of ``base_link`` in its own frame: (N,) arrays, stamps rising."""

    stamp_ns: np.ndarray
    x_m: np.ndarray
    y_m: np.ndarray
    yaw_rad: np.ndarray


class PathErrors(msgspec.Struct, frozen=True, kw_only=True):
    """One estimate against the truth from ``start_ns`` on."""

    return_error_m: float
    return_heading_error_rad: float
    path_rmse_m: float
    samples: int


def start_aligned_errors(
    estimate: PlanarPath, truth: TruthPath, start_ns: int
) -> PathErrors:
    """Score ``estimate`` with its frame put on the truth's at ``start_ns``.

    Both are interpolated at ``start_ns`` (yaw unwrapped); the rigid motion
    taking the estimated start pose onto the true one is applied to every
    estimate after it. The return error (and the heading error, estimate −
    truth, wrapped) is at the estimate's last stamp, which must lie within
    the truth's span. Raises ``ValueError`` when
    fewer than two estimates follow ``start_ns``.
    """
    stamps = np.asarray(estimate.stamp_ns, dtype=float)
    after = stamps >= start_ns
    if int(after.sum()) < 2:
        raise ValueError(
            f"start_aligned_errors: expected estimates after {start_ns} ns, "
            f"got {int(after.sum())} of {stamps.size}"
        )
    t_true = np.asarray(truth.stamp_ns, dtype=float)
    true_yaw = np.unwrap(truth.yaw_rad)
    est_yaw = np.unwrap(estimate.yaw_rad)
    t0 = float(start_ns)
    e0 = np.array([np.interp(t0, stamps, estimate.x_m),
                   np.interp(t0, stamps, estimate.y_m)])  # fmt: skip
    p0 = np.array([np.interp(t0, t_true, truth.x_m),
                   np.interp(t0, t_true, truth.y_m)])  # fmt: skip
    turn = float(np.interp(t0, t_true, true_yaw) - np.interp(t0, stamps, est_yaw))
    c, s = math.cos(turn), math.sin(turn)
    rotation = np.array([[c, -s], [s, c]])
    est_xy = np.column_stack([estimate.x_m[after], estimate.y_m[after]])
    aligned = (est_xy - e0) @ rotation.T + p0
    t = stamps[after]
    true_xy = np.column_stack(
        [np.interp(t, t_true, truth.x_m), np.interp(t, t_true, truth.y_m)]
    )
    residual = np.linalg.norm(aligned - true_xy, axis=1)
    heading = est_yaw[after][-1] + turn - np.interp(t[-1], t_true, true_yaw)
    return PathErrors(
        return_error_m=float(residual[-1]),
        return_heading_error_rad=math.remainder(float(heading), 2 * math.pi),
        path_rmse_m=float(np.sqrt(np.mean(residual**2))),
        samples=int(t.size),
    )


def true_heading_return_error(
    stamp_ns: np.ndarray,
    vx_mps: np.ndarray,
    vy_mps: np.ndarray,
    truth: TruthPath,
    start_ns: int,
) -> float:
    """Return error [m] of body velocities integrated with the true heading.

    ``vx_mps``, ``vy_mps`` (N,) are base_link velocities, each the mean
    over the interval ending at its stamp (wheel odometry: counts over
    counts' time). From the first stamp at or after ``start_ns`` to the
    last, each interval's travel is turned into the world with the truth's
    heading at its middle and summed; the result is compared with the
    truth's displacement between the same stamps. With the true heading,
    what is left is the velocities' own error (wheel slip). Raises
    ``ValueError`` when fewer than two stamps follow ``start_ns``.
    """
    stamps = np.asarray(stamp_ns, dtype=float)
    after = stamps >= start_ns
    if int(after.sum()) < 2:
        raise ValueError(
            f"true_heading_return_error: expected velocities after {start_ns} ns, "
            f"got {int(after.sum())} of {stamps.size}"
        )
    t = stamps[after]
    vx, vy = np.asarray(vx_mps)[after][1:], np.asarray(vy_mps)[after][1:]
    dt_s = np.diff(t) * 1e-9
    t_true = np.asarray(truth.stamp_ns, dtype=float)
    yaw = np.interp(0.5 * (t[:-1] + t[1:]), t_true, np.unwrap(truth.yaw_rad))
    c, s = np.cos(yaw), np.sin(yaw)
    moved = np.array([np.sum((c * vx - s * vy) * dt_s),
                      np.sum((s * vx + c * vy) * dt_s)])  # fmt: skip
    ends = t[[0, -1]]
    true_moved = np.array([np.diff(np.interp(ends, t_true, truth.x_m))[0],
                           np.diff(np.interp(ends, t_true, truth.y_m))[0]])  # fmt: skip
    return float(np.linalg.norm(moved - true_moved))


class _Fit(msgspec.Struct, frozen=True):
    rotation: np.ndarray
    rmse_m: float


class _Score(msgspec.Struct, frozen=True):
    return_error_m: float
    rmse_m: float


def _fit_se2(estimate: np.ndarray, truth: np.ndarray) -> _Fit:
    """Best rigid fit of (N, 2) ``estimate`` onto ``truth`` and its RMSE."""
    me, mt = estimate.mean(axis=0), truth.mean(axis=0)
    e, t = estimate - me, truth - mt
    h = e.T @ t
    angle = math.atan2(h[0, 1] - h[1, 0], h[0, 0] + h[1, 1])
    c, s = math.cos(angle), math.sin(angle)
    rotation = np.array([[c, -s], [s, c]])
    residual = e @ rotation.T - t
    rmse = float(np.sqrt(np.mean(np.sum(residual**2, axis=1))))
    return _Fit(rotation, rmse)


def _score(stamps: np.ndarray, xy: np.ndarray, truth: TruthPath) -> _Score:
    true_xy = np.column_stack(
        [np.interp(stamps, truth.stamp_ns, truth.x_m),
         np.interp(stamps, truth.stamp_ns, truth.y_m)]
    )  # fmt: skip
    fit = _fit_se2(xy, true_xy)
    moved = fit.rotation @ (xy[-1] - xy[0])
    true_moved = true_xy[-1] - true_xy[0]
    return _Score(float(np.linalg.norm(moved - true_moved)), fit.rmse_m)


def lab_loop_errors(
    truth_path: TruthPath,
    wheel_odom_msgs: Sequence[OdomMeasurement],
    imu_msgs: Sequence[ImuMeasurement],
    config: FusionConfig | None = None,
) -> LoopErrors:
    """Fuse a recorded loop and score it against the truth.

    Parameters
    ----------
    truth_path
        Where the robot really was, sampled finer than the messages.
    wheel_odom_msgs
        The wheel odometry (``odom/wheel``; its pose is the wheel-only
        estimate), ``sensor`` naming its input in ``config``.
    imu_msgs
        The phone IMU (``imu/phone``), likewise.
    config
        The filter's configuration; the shipped default (Appendix D) if
        ``None``.

    Messages are fed in stamp order, each at its own stamp.
    """
    ekf = Ekf(config or FusionConfig())
    messages: list[Measurement] = sorted(
        [*wheel_odom_msgs, *imu_msgs], key=lambda m: m.stamp_ns
    )
    fused_stamps = []
    fused_xy = []
    for message in messages:
        ekf.process(message)
        if ekf.initialized:
            state = ekf.state()
            fused_stamps.append(state.stamp_ns)
            fused_xy.append(state.position[0:2])
    wheel_stamps = np.array([m.stamp_ns for m in wheel_odom_msgs], dtype=float)
    wheel_xy = np.array([np.asarray(m.pose)[0:2] for m in wheel_odom_msgs])
    fused = _score(np.array(fused_stamps, dtype=float), np.array(fused_xy), truth_path)
    wheel = _score(wheel_stamps, wheel_xy, truth_path)
    return_fused, return_wheel = fused.return_error_m, wheel.return_error_m
    return LoopErrors(
        return_error_fused_m=return_fused,
        return_error_wheel_m=return_wheel,
        return_error_ratio=(
            return_fused / return_wheel if return_wheel > 0.0 else math.inf
        ),
        path_rmse_fused_m=fused.rmse_m,
        path_rmse_wheel_m=wheel.rmse_m,
        messages=len(messages),
    )
