"""Motion models: exact SE(2) for two_d_mode, robot_localization's 3D model otherwise.

Both keep velocity and acceleration in the body frame (``base_link``), as
robot_localization does (Moore & Stouch 2014, "A Generalized Extended Kalman
Filter Implementation for the Robot Operating System", §III-A; ``ekf.cpp``,
``Ekf::predict``), and treat body velocity and acceleration as constant
derivatives over one step: ``v' = v + a·Δt``, ``a' = a``, angular rates
constant.

robot_localization advances the pose with a first-order step,
``p' = p + R(ψ)·(v·Δt + ½·a·Δt²)``, which cuts the chord of every arc. For a
mecanum base turning while it drives that error grows with ``ω·Δt``, so in
two_d_mode :func:`planar_transition` integrates the body twist exactly on
SE(2); in 3D, :func:`spatial_transition` keeps robot_localization's model.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from mecanav.se2 import wrap_angle

# Below this |ω·Δt| the closed forms of the SE(2) integrals lose digits to
# cancellation, so their Taylor series (truncation error ~ (ω·Δt)⁴ ≈ 1e-8
# relative) is used instead. A numerical switch, not a tuning knob.
_SERIES_BELOW_RAD = 1e-2

_PLANAR_IDENTITY = np.eye(8)
_SPATIAL_IDENTITY = np.eye(15)


@dataclass(frozen=True, slots=True)
class Transition:
    """One prediction step: the propagated state and the Jacobian ∂f/∂x."""

    state: np.ndarray
    jacobian: np.ndarray


def planar_transition(state: np.ndarray, dt_s: float) -> Transition:
    """Propagate the 8-element planar state ``[x, y, ψ, vx, vy, ω, ax, ay]``.

    Parameters
    ----------
    state
        Pose (x, y [m] and yaw ψ [rad] in the world frame), body velocity
        (vx, vy [m/s], ω [rad/s]) and body acceleration (ax, ay [m/s²]).
    dt_s
        Step length [s], ≥ 0.

    Notes
    -----
    Derivation (complex notation: a planar vector (u, w) is u + i·w, and
    ``R(ψ)`` is multiplication by ``e^{iψ}``). With ω constant the heading is
    ``ψ + ω·t`` and the body velocity ``v + a·t``, so the world displacement
    over ``T = Δt`` is

        Δp = ∫₀ᵀ e^{i(ψ+ωt)} (v + a·t) dt = e^{iψ} (A·v + B·a),
        A = ∫₀ᵀ e^{iωt} dt,  B = ∫₀ᵀ t·e^{iωt} dt,  C = ∫₀ᵀ t²·e^{iωt} dt,

    with θ = ω·T:

        A = sinθ/ω + i(1 − cosθ)/ω
        B = [T·sinθ/ω − (1 − cosθ)/ω²] + i[−T·cosθ/ω + sinθ/ω²]
        C = [T²·sinθ/ω + 2T·cosθ/ω² − 2·sinθ/ω³]
            + i[−T²·cosθ/ω + 2T·sinθ/ω² − 2(1 − cosθ)/ω³]

    and their series for small θ (A ≈ T − ω²T³/6 + i(ωT²/2 − ω³T⁴/24),
    B ≈ T²/2 − ω²T⁴/8 + i(ωT³/3 − ω³T⁵/30),
    C ≈ T³/3 − ω²T⁵/10 + i(ωT⁴/4 − ω³T⁶/36)). With a = 0 this is the
    SE(2) exponential map: the exact SE(2) integration the seed's dead
    reckoning lacked (docs/thesis.md §Dead reckoning).

    The Jacobian follows from ∂e^{iψ}/∂ψ = i·e^{iψ}, ∂A/∂ω = i·B and
    ∂B/∂ω = i·C (differentiate under the integral):

        ∂Δp/∂ψ  = i·Δp                    → column (−Δy, Δx)
        ∂Δp/∂vx = e^{iψ}A,  ∂Δp/∂vy = i·e^{iψ}A
        ∂Δp/∂ω  = i·e^{iψ}(B·v + C·a)
        ∂Δp/∂ax = e^{iψ}B,  ∂Δp/∂ay = i·e^{iψ}B
        ∂ψ'/∂ω = T,  ∂v'/∂a = T,  all other entries those of the identity.
    """
    x, y, psi, vx, vy, w, ax, ay = state.tolist()
    t = dt_s
    theta = w * t
    if abs(theta) < _SERIES_BELOW_RAD:
        w2t2 = w * w * t * t
        a_ = complex(t * (1.0 - w2t2 / 6.0), w * t * t * (0.5 - w2t2 / 24.0))
        b_ = complex(t * t * (0.5 - w2t2 / 8.0), w * t**3 * (1.0 / 3.0 - w2t2 / 30.0))
        c_ = complex(t**3 * (1.0 / 3.0 - w2t2 / 10.0), w * t**4 * (0.25 - w2t2 / 36.0))
    else:
        sn, cs = math.sin(theta), math.cos(theta)
        w2, w3 = w * w, w * w * w
        a_ = complex(sn / w, (1.0 - cs) / w)
        b_ = complex(t * sn / w - (1.0 - cs) / w2, -t * cs / w + sn / w2)
        c_ = complex(
            t * t * sn / w + 2.0 * t * cs / w2 - 2.0 * sn / w3,
            -t * t * cs / w + 2.0 * t * sn / w2 - 2.0 * (1.0 - cs) / w3,
        )
    heading = complex(math.cos(psi), math.sin(psi))
    v = complex(vx, vy)
    a = complex(ax, ay)
    ha = heading * a_
    hb = heading * b_
    dp = ha * v + hb * a
    dp_dw = 1j * heading * (b_ * v + c_ * a)

    new_state = np.array(
        [
            x + dp.real,
            y + dp.imag,
            wrap_angle(psi + theta),
            vx + ax * t,
            vy + ay * t,
            w,
            ax,
            ay,
        ]
    )
    jacobian = _PLANAR_IDENTITY.copy()
    jacobian[_PLANAR_ROWS, _PLANAR_COLS] = (
        -dp.imag, ha.real, -ha.imag, dp_dw.real, hb.real, -hb.imag,
        dp.real, ha.imag, ha.real, dp_dw.imag, hb.imag, hb.real,
        t, t, t,
    )  # fmt: skip
    return Transition(state=new_state, jacobian=jacobian)


_PLANAR_ROWS = np.array([0] * 6 + [1] * 6 + [2, 3, 4])
_PLANAR_COLS = np.array([2, 3, 4, 5, 6, 7] * 2 + [5, 6, 7])


def spatial_transition(state: np.ndarray, dt_s: float) -> Transition:
    """Propagate the full 15-element state with robot_localization's 3D model.

    Parameters
    ----------
    state
        robot_localization order (see :class:`~.layout.S`); velocities and
        accelerations in the body frame.
    dt_s
        Step length [s], ≥ 0.

    Notes
    -----
    Model (``ekf.cpp``, ``Ekf::predict``; Moore & Stouch 2014, eq. 2-3), with
    R = Rz(ψ)Ry(θ)Rx(φ) and u = v·T + ½·a·T²:

        p'   = p + R·u
        rpy' = rpy + E(φ, θ)·ω·T,  E = [[1, sφ·tθ, cφ·tθ],
                                        [0, cφ,    −sφ  ],
                                        [0, sφ/cθ, cφ/cθ]]
        v' = v + a·T,  ω' = ω,  a' = a

    Jacobian: ∂p'/∂v = R·T, ∂p'/∂a = R·T²/2, ∂rpy'/∂ω = E·T, ∂v'/∂a = I·T;
    ∂p'/∂φ = Rz·Ry·(dRx/dφ)·u, ∂p'/∂θ = Rz·(dRy/dθ)·Rx·u,
    ∂p'/∂ψ = (dRz/dψ)·Ry·Rx·u; and ∂rpy'/∂(φ, θ) = I + T·∂(E·ω)/∂(φ, θ):

        ∂φ̇/∂φ = (cφ·ωy − sφ·ωz)·tθ     ∂φ̇/∂θ = (sφ·ωy + cφ·ωz)/cθ²
        ∂θ̇/∂φ = −sφ·ωy − cφ·ωz         ∂θ̇/∂θ = 0
        ∂ψ̇/∂φ = (cφ·ωy − sφ·ωz)/cθ     ∂ψ̇/∂θ = (sφ·ωy + cφ·ωz)·sθ/cθ²

    ``ekf.cpp`` writes ∂ψ̇/∂θ with a minus on its ωz term; the derivative of
    cφ/cθ is +cφ·sθ/cθ², which the finite-difference test confirms.
    """
    s = state
    roll, pitch, yaw = float(s[3]), float(s[4]), float(s[5])
    v, omega, acc = s[6:9], s[9:12], s[12:15]
    wy, wz = float(omega[1]), float(omega[2])
    t = dt_s
    sr, cr = math.sin(roll), math.cos(roll)
    sp, cp = math.sin(pitch), math.cos(pitch)
    sy, cy = math.sin(yaw), math.cos(yaw)
    tp = sp / cp

    rx = np.array([[1.0, 0.0, 0.0], [0.0, cr, -sr], [0.0, sr, cr]])
    ry = np.array([[cp, 0.0, sp], [0.0, 1.0, 0.0], [-sp, 0.0, cp]])
    rz = np.array([[cy, -sy, 0.0], [sy, cy, 0.0], [0.0, 0.0, 1.0]])
    drx = np.array([[0.0, 0.0, 0.0], [0.0, -sr, -cr], [0.0, cr, -sr]])
    dry = np.array([[-sp, 0.0, cp], [0.0, 0.0, 0.0], [-cp, 0.0, -sp]])
    drz = np.array([[-sy, -cy, 0.0], [cy, -sy, 0.0], [0.0, 0.0, 0.0]])
    rot = rz @ ry @ rx
    euler = np.array([[1.0, sr * tp, cr * tp], [0.0, cr, -sr], [0.0, sr / cp, cr / cp]])
    u = v * t + 0.5 * acc * t * t

    new_state = s.copy()
    new_state[0:3] = s[0:3] + rot @ u
    new_state[3:6] = s[3:6] + euler @ omega * t
    new_state[6:9] = v + acc * t
    for k in (3, 4, 5):
        new_state[k] = wrap_angle(float(new_state[k]))

    f = _SPATIAL_IDENTITY.copy()
    f[0:3, 3] = rz @ ry @ drx @ u
    f[0:3, 4] = rz @ dry @ rx @ u
    f[0:3, 5] = drz @ ry @ rx @ u
    f[0:3, 6:9] = rot * t
    f[0:3, 12:15] = rot * (0.5 * t * t)
    c2 = cp * cp
    f[3, 3] += (cr * wy - sr * wz) * tp * t
    f[3, 4] = (sr * wy + cr * wz) / c2 * t
    f[4, 3] = (-sr * wy - cr * wz) * t
    f[5, 3] = (cr * wy - sr * wz) / cp * t
    f[5, 4] = (sr * wy + cr * wz) * sp / c2 * t
    f[3:6, 9:12] = euler * t
    f[6, 12] = f[7, 13] = f[8, 14] = t
    return Transition(state=new_state, jacobian=f)
