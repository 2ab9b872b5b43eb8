"""The whole filter on the synthetic lab: tracking, global localization, kidnap.

Probabilistic Robotics tables 8.2-8.4 (MCL, augmented MCL, KLD sampling).
"""

from __future__ import annotations

import math

import msgspec
import numpy as np
import pytest

from harness.amcl import scenario as sc
from mecanav.se2 import Pose2
from services.amcl.config import AmclConfig, InitialPose
from services.amcl.core import Amcl, PoseError


def with_pose(pose, std_m=0.1, std_rad=0.05, **filter_kw) -> AmclConfig:
    cfg = AmclConfig(
        use_initial_pose=True,
        initial_pose=InitialPose(
            x=float(pose[0]),
            y=float(pose[1]),
            yaw=float(pose[2]),
            std_x_m=std_m,
            std_y_m=std_m,
            std_yaw_rad=std_rad,
        ),
    )
    if filter_kw:
        cfg = msgspec.structs.replace(
            cfg, filter=msgspec.structs.replace(cfg.filter, **filter_kw)
        )
    return cfg


def test_tracking_in_a_synthetic_room_converges_and_follows_within_a_few_cm(lab, mount):
    rng = np.random.default_rng(0)
    truth = sc.drive(sc.LAB_LOOP, 20.0)
    tour = sc.simulate(lab, truth, mount, rng)
    start = truth[0] + [0.15, -0.1, 0.08]
    track = sc.run(Amcl(with_pose(start, 0.25, 0.15), lab, mount, rng), tour)
    first = int(np.argmax(track.converged))
    assert track.converged.any() and tour.travel_m[first] < 2.0
    err = sc.errors(track, tour)
    assert err.xy_m[first:].mean() < 0.04
    assert err.xy_m[first:].max() < 0.10
    assert np.degrees(err.yaw_rad[first:].mean()) < 1.5
    assert track.converged[first:].mean() > 0.95


def test_kld_sampling_shrinks_the_set_when_particles_concentrate(lab, mount):
    rng = np.random.default_rng(1)
    truth = sc.drive(sc.LAB_LOOP, 4.0)
    tour = sc.simulate(lab, truth, mount, rng)
    amcl = Amcl(with_pose(truth[0], 0.5, 0.3), lab, mount, rng)
    assert len(amcl.particles().poses) == 2000
    track = sc.run(amcl, tour)
    assert track.particle_count[-1] < 1000


def test_weights_are_normalised_after_every_update(lab, mount):
    rng = np.random.default_rng(2)
    truth = sc.drive(sc.LAB_LOOP, 3.0)
    tour = sc.simulate(lab, truth, mount, rng)
    amcl = Amcl(with_pose(truth[0], resample_interval=3), lab, mount, rng)
    sums = []
    for i in range(len(truth)):
        if amcl.update(Pose2.from_array(tour.odom[i]), tour.scan(i)) is not None:
            cloud = amcl.particles()
            sums.append(cloud.weights.sum())
            assert (cloud.weights >= 0).all()
    assert len(sums) > 5
    np.testing.assert_allclose(sums, 1.0, rtol=1e-9)


def test_updates_are_gated_by_update_min_d_and_update_min_a(lab, mount):
    rng = np.random.default_rng(3)
    truth = sc.drive(sc.LAB_LOOP, 1.0)
    tour = sc.simulate(lab, truth, mount, rng)
    amcl = Amcl(with_pose(truth[0]), lab, mount, rng)
    scan = tour.scan(0)
    assert amcl.update(Pose2(), scan) is not None  # the first scan always runs
    assert amcl.update(Pose2(x=0.15, y=-0.15, yaw=0.15), scan) is None
    assert amcl.update(Pose2(x=0.21), scan) is not None  # |dx| > 0.2 m
    # The reference is now x = 0.21: 0.19 m sideways and 0.19 rad stay gated.
    assert amcl.update(Pose2(x=0.21, y=0.19, yaw=0.19), scan) is None
    assert amcl.update(Pose2(x=0.21, yaw=-0.21), scan) is not None  # |dyaw| > 0.2


def test_global_localization_converges_in_a_non_symmetric_room(lab, mount):
    rng = np.random.default_rng(4)
    truth = sc.drive(sc.LAB_LOOP, 6.0, start_m=9.0)
    tour = sc.simulate(lab, truth, mount, rng)
    amcl = Amcl(AmclConfig(), lab, mount, rng)
    assert len(amcl.particles().poses) == AmclConfig().filter.global_particles
    track = sc.run(amcl, tour)
    err = sc.errors(track, tour)
    assert track.converged.any()
    assert tour.travel_m[np.argmax(track.converged)] < 5.0
    assert not (track.converged & (err.xy_m > 0.5)).any()  # never confidently wrong
    assert err.xy_m[-1] < 0.1


def test_not_converged_right_after_global_initialisation(lab, mount):
    rng = np.random.default_rng(5)
    truth = sc.drive(sc.LAB_LOOP, 0.5)
    tour = sc.simulate(lab, truth, mount, rng)
    amcl = Amcl(AmclConfig(), lab, mount, rng)
    est = amcl.update(Pose2.from_array(tour.odom[0]), tour.scan(0))
    # Even if one scan singles out a pose, "converged" needs min_updates in a row.
    assert est is not None and not est.converged


def kidnap_recovery_m(lab, mount, **filter_kw) -> float:
    """Travel after a kidnap until converged within 0.3 m of the truth."""
    rng = np.random.default_rng(6)
    before = sc.drive(sc.LAB_LOOP, 4.0)
    after = sc.drive(sc.LAB_LOOP, 12.0, start_m=13.0)
    truth = np.vstack([before, after])
    k = len(before)
    tour = sc.simulate(lab, truth, mount, rng, kidnap_at=k)
    track = sc.run(Amcl(with_pose(truth[0], **filter_kw), lab, mount, rng), tour)
    err = sc.errors(track, tour)
    assert track.converged[k - 1] and err.xy_m[k - 1] < 0.1
    assert err.xy_m[k] > 1.0 and not track.converged[k]  # the flag drops at once
    assert not (track.converged & (err.xy_m > 0.5)).any()  # never confidently wrong
    ok = np.flatnonzero(track.converged[k:] & (err.xy_m[k:] < 0.3))
    return float(tour.travel_m[k + ok[0]] - tour.travel_m[k]) if ok.size else math.inf


def test_kidnapped_robot_recovers_with_augmented_mcl(lab, mount):
    assert kidnap_recovery_m(lab, mount) < 7.0  # the issue asks for 15 m


def test_without_random_particles_a_kidnapped_robot_stays_lost_longer(lab, mount):
    # alpha_slow = alpha_fast = 0 keeps w_fast = w_slow: nothing is injected,
    # and only the lost cluster's own drift can stumble on the truth.
    with_recovery = kidnap_recovery_m(lab, mount)
    without = kidnap_recovery_m(
        lab, mount, recovery_alpha_slow=0.0, recovery_alpha_fast=0.0
    )
    assert without > with_recovery + 2.0


def test_same_seed_gives_the_same_result(lab, mount):
    truth = sc.drive(sc.LAB_LOOP, 3.0)
    tour = sc.simulate(lab, truth, mount, np.random.default_rng(7))

    def once():
        amcl = Amcl(AmclConfig(), lab, mount, np.random.default_rng(8))
        return sc.run(amcl, tour), amcl.particles()

    (t1, c1), (t2, c2) = once(), once()
    np.testing.assert_array_equal(t1.pose, t2.pose)
    np.testing.assert_array_equal(c1.poses, c2.poses)
    np.testing.assert_array_equal(c1.weights, c2.weights)


def test_initial_pose_reinitialises_around_the_given_pose(lab, mount):
    rng = np.random.default_rng(9)
    amcl = Amcl(AmclConfig(), lab, mount, rng)
    amcl.initialise_pose(Pose2(x=2.0, y=3.0, yaw=3.1), np.diag([0.01, 0.04, 0.0025]))
    p = amcl.particles().poses
    assert len(p) == 2000
    assert p[:, 0].mean() == pytest.approx(2.0, abs=0.01)
    assert p[:, 1].std() == pytest.approx(0.2, rel=0.1)
    yaw = np.arctan2(np.sin(p[:, 2]).mean(), np.cos(p[:, 2]).mean())
    assert abs(math.remainder(yaw - 3.1, 2 * math.pi)) < 0.01
    assert p[:, 2].max() < math.pi  # wrapped


@pytest.mark.parametrize(
    "cov",
    [
        np.eye(2),
        np.diag([1.0, 1.0, -1.0]),
        np.array([[1, 2, 0], [0, 1, 0], [0, 0, 1.0]]),
    ],
)
def test_an_unusable_initial_covariance_fails(lab, mount, cov):
    amcl = Amcl(AmclConfig(), lab, mount, np.random.default_rng(0))
    with pytest.raises(PoseError, match="initial covariance"):
        amcl.initialise_pose(Pose2(x=1.0, y=1.0), cov)


def test_map_to_odom_maps_the_odometry_pose_onto_the_estimate(lab, mount):
    rng = np.random.default_rng(10)
    truth = sc.drive(sc.LAB_LOOP, 1.0)
    tour = sc.simulate(lab, truth, mount, rng)
    amcl = Amcl(with_pose(truth[0]), lab, mount, rng)
    odom = Pose2(x=5.0, y=-3.0, yaw=1.0)
    est = amcl.update(odom, tour.scan(0))
    back = est.map_to_odom().compose(odom)
    np.testing.assert_allclose(back.as_array(), est.pose.as_array(), atol=1e-12)


def corridor_global_run(mount, **convergence_kw):
    """A global start in the look-alike corridor, from x = 19 m facing west."""
    grid = sc.corridor_map().grid()
    rng = np.random.default_rng(1010)
    truth = sc.drive(sc.CORRIDOR_LOOP, 8.0, start_m=18.0)
    tour = sc.simulate(grid, truth, mount, rng)
    cfg = AmclConfig()
    cfg = msgspec.structs.replace(
        cfg,
        convergence=msgspec.structs.replace(cfg.convergence, **convergence_kw),
    )
    track = sc.run(Amcl(cfg, grid, mount, rng), tour)
    return track, sc.errors(track, tour)


def test_in_a_look_alike_corridor_one_search_can_be_confidently_wrong(mount):
    # Without the replay and rival checks this run converges on the
    # corridor's other end, rotated by 180°, and says so: what they are for.
    track, err = corridor_global_run(mount, replays=0, rivals=False)
    assert (track.converged & (err.xy_m > 0.5)).any()


def test_the_rival_check_alone_keeps_the_look_alike_corridor_from_fooling_it(mount):
    track, err = corridor_global_run(mount, replays=0)
    assert not (track.converged & (err.xy_m > 0.5)).any()
    assert (track.state == "ambiguous").any()  # the other end was seen
    assert track.converged.any() and err.xy_m[-1] < 0.1


def test_replay_check_keeps_the_look_alike_corridor_from_fooling_the_filter(mount):
    track, err = corridor_global_run(mount)
    assert not (track.converged & (err.xy_m > 0.5)).any()
    assert track.converged.any() and err.xy_m[-1] < 0.1


def test_unmapped_chairs_neither_break_tracking_nor_the_convergence_flag(lab, mount):
    world = sc.cluttered(sc.lab_map(), sc.LAB_CHAIRS)
    truth_grid = world.grid()
    rng = np.random.default_rng(12)
    truth = sc.drive(sc.LAB_LOOP, 15.0)
    tour = sc.simulate(truth_grid, truth, mount, rng)  # the filter keeps `lab`
    track = sc.run(Amcl(with_pose(truth[0]), lab, mount, rng), tour)
    err = sc.errors(track, tour)
    assert err.xy_m.mean() < 0.05
    assert track.converged.mean() > 0.7


def test_a_wrong_initial_pose_is_noticed_as_lost_and_a_global_search_recovers(
    lab, mount
):
    # An operator's misplaced click: 2 m to the robot's left and 90° off.
    rng = np.random.default_rng(21)
    truth = sc.drive(sc.LAB_LOOP, 20.0)
    tour = sc.simulate(lab, truth, mount, rng)
    side = truth[0, 2] + math.pi / 2
    click = truth[0] + [2 * math.cos(side), 2 * math.sin(side), math.pi / 2]
    track = sc.run(Amcl(with_pose(click, 0.25, 0.15), lab, mount, rng), tour)
    err = sc.errors(track, tour)
    assert not (track.converged & (err.xy_m > 0.5)).any()
    lost = np.flatnonzero(track.state == "lost")
    assert lost.size and tour.travel_m[lost[0]] < 3.0
    back = np.flatnonzero(track.converged & (err.xy_m < 0.1))
    assert back.size and back[0] > lost[0]
    assert tour.travel_m[back[0]] < 12.0
    # "lost" holds from the moment it is noticed until the search converges.
    assert (track.state[lost[0] : back[0]] != "converged").all()
    assert track.converged[back[0] :].mean() > 0.95


@pytest.mark.parametrize("index", [5, 9])
def test_a_wrong_initial_pose_that_fits_well_is_not_taken_for_converged(
    lab, mount, index
):
    # Clicks that land where the walls fit nearly as well as at the truth
    # (the bench's wrong-pose seeds 5 and 9): the filter converged there
    # before another place was checked against the stored scans.
    rng = np.random.default_rng(4000 + index)
    loop = sum(np.hypot(*np.diff(sc.LAB_LOOP, axis=0, append=sc.LAB_LOOP[:1]).T))
    truth = sc.drive(sc.LAB_LOOP, 20.0, start_m=loop * index / 10)
    tour = sc.simulate(lab, truth, mount, rng)
    click = sc.misplaced_click(lab, truth[0])
    track = sc.run(Amcl(with_pose(click, 0.25, 0.15), lab, mount, rng), tour)
    err = sc.errors(track, tour)
    assert not (track.converged & (err.xy_m > 0.5)).any()
    back = np.flatnonzero(track.converged & (err.xy_m < 0.3))
    assert back.size and tour.travel_m[back[0]] < 10.0
    assert track.converged[back[0] :].mean() > 0.95


def symmetric_global_run(mount, seed: int, **filter_kw):
    grid = sc.symmetric_map().grid()
    rng = np.random.default_rng(seed)
    truth = sc.drive(sc.SYMMETRIC_LOOP, 12.0, start_m=2.3 * seed)
    tour = sc.simulate(grid, truth, mount, rng)
    cfg = with_pose(truth[0], **filter_kw)
    cfg = msgspec.structs.replace(cfg, use_initial_pose=False)
    amcl = Amcl(cfg, grid, mount, rng)
    return amcl, sc.run(amcl, tour), tour


@pytest.mark.parametrize("seed", [1, 5, 7])
def test_in_a_symmetric_room_a_global_search_says_ambiguous_and_never_converges(
    mount, seed
):
    amcl, track, tour = symmetric_global_run(mount, seed)
    assert not track.converged.any()
    assert (track.state[-20:] == "ambiguous").all()
    hypotheses = amcl.estimate.hypotheses
    assert len(hypotheses) == 2
    assert sum(h.weight for h in hypotheses) > 0.9
    truth, twin = tour.truth[-1], sc.symmetric_twin(tour.truth[-1])
    for place in (truth, twin):  # one hypothesis on each
        assert (
            min(np.hypot(h.mean.x - place[0], h.mean.y - place[1]) for h in hypotheses)
            < 0.2
        )


def test_a_global_search_keeps_a_tenth_of_its_particles_effective(mount):
    # Adaptive tempering: from a sparse uniform set the full likelihood
    # would leave one or two particles with all the weight.
    amcl, _, tour = symmetric_global_run(mount, 1)
    amcl.initialise_global()
    est = amcl.update(Pose2.from_array(tour.odom[0]), tour.scan(0))
    n = AmclConfig().filter.global_particles
    assert est.effective_count >= 0.1 * n
    amcl, _, tour = symmetric_global_run(mount, 1, search_effective_fraction=0.0)
    amcl.initialise_global()
    est = amcl.update(Pose2.from_array(tour.odom[0]), tour.scan(0))
    assert est.effective_count < 0.01 * n


def test_in_a_symmetric_room_an_initial_pose_says_which_half(mount):
    # What the scans cannot tell, the operator's pose can: tracking from a
    # given pose checks it against the map, not against its twin.
    grid = sc.symmetric_map().grid()
    rng = np.random.default_rng(3)
    truth = sc.drive(sc.SYMMETRIC_LOOP, 8.0)
    tour = sc.simulate(grid, truth, mount, rng)
    start = truth[0] + [0.2, -0.15, 0.1]
    track = sc.run(Amcl(with_pose(start, 0.25, 0.15), grid, mount, rng), tour)
    err = sc.errors(track, tour)
    first = int(np.argmax(track.converged))
    assert track.converged.any() and tour.travel_m[first] < 2.0
    assert err.xy_m[first:].max() < 0.1


def test_at_rest_a_scan_that_stops_fitting_drops_converged_and_a_fit_restores_it(
    lab, mount
):
    # One scan that sees through the walls (a door left open, a glitch):
    # then the room again, and nothing else changed.
    rng = np.random.default_rng(31)
    truth = sc.drive(sc.LAB_LOOP, 3.0)
    tour = sc.simulate(lab, truth, mount, rng)
    amcl = Amcl(with_pose(truth[0], 0.1, 0.05), lab, mount, rng)
    sc.run(amcl, tour)
    assert amcl.estimate.converged
    odom, scan = Pose2.from_array(tour.odom[-1]), tour.scan(len(truth) - 1)
    through = sc.Scan(
        ranges_m=scan.ranges_m + 1.0,
        angles_rad=scan.angles_rad,
        range_min_m=scan.range_min_m,
        range_max_m=scan.range_max_m,
    )
    assert amcl.update(odom, through) is None  # at rest: no filter update
    assert amcl.estimate.state == "localizing" and amcl.estimate.hit_fraction < 0.5
    assert amcl.update(odom, scan) is None
    assert amcl.estimate.converged and amcl.estimate.hit_fraction > 0.9


def test_at_rest_a_given_pose_converges_and_a_wrong_one_never_does(lab, mount):
    # No-motion updates: 40 scans (about 6 s) of a robot that does not move.
    rng = np.random.default_rng(41)
    truth = np.repeat(sc.drive(sc.LAB_LOOP, 0.1)[:1], 40, axis=0)
    tour = sc.simulate(lab, truth, mount, rng)
    start = truth[0] + [0.2, -0.15, 0.1]
    track = sc.run(Amcl(with_pose(start, 0.25, 0.15), lab, mount, rng), tour)
    err = sc.errors(track, tour)
    assert track.converged[-10:].all() and err.xy_m[-1] < 0.05
    side = truth[0, 2] + math.pi / 2
    click = truth[0] + [2 * math.cos(side), 2 * math.sin(side), math.pi / 2]
    track = sc.run(Amcl(with_pose(click, 0.25, 0.15), lab, mount, rng), tour)
    # Two thirds of its returns fit there: not converged, not yet "lost"
    # either (driving, the fit falls: see the wrong initial pose above).
    assert not track.converged.any()
    at_rest = msgspec.structs.replace(AmclConfig().filter, rest_update_scans=0)
    cfg = msgspec.structs.replace(with_pose(start, 0.25, 0.15), filter=at_rest)
    track = sc.run(Amcl(cfg, lab, mount, rng), tour)
    assert not track.converged.any()  # without them it would wait to be driven
