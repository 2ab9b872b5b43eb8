"""The sweep-to-keyframe matcher: closed-form moves of synthetic rooms.

A sweep of a polygon room cast from a known pose, then from that pose moved
by a known SE(2) step: the pose the matcher reports is the chain's anchor
composed with the step.
"""

from __future__ import annotations

import math

import numpy as np
from scan_builders import CORRIDOR, ROOM, sweep

from mecanav.se2 import between, compose
from services.fusion.config import ScanMatcherConfig
from services.fusion.core.scan_odometry import (
    BodyTwist,
    MatchStatus,
    ScanOdometry,
    Sweep,
)

STEP_NS = 100_000_000  # 0.1 s between sweeps
MM = 1e-3
TWENTIETH_DEGREE = math.radians(0.05)
# Where the filter says the base is when a chain starts: far from the room's
# own frame, so a pose that ignored it could not pass.
ANCHOR = np.array([10.0, -3.0, 1.0])


def _matcher(**overrides) -> ScanOdometry:
    return ScanOdometry(ScanMatcherConfig(**overrides))


def _anchor(pose: np.ndarray):
    return lambda stamp_ns: pose


def _never(stamp_ns: int) -> np.ndarray:
    raise AssertionError("a running chain asked for a new anchor")


def _close(got: np.ndarray, want: np.ndarray, keyframes: int = 0) -> None:
    """Within 1.5 mm and 0.05°, and 0.5 mm and 0.02° more for each keyframe
    replaced on the way: lines fitted near a room's corners lean a little
    (what averaging the keyframe's own noise over twelve neighbours costs)."""
    error = between(want, got)
    assert math.hypot(error[0], error[1]) < (1.5 + 0.5 * keyframes) * MM, error
    assert abs(error[2]) < TWENTIETH_DEGREE + math.radians(0.02) * keyframes, error


def test_a_room_moved_by_a_known_step_is_the_anchor_composed_with_it():
    """From (1.2, 0.8, 0.2 rad) a step of (6 cm, −4 cm, 0.05 rad) with no
    prior: the pose is the anchor ∘ step to < 1.5 mm and 0.05°."""
    matcher = _matcher()
    start = np.array([1.2, 0.8, 0.2])
    step = np.array([0.06, -0.04, 0.05])
    first = matcher.match(sweep(ROOM, start, 0), BodyTwist(), _anchor(ANCHOR))
    assert first.status is MatchStatus.CHAIN_START and first.new_keyframe
    np.testing.assert_array_equal(first.pose, ANCHOR)
    assert np.isnan(first.covariance).all() and not first.ok
    moved = sweep(ROOM, compose(start, step), STEP_NS)
    match = matcher.match(moved, BodyTwist(), _never)
    assert match.ok and not match.degenerate and not match.new_keyframe
    assert match.stamp_ns == STEP_NS
    _close(match.pose, compose(ANCHOR, step))
    assert match.rms_m < 5 * MM and match.inlier_fraction > 0.9
    variances = np.diag(match.covariance)
    assert np.all(variances > 0) and np.all(variances < 1e-4)


def test_the_keyframe_is_replaced_and_the_chain_covariance_grows():
    """Twelve steps of 8 cm and 0.04 rad: the keyframe is replaced once the
    motion from it passes 0.3 m (every fourth step), each pose is the anchor
    composed with the path so far (to 1.5 mm, 0.5 mm more a keyframe), and
    the covariance grows from replacement to replacement, as the chain's
    error does."""
    matcher = _matcher(keyframe_distance_m=0.3)
    step = np.array([0.08, 0.0, 0.04])
    pose = np.array([0.8, 0.6, 0.0])
    matcher.match(sweep(ROOM, pose, 0), BodyTwist(), _anchor(ANCHOR))
    truth, replaced, spread = ANCHOR.copy(), [], []
    prior = BodyTwist(vx_m_s=0.8, vyaw_rad_s=0.4)
    for k in range(1, 13):
        pose, truth = compose(pose, step), compose(truth, step)
        match = matcher.match(sweep(ROOM, pose, k * STEP_NS), prior, _never)
        assert match.ok
        _close(match.pose, truth, keyframes=sum(replaced))
        replaced.append(match.new_keyframe)
        spread.append(np.trace(match.covariance))
    assert replaced == [False, False, False, True] * 3
    at_replacements = spread[3::4]
    assert at_replacements == sorted(at_replacements)
    assert at_replacements[-1] > 2 * at_replacements[0]


def test_a_corridor_is_degenerate_along_its_axis_and_ends_the_chain():
    """Two long parallel walls fix y and the heading but not x: the match
    says so, its x variance is orders of magnitude above y's and yaw's, y
    and the heading are recovered, and the next sweep starts a new chain at
    the filter's estimate (the keyframe's x would be the prior's guess)."""
    matcher = _matcher()
    start = np.array([0.0, 0.7, 0.0])
    step = np.array([0.05, 0.02, 0.01])
    matcher.match(sweep(CORRIDOR, start, 0), BodyTwist(), _anchor(ANCHOR))
    restarted = np.array([20.0, 4.0, 0.5])
    moved = sweep(CORRIDOR, compose(start, step), STEP_NS)
    match = matcher.match(moved, BodyTwist(), _anchor(restarted))
    assert match.ok and match.degenerate and match.new_keyframe
    # Along the corridor: x in the anchor's frame, turned by its yaw.
    axis = np.array([math.cos(ANCHOR[2]), math.sin(ANCHOR[2])])
    along = axis @ match.covariance[:2, :2] @ axis
    assert along > 1e4 * match.covariance[2, 2] and along > 0.1
    got = between(ANCHOR, match.pose)
    assert abs(got[1] - step[1]) < 2 * MM
    assert abs(got[2] - step[2]) < TWENTIETH_DEGREE
    again = matcher.match(
        sweep(CORRIDOR, compose(compose(start, step), step), 2 * STEP_NS),
        BodyTwist(),
        _anchor(ANCHOR),
    )
    got = between(restarted, again.pose)
    assert again.ok and abs(got[1] - step[1]) < 2 * MM
    assert abs(got[2] - step[2]) < TWENTIETH_DEGREE


def test_empty_and_short_sweeps_are_no_match_and_keep_the_chain():
    matcher = _matcher()
    start = np.array([1.5, 1.5, 0.0])
    matcher.match(sweep(ROOM, start, 0), BodyTwist(), _anchor(ANCHOR))
    for points in (np.empty((0, 2)), np.zeros((12, 2))):
        result = matcher.match(
            Sweep(stamp_ns=STEP_NS, points=points), BodyTwist(), _never
        )
        assert result.status is MatchStatus.TOO_FEW_POINTS and not result.ok
        assert np.isnan(result.pose).all() and np.isnan(result.covariance).all()
    step = np.array([0.03, 0.0, 0.0])
    later = matcher.match(
        sweep(ROOM, compose(start, step), 2 * STEP_NS), BodyTwist(), _never
    )
    assert later.ok
    _close(later.pose, compose(ANCHOR, step))


def test_garbage_is_no_match_and_the_next_chain_starts_at_the_filter():
    """Random ranges cannot be aligned to the room: no pose comes out, the
    chain restarts at the anchor with the garbage as its keyframe; a stamp
    not after it is a bad interval (another start); real sweeps match
    again from there."""
    rng = np.random.default_rng(0)
    matcher = _matcher()
    matcher.match(sweep(ROOM, (1.5, 1.5, 0.0), 0), BodyTwist(), _anchor(ANCHOR))
    angles = rng.uniform(0, 2 * math.pi, 360)
    ranges = rng.uniform(0.2, 8.0, 360)
    garbage = Sweep(
        stamp_ns=STEP_NS,
        points=np.column_stack([ranges * np.cos(angles), ranges * np.sin(angles)]),
    )
    second = np.array([-4.0, 2.0, -0.3])
    result = matcher.match(garbage, BodyTwist(), _anchor(second))
    assert result.status in (MatchStatus.POOR_FIT, MatchStatus.NOT_CONVERGED)
    assert result.new_keyframe and not result.ok
    np.testing.assert_array_equal(result.pose, second)
    third = np.array([3.0, 3.0, 0.7])
    stale = matcher.match(
        sweep(ROOM, (1.5, 1.5, 0.0), STEP_NS), BodyTwist(), _anchor(third)
    )
    assert stale.status is MatchStatus.BAD_INTERVAL
    step = np.array([0.02, 0.0, 0.0])
    again = matcher.match(
        sweep(ROOM, compose(np.array([1.5, 1.5, 0.0]), step), 2 * STEP_NS),
        BodyTwist(),
        _never,
    )
    assert again.ok
    _close(again.pose, compose(third, step))


def test_with_a_known_period_jittered_stamps_land_on_whole_periods():
    """Revolutions 0.1 s apart whose stamps came 40 ms late, then one that
    repeats that stamp (a stalled clock), then one two periods on (a lost
    revolution): each sweep is put a whole number of periods after the last,
    moved 2 % of the way to its stamp, and matched where the base was."""
    matcher = _matcher()
    start = np.array([1.5, 1.2, 0.0])
    matcher.match(sweep(ROOM, start, 0, period_s=0.1), BodyTwist(), _anchor(ANCHOR))
    # 100 + 2 % of 40; 200.8 − 2 % of 60.8; 399.584 + 2 % of 0.416 (ms).
    expected = [100_800_000, 199_584_000, 399_592_320]
    for raw_ns, revolutions, want_ns in zip(
        [140_000_000, 140_000_000, 400_000_000], [1, 2, 4], expected, strict=True
    ):
        step = np.array([0.02 * revolutions, 0.0, 0.0])
        match = matcher.match(
            sweep(ROOM, compose(start, step), raw_ns, period_s=0.1),
            BodyTwist(vx_m_s=0.2),
            _never,
        )
        assert match.ok and match.stamp_ns == want_ns
        _close(match.pose, compose(ANCHOR, step))
