"""The terminal teleop's keys, as ROS's teleop_twist_keyboard lays them out."""

from __future__ import annotations

import pytest

from mecanav.robot import Limits
from mecanav.tools.teleop import KeyState, press

LIMITS = Limits()


def twist_after(*keys: str, state: KeyState | None = None):
    state = state or KeyState()
    for key in keys:
        state = press(state, key, LIMITS)
    t = state.twist()
    return t.linear.x, t.linear.y, t.angular.z


@pytest.mark.parametrize(
    ("key", "expected"),
    [
        ("i", (0.5, 0.0, 0.0)),
        ("u", (0.5, 0.0, 1.0)),
        ("o", (0.5, 0.0, -1.0)),
        ("j", (0.0, 0.0, 1.0)),
        ("l", (0.0, 0.0, -1.0)),
        (",", (-0.5, 0.0, 0.0)),
        ("m", (-0.5, 0.0, -1.0)),
        (".", (-0.5, 0.0, 1.0)),  # as in teleop_twist_keyboard
    ],
)
def test_the_lower_case_keys_drive_and_turn(key, expected):
    assert twist_after(key) == pytest.approx(expected)


@pytest.mark.parametrize(
    ("key", "expected"),
    [
        ("I", (0.5, 0.0, 0.0)),
        ("U", (0.5, 0.5, 0.0)),
        ("O", (0.5, -0.5, 0.0)),
        ("J", (0.0, 0.5, 0.0)),
        ("L", (0.0, -0.5, 0.0)),
        ("<", (-0.5, 0.0, 0.0)),
        ("M", (-0.5, 0.5, 0.0)),
        (">", (-0.5, -0.5, 0.0)),
    ],
)
def test_shift_keys_strafe_without_turning(key, expected):
    assert twist_after(key) == pytest.approx(expected)


def test_q_and_z_scale_both_speeds_and_keep_the_direction():
    assert twist_after("u", "z") == pytest.approx((0.45, 0.0, 0.9))
    assert twist_after("u", "z", "q") == pytest.approx((0.495, 0.0, 0.99))


def test_w_x_scale_only_linear_and_e_c_only_angular():
    assert twist_after("u", "x") == pytest.approx((0.45, 0.0, 1.0))
    assert twist_after("u", "c") == pytest.approx((0.5, 0.0, 0.9))
    assert twist_after("u", "w", "e") == pytest.approx((0.55, 0.0, 1.0))  # turn clamped


def test_speed_steps_stop_at_the_robots_limits():
    state = KeyState()
    for _ in range(30):
        state = press(state, "q", LIMITS)
    assert state.speed_mps == pytest.approx(LIMITS.max_vel_x)
    assert state.turn_radps == pytest.approx(LIMITS.max_vel_theta)


@pytest.mark.parametrize("key", ["k", " ", "a", "\x1b", "t", "1"])
def test_any_other_key_stops(key):
    assert twist_after("U", key) == (0.0, 0.0, 0.0)
