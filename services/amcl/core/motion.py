"""Odometry motion models: amcl's ``omni`` (as-is, corrected) and textbook ``diff``."""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING

import numpy as np

from mecanav.se2 import Pose2, wrap_angle

if TYPE_CHECKING:
    from services.amcl.config import OdomConfig

MotionModel = Callable[
    [np.ndarray, Pose2, Pose2, "OdomConfig", np.random.Generator], np.ndarray
]


def _omni(
    particles: np.ndarray,
    old: Pose2,
    new: Pose2,
    cfg: OdomConfig,
    rng: np.random.Generator,
    *,
    corrected: bool,
) -> np.ndarray:
    dx, dy = new.x - old.x, new.y - old.y
    d_trans = float(np.hypot(dx, dy))
    d_rot = float(wrap_angle(new.yaw - old.yaw))
    a1, a2, a3, a4, a5 = cfg.alpha1, cfg.alpha2, cfg.alpha3, cfg.alpha4, cfg.alpha5
    sd_rot = a1 * d_rot**2 + a2 * d_trans**2
    sd_trans = a3 * d_trans**2 + a4 * d_rot**2
    sd_strafe = a4 * d_rot**2 + a5 * d_trans**2
    if corrected:
        sd_rot, sd_trans, sd_strafe = np.sqrt([sd_rot, sd_trans, sd_strafe])
    n = len(particles)
    trans = d_trans + sd_trans * rng.standard_normal(n)
    rot = d_rot + sd_rot * rng.standard_normal(n)
    strafe = sd_strafe * rng.standard_normal(n)
    bearing = np.arctan2(dy, dx) - old.yaw + particles[:, 2]
    c, s = np.cos(bearing), np.sin(bearing)
    out = np.empty_like(particles)
    out[:, 0] = particles[:, 0] + trans * c + strafe * s
    out[:, 1] = particles[:, 1] + trans * s - strafe * c
    out[:, 2] = wrap_angle(particles[:, 2] + rot)
    return out


def sample_omni(
    particles: np.ndarray,
    old: Pose2,
    new: Pose2,
    cfg: OdomConfig,
    rng: np.random.Generator,
) -> np.ndarray:
    """Move particles (N×3) by the odometry change ``old → new`` (odom frame).

    amcl's ``omni`` model, the one the seed ran: the translation ``δt = |Δxy|``
    is applied along the bearing of the motion relative to each particle's
    heading, with a sideways "strafe" error, and the rotation ``δr = Δyaw``:

        σ_rot    = α1·δr² + α2·δt²
        σ_trans  = α3·δt² + α4·δr²
        σ_strafe = α4·δr² + α5·δt²

    These are amcl's expressions used as standard deviations, as amcl's
    ``omni`` does (dimensionally a variance; ``omni_corrected`` takes the
    square root). The seed's alphas (0.25) were tuned against this form: its
    noise per 0.2 m step is 1 cm, where the corrected form gives 10 cm,
    more than amcl's sum-of-cubes likelihood can pull back in. One deliberate
    difference: amcl swaps α1 and α4 against their documented meaning; here
    α1..α4 mean what the ROS wiki and ``diff`` say (same numbers for the seed).
    """
    return _omni(particles, old, new, cfg, rng, corrected=False)


def sample_omni_corrected(
    particles: np.ndarray,
    old: Pose2,
    new: Pose2,
    cfg: OdomConfig,
    rng: np.random.Generator,
) -> np.ndarray:
    """:func:`sample_omni` with the expressions as variances (amcl's
    ``omni-corrected``): ``σ = sqrt(α·δ² + …)``."""
    return _omni(particles, old, new, cfg, rng, corrected=True)


def sample_diff(
    particles: np.ndarray,
    old: Pose2,
    new: Pose2,
    cfg: OdomConfig,
    rng: np.random.Generator,
) -> np.ndarray:
    """Move particles (N×3) with sample_motion_model_odometry.

    Probabilistic Robotics table 5.6: the change decomposes into a rotation
    ``δrot1`` toward the motion, a translation ``δtrans`` and a rotation
    ``δrot2``; each is perturbed with variance
    ``α1·δrot1² + α2·δtrans²``, ``α3·δtrans² + α4·(δrot1² + δrot2²)`` and
    ``α1·δrot2² + α2·δtrans²``. As amcl, ``δrot1`` is 0 for motions under
    1 cm (its bearing is noise) and the rotation noise of a backward move is
    scaled by its angle to the backward direction, not to the forward one.
    """
    dx, dy = new.x - old.x, new.y - old.y
    d_trans = float(np.hypot(dx, dy))
    rot1 = float(wrap_angle(np.arctan2(dy, dx) - old.yaw)) if d_trans >= 0.01 else 0.0
    rot2 = float(wrap_angle(new.yaw - old.yaw - rot1))
    rot1_n = min(abs(rot1), abs(float(wrap_angle(rot1 - np.pi))))
    rot2_n = min(abs(rot2), abs(float(wrap_angle(rot2 - np.pi))))
    a1, a2, a3, a4 = cfg.alpha1, cfg.alpha2, cfg.alpha3, cfg.alpha4
    n = len(particles)
    sd1 = np.sqrt(a1 * rot1_n**2 + a2 * d_trans**2)
    sdt = np.sqrt(a3 * d_trans**2 + a4 * (rot1_n**2 + rot2_n**2))
    sd2 = np.sqrt(a1 * rot2_n**2 + a2 * d_trans**2)
    r1 = rot1 - sd1 * rng.standard_normal(n)
    tr = d_trans - sdt * rng.standard_normal(n)
    r2 = rot2 - sd2 * rng.standard_normal(n)
    heading = particles[:, 2] + r1
    out = np.empty_like(particles)
    out[:, 0] = particles[:, 0] + tr * np.cos(heading)
    out[:, 1] = particles[:, 1] + tr * np.sin(heading)
    out[:, 2] = wrap_angle(heading + r2)
    return out


MOTION_MODELS: dict[str, MotionModel] = {
    "omni": sample_omni,
    "omni_corrected": sample_omni_corrected,
    "diff": sample_diff,
}
