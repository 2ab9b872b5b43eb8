"""The adaptive Monte Carlo localization filter: predict, weigh, resample, estimate."""

from __future__ import annotations

from collections import deque
from collections.abc import Sequence
from dataclasses import dataclass, replace
from typing import TYPE_CHECKING, Final, Literal

import msgspec
import numpy as np

from mecanav.se2 import Pose2, wrap_angle

from .cluster import Cluster, bin_indices, bin_keys, clusters
from .errors import PoseError
from .gridmap import LocalizationMap
from .motion import MOTION_MODELS
from .resample import kld_count, low_variance_resample
from .rivals import Rival, best_rival
from .scan import Scan, SelectedBeams, select_beams
from .sensor import BeamModel, LikelihoodField, hit_fraction

if TYPE_CHECKING:
    from services.amcl.config import AmclConfig


# The filter's own clusters offered to the rival search: the heaviest few
# holding at least this share.
OWN_CANDIDATES = 16
OWN_CANDIDATE_WEIGHT = 1e-4
# The rival search screens its uniform draws with a field this smooth.
SCREEN_SIGMA_M = 0.3

State = Literal["localizing", "ambiguous", "converged", "lost"]
LOCALIZING: Final = "localizing"
AMBIGUOUS: Final = "ambiguous"
CONVERGED: Final = "converged"
LOST: Final = "lost"
STATES: tuple[State, ...] = (LOCALIZING, AMBIGUOUS, CONVERGED, LOST)


@dataclass(frozen=True, eq=False)
class Estimate:
    """The filter's answer after one update.

    Attributes
    ----------
    pose : ``base_link`` in the map frame (best cluster's weighted mean).
    covariance : 3×3 over (x, y, yaw), m² and rad², of the best cluster.
    state : what the filter knows, one of :data:`STATES`: ``converged`` when
        the convergence guard held (see ``ConvergenceConfig``); ``lost``
        from the moment the scans contradicted a tracked pose until a global
        search converges again; ``ambiguous`` when the weight is split over
        several hypotheses, or an independent search (the replay check)
        found another place that explains the scans as well; else
        ``localizing``.
    hypotheses : the clusters holding ``hypothesis_weight`` or more of the
        weight, heaviest (the estimate's) first.
    particle_count : particles after this update's resampling.
    effective_count : ``1/Σw²`` of the weights before resampling.
    cluster_weight : share of the weight in the best cluster.
    hit_fraction : share of the scan's returns that fit the map from ``pose``.
    odom : ``base_link`` in ``odom`` for the scan this estimate belongs to.
    """

    pose: Pose2
    covariance: np.ndarray
    state: State
    hypotheses: tuple[Cluster, ...]
    particle_count: int
    effective_count: float
    cluster_weight: float
    hit_fraction: float
    odom: Pose2

    @property
    def converged(self) -> bool:
        return self.state == CONVERGED

    def map_to_odom(self) -> Pose2:
        """The map→odom transform: ``pose ⊕ odom⁻¹``."""
        return self.pose.compose(self.odom.inverse())


@dataclass(frozen=True, eq=False)
class HistoryEntry:
    """One filter update kept for the convergence replay: odometry and beams."""

    odom: Pose2
    beams: SelectedBeams


@dataclass(frozen=True, eq=False)
class Particles:
    """Particle poses (N×3: x, y, yaw in the map frame) and normalised weights."""

    poses: np.ndarray
    weights: np.ndarray


class Amcl:
    """Augmented MCL with KLD sampling (Probabilistic Robotics tables 8.2-8.4).

    Drive it with :meth:`update` for every scan, giving the odometry pose of
    ``base_link`` at the scan's time; the filter runs when the robot moved
    ``update_min_d`` / ``update_min_a`` since its last run (amcl's gating) and
    returns the new :class:`Estimate`, else ``None``. Without an initial pose
    it starts by global localization.

    Parameters
    ----------
    cfg : the ``[amcl]`` configuration.
    grid : the map, from :func:`build_grid`.
    laser_mount : the laser's pose in ``base_link`` (``RobotDescription.laser``).
    rng : the only source of randomness, so a seed reproduces a run.
    """

    def __init__(
        self,
        cfg: AmclConfig,
        grid: LocalizationMap,
        laser_mount: Pose2,
        rng: np.random.Generator,
    ) -> None:
        self._cfg = cfg
        self._grid = grid
        self._mount = laser_mount
        self._rng = rng
        self._motion = MOTION_MODELS[cfg.odom.model]
        if cfg.laser.model == "beam":
            self._sensor: LikelihoodField | BeamModel = BeamModel(grid, cfg.laser)
        else:
            self._sensor = LikelihoodField(grid, cfg.laser)
        self._estimate: Estimate | None = None
        self._screening: LikelihoodField | None = None
        if not cfg.use_initial_pose:
            self.initialise_global()
        else:
            ip = cfg.initial_pose
            self.initialise_pose(
                Pose2(x=ip.x, y=ip.y, yaw=ip.yaw),
                np.diag([ip.std_x_m**2, ip.std_y_m**2, ip.std_yaw_rad**2]),
            )

    # -- (re)initialisation -------------------------------------------------

    def initialise_pose(self, pose: Pose2, covariance: np.ndarray) -> None:
        """Restart around ``pose`` (map frame) with a 3×3 (x, y, yaw) covariance.

        What rviz's "2D Pose Estimate" (``initialpose``) asks for; draws
        ``max_particles`` from the Gaussian, as amcl.

        Raises
        ------
        PoseError : a non-finite pose, one off the map, or a covariance that
            is not 3×3 PSD.
        """
        cov = np.asarray(covariance, dtype=np.float64)
        mean = pose.as_array()
        if not np.isfinite(mean).all():
            raise PoseError(f"initial pose: expected finite values, got {pose}")
        u, v = self._grid.to_grid(np.array(pose.x), np.array(pose.y))
        rows, cols = self._grid.shape
        if not (0.0 <= u < cols and 0.0 <= v < rows):
            x0, y0 = self._grid.from_grid(np.array(0.0), np.array(0.0))
            x1, y1 = self._grid.from_grid(np.array(float(cols)), np.array(float(rows)))
            raise PoseError(
                f"initial pose: expected a place on the map (x {float(x0):.2f} to "
                f"{float(x1):.2f} m, y {float(y0):.2f} to {float(y1):.2f} m), "
                f"got ({pose.x:.6g}, {pose.y:.6g})"
            )
        if cov.shape != (3, 3) or not np.isfinite(cov).all():
            raise PoseError(f"initial covariance: expected finite 3×3, got {cov.shape}")
        if not np.allclose(cov, cov.T) or np.linalg.eigvalsh(cov).min() < -1e-12:
            raise PoseError(
                f"initial covariance: expected symmetric positive semi-definite, "
                f"got eigenvalues {np.linalg.eigvalsh(cov)}"
            )
        n = self._cfg.filter.max_particles
        draws = self._rng.multivariate_normal(mean, cov, size=n, method="eigh")
        draws[:, 2] = wrap_angle(draws[:, 2])
        self._reset(draws, tracking=True)
        self._given = True

    def initialise_global(self) -> None:
        """Restart by spreading ``global_particles`` over the map's free space."""
        n = self._cfg.filter.global_particles
        self._reset(self._grid.sample_free(n, self._rng), tracking=False)

    def _reset(self, particles: np.ndarray, *, tracking: bool) -> None:
        self._particles = particles
        self._weights = np.full(len(particles), 1.0 / len(particles))
        self._tracking = tracking
        self._w_slow = 0.0
        self._w_fast = 0.0
        self._streak = 0
        self._was_converged = False
        self._lost = False
        self._challenged = False
        self._given = False  # tracking a given pose that has not converged yet
        # The place a tracked estimate jumped away from, and the odometry then.
        self._left: tuple[Pose2, Pose2] | None = None
        self._dipped_streak: int | None = None  # converged until a dip at rest
        self._rest_scans = 0  # scans at rest since the last update
        self._fits: deque[float] = deque(maxlen=self._cfg.convergence.lost_updates)
        self._updates = 0
        self._force = True
        self._last_odom: Pose2 | None = None
        self._history: deque[HistoryEntry] = deque(
            maxlen=self._cfg.convergence.replay_updates
        )

    # -- the filter loop ----------------------------------------------------

    def update(self, odom: Pose2, scan: Scan) -> Estimate | None:
        """Feed one scan and the odometry pose of ``base_link`` at its time.

        Returns the new estimate when the filter ran, ``None`` when the robot
        had not moved enough since the last run (the last estimate stands).

        Raises
        ------
        ScanError : the scan's arrays or limits are inconsistent.
        """
        fc = self._cfg.filter
        beams = select_beams(scan, self._cfg.laser.max_beams, self._mount)
        last = self._last_odom
        if last is not None:
            moved = (
                abs(odom.x - last.x) > fc.update_min_d
                or abs(odom.y - last.y) > fc.update_min_d
                or abs(float(wrap_angle(odom.yaw - last.yaw))) > fc.update_min_a
            )
            rest_update = not (moved or self._force) and self._rest_update_due()
            if not (moved or self._force or rest_update):
                self._recheck(odom, beams)
                return None
            self._particles = self._motion(
                self._particles, last, odom, self._cfg.odom, self._rng
            )
            if rest_update:
                self._roughen()
        self._rest_scans = 0
        self._last_odom = odom
        self._force = False
        self._dipped_streak = None

        w_avg = self._weigh(beams)
        effective = float(1.0 / np.sum(self._weights**2))

        cc = self._cfg.convergence
        found = self._clusters(self._particles, self._weights, cc.hypothesis_weight)
        cluster = found[0]
        fit = hit_fraction(self._grid, cluster.mean, beams, cc.hit_dist_m)
        state = self._judge(
            cluster, len(found), fit, w_avg, HistoryEntry(odom=odom, beams=beams)
        )

        self._updates += 1
        if self._updates % fc.resample_interval == 0:
            self._resample()
        self._estimate = Estimate(
            pose=cluster.mean,
            covariance=cluster.covariance,
            state=state,
            hypotheses=tuple(found),
            particle_count=len(self._particles),
            effective_count=effective,
            cluster_weight=cluster.weight,
            hit_fraction=fit,
            odom=odom,
        )
        return self._estimate

    def _judge(
        self,
        cluster: Cluster,
        hypotheses: int,
        fit: float,
        w_avg: float,
        entry: HistoryEntry,
    ) -> State:
        """The state (see :class:`Estimate`), and the switches between
        tracking and searching.

        Converged: the guard of ``ConvergenceConfig`` held ``min_updates`` in
        a row and, after a global search, the replay check agrees; the search
        then ends. Lost: a tracked pose — given, or converged — that the
        scans contradict (the median fit of the last ``lost_updates`` updates
        below ``lost_hit_fraction``: a wrong initial pose, a kidnap, a slip),
        or a converged filter failing the guard while augmented MCL asks for
        more than ``lost_random_fraction`` random particles; the search
        starts again, as after a kidnap. A given pose converges unless
        another place explains the stored scans better by ``rival_margin``
        (then it is searched for like a kidnap). A tracked estimate that jumps to
        another place (random particles found a look-alike that fits this
        scan better) is a claim to confirm like a search's: the place left
        is a candidate rival.
        """
        cc = self._cfg.convergence
        fc = self._cfg.filter
        before = self._estimate
        if self._tracking and before is not None and before.converged:
            carried = before.map_to_odom().compose(entry.odom)
            if not _near(cluster.mean, carried, cc):
                # The scans stored while tracking are the old place's case.
                self._search(entry, keep_history=True)
                self._left = (carried, entry.odom)
                self._challenged = True
        good = (
            cluster.weight >= cc.min_cluster_weight
            and cluster.xy_std_m <= cc.max_xy_std_m
            and cluster.yaw_std_rad <= cc.max_yaw_std_rad
            and fit >= cc.min_hit_fraction
        )
        self._streak = self._streak + 1 if good else 0
        converged = self._streak >= cc.min_updates
        self._history.append(entry)
        if converged and self._tracking and self._given:
            # The operator's pose settles what the scans cannot tell (a
            # symmetric room's halves), not what they contradict.
            rival = self._rival(cluster) if cc.rivals else None
            if rival is not None and rival.margin > cc.rival_margin:
                self._search(entry, keep_history=True)
                self._seed_at(rival.pose)
                self._challenged = True
                converged = False
        if not self._tracking:
            if converged and not self._confirmed(cluster):
                converged = False
                self._streak = 0
                self._challenged = True
            elif not converged and self._reseed_due():
                self._reseed(cluster)
        if self._tracking:
            self._fits.append(fit)
        if converged:
            self._was_converged = True
            self._lost = self._challenged = self._given = False
            self._left = None
            if not self._tracking and np.isfinite(w_avg):
                # The search is over: cap the set and restart the long-term
                # average from the converged filter's fit, so that a later
                # kidnap shows up as w_fast falling below w_slow.
                self._tracking = True
                self._w_slow = self._w_fast = w_avg
            return CONVERGED
        contradicted = (
            len(self._fits) == cc.lost_updates
            and float(np.median(self._fits)) < cc.lost_hit_fraction
        )
        if self._tracking and (
            contradicted
            or (
                self._was_converged
                and self._streak == 0
                and self._p_random() > fc.lost_random_fraction
            )
        ):
            self._search(entry)
            self._lost = True
        if self._lost:
            return LOST
        if hypotheses > 1 or self._challenged:
            return AMBIGUOUS
        return LOCALIZING

    def _search(self, entry: HistoryEntry, *, keep_history: bool = False) -> None:
        """Track no more: search, and confirm before converging again. The
        stored scans go unless kept (after a kidnap they were seen elsewhere)."""
        self._tracking = False
        self._was_converged = False
        self._streak = 0
        self._fits.clear()
        if not keep_history:
            self._history.clear()
            self._history.append(entry)

    def _confirmed(self, cluster: Cluster) -> bool:
        """May a global search's winner be called converged?

        A global search can lose the right hypothesis to a look-alike place
        (a corridor seen from the other end) by chance, and afterwards
        nothing challenges the winner. So ``replays`` independent searches
        replay the stored updates (:meth:`_replay`), and the best other place
        is looked for directly (:mod:`.rivals`): every place a replay ended
        on away from the estimate is a candidate too, and each is scored on
        the stored scans. Unless the estimate explains them better by
        ``rival_margin``, the claim is refused and particles are put at the
        rival, so both compete on the next scans. A replay that merely failed
        to find the robot (a large map, a few metres of scans) scores poorly
        and refuses nothing. Without ``rivals`` a replay ending elsewhere
        refuses the claim by its place alone.
        """
        cc = self._cfg.convergence
        elsewhere: list[Pose2] = []
        for _ in range(cc.replays):
            found, particles, weights = self._replay()
            away = [c.mean for c in found if not _near(c.mean, cluster.mean, cc)]
            if away and not cc.rivals:
                self._join(particles, weights)
                return False
            elsewhere.extend(away)
        if not cc.rivals:
            return True
        rival = self._rival(cluster, elsewhere)
        if rival is None or rival.margin < -cc.rival_margin:
            return True
        self._seed_at(rival.pose)
        return False

    def _reseed_due(self) -> bool:
        every = self._cfg.convergence.reseed_updates
        return every > 0 and len(self._history) >= 3 and self._updates % every == 0

    def _reseed(self, cluster: Cluster) -> None:
        """During a search, put particles where the stored scans fit better
        than at the search's best cluster, if such a place is found (sensor
        resetting, Lenser & Veloso 2000): in a large map a uniform set is
        too sparse to have a particle near the robot, and random injection
        seldom lands one there."""
        rival = self._rival(cluster)
        if rival is not None and rival.margin > 0.0:
            self._seed_at(rival.pose)

    def _clusters(
        self, particles: np.ndarray, weights: np.ndarray, min_weight: float
    ) -> list[Cluster]:
        """The weighted set's clusters on the KLD bins, heaviest first."""
        fc = self._cfg.filter
        return clusters(
            particles, weights, fc.kld_bin_xy_m, fc.kld_bin_yaw_rad, min_weight
        )

    def _rival(self, cluster: Cluster, also: Sequence[Pose2] = ()) -> Rival | None:
        """The best other place (:func:`.rivals.best_rival`); the filter's
        own lighter clusters are candidates too."""
        cc, fc = self._cfg.convergence, self._cfg.filter
        own = self._clusters(self._particles, self._weights, OWN_CANDIDATE_WEIGHT)
        own = own[1 : 1 + OWN_CANDIDATES]
        left = []
        if self._left is not None:
            pose, odom = self._left
            now = self._history[-1].odom
            left.append(pose.compose(odom.inverse().compose(now)))
        return best_rival(
            self._grid,
            self._sensor,
            list(self._history),
            cluster.mean,
            self._rng,
            temper=self._temper,
            candidates=5 * fc.global_particles,
            apart_m=cc.replay_agree_m,
            apart_rad=cc.replay_agree_rad,
            bin_xy_m=fc.kld_bin_xy_m,
            bin_yaw_rad=fc.kld_bin_yaw_rad,
            screen=self._screen(),
            also=[*also, *left, *(c.mean for c in own)],
        )

    def _screen(self) -> LikelihoodField:
        """The likelihood field at ``SCREEN_SIGMA_M``, for the rival search's
        draws (made when first needed)."""
        if self._screening is None:
            laser = msgspec.structs.replace(self._cfg.laser, sigma_hit=SCREEN_SIGMA_M)
            self._screening = LikelihoodField(self._grid, laser)
        return self._screening

    def _seed_at(self, pose: Pose2) -> None:
        """A quarter as many particles again, tight round ``pose``, holding
        half the weight: the place competes on the next scans."""
        fc = self._cfg.filter
        n = max(len(self._particles) // 4, 1)
        spread = np.array([fc.kld_bin_xy_m, fc.kld_bin_xy_m, fc.kld_bin_yaw_rad]) / 4
        near = pose.as_array() + self._rng.normal(0.0, 1.0, (n, 3)) * spread
        near[:, 2] = wrap_angle(near[:, 2])
        self._join(near, np.full(n, 1.0 / n))

    def _replay(self) -> tuple[list[Cluster], np.ndarray, np.ndarray]:
        """A fresh uniform set of ``global_particles`` through the stored
        updates (motion, weighting, resampling): its hypotheses, particles
        and weights."""
        fc = self._cfg.filter
        n = fc.global_particles
        particles = self._grid.sample_free(n, self._rng)
        weights = np.full(n, 1.0 / n)
        prev: Pose2 | None = None
        for entry in self._history:
            if prev is not None:
                idx = low_variance_resample(weights, n, self._rng)
                particles = self._motion(
                    particles[idx], prev, entry.odom, self._cfg.odom, self._rng
                )
            prev = entry.odom
            loglik = self._in_free_space(
                particles, self._sensor.log_likelihood(particles, entry.beams)
            )
            weights = self._posterior(np.zeros(n), loglik, searching=True)
        found = self._clusters(
            particles, weights, self._cfg.convergence.hypothesis_weight
        )
        return found, particles, weights

    def _join(self, particles: np.ndarray, weights: np.ndarray) -> None:
        """Add as many particles, drawn from a weighted set, to the filter's:
        the two hold half the weight each."""
        n = len(self._particles)
        keep = low_variance_resample(weights, n, self._rng)
        self._particles = np.vstack([self._particles, particles[keep]])
        self._weights = np.concatenate([self._weights, np.full(n, 1.0 / n)])
        self._weights /= self._weights.sum()

    def _rest_update_due(self) -> bool:
        """At rest and not converged, every ``rest_update_scans``-th scan
        updates the filter anyway (Nav2's no-motion update): after an
        initial pose the robot need not drive before it may be trusted."""
        est = self._estimate
        every = self._cfg.filter.rest_update_scans
        if every == 0 or est is None or est.converged:
            return False
        self._rest_scans += 1
        return self._rest_scans >= every

    def _roughen(self) -> None:
        """Jitter the particles by ``rest_jitter_m`` / ``rest_jitter_rad``
        (σ): without motion noise, updates on the same view would resample
        the set down onto a few particles (roughening, Gordon et al. 1993)."""
        fc = self._cfg.filter
        sigma = np.array([fc.rest_jitter_m, fc.rest_jitter_m, fc.rest_jitter_rad])
        self._particles = (
            self._particles + self._rng.normal(0.0, 1.0, self._particles.shape) * sigma
        )
        self._particles[:, 2] = wrap_angle(self._particles[:, 2])

    def _recheck(self, odom: Pose2, beams: SelectedBeams) -> None:
        """Between updates (the robot at rest), "converged" follows the scan's
        fit from the estimate carried by odometry: it drops when the scan
        stops fitting the map (a kidnap clears it at once) and comes back
        when the scan fits again (someone walked past): the particles did not
        change in between."""
        est = self._estimate
        if est is None:
            return
        pose = est.map_to_odom().compose(odom)
        cc = self._cfg.convergence
        fit = hit_fraction(self._grid, pose, beams, cc.hit_dist_m)
        if est.converged and fit < cc.min_hit_fraction:
            self._dipped_streak = self._streak
            self._streak = 0
            self._estimate = replace(est, state=LOCALIZING, hit_fraction=fit)
        elif self._dipped_streak is not None and fit >= cc.min_hit_fraction:
            self._streak = self._dipped_streak
            self._dipped_streak = None
            self._estimate = replace(est, state=CONVERGED, hit_fraction=fit)

    def _weigh(self, beams: SelectedBeams) -> float:
        """Multiply the weights by the scan's likelihood; return the scan's average.

        Works in logs (a product of 60 beams spans hundreds of decades). The
        weights take the tempered likelihood (``LaserConfig.tempering``); the
        average fed to the recovery filters takes the untempered one:
        ``Σ wᵢ·pᵢ`` for ``cubes`` (amcl's), and per beam,
        ``(Σ wᵢ·pᵢ)^(1/B)``, for ``log_sum``, so scans with more or fewer
        returns stay comparable.
        """
        raw = self._in_free_space(
            self._particles, self._sensor.log_likelihood(self._particles, beams)
        )
        with np.errstate(divide="ignore"):
            log_prior = np.log(self._weights)
        self._weights = self._posterior(log_prior, raw, searching=not self._tracking)
        n_beams = self._sensor.beam_count(beams)
        if n_beams == 0:
            return float("nan")
        joint = log_prior + raw
        top = float(joint.max())
        log_avg = top + float(np.log(np.exp(joint - top).sum()))
        if self._cfg.laser.combine == "log_sum":
            log_avg /= n_beams
        w_avg = float(np.exp(log_avg))
        self._track_average(w_avg)
        return w_avg

    def _in_free_space(self, particles: np.ndarray, loglik: np.ndarray) -> np.ndarray:
        """``loglik`` with no chance for particles off the map's free space.

        Motion carries particles into walls and solid blocks; from inside a
        solid block every beam ends near an obstacle, so the likelihood field
        alone scores such a pose well (the office loop's block of offices won
        a global search on the real stack). Unless no particle is free.
        """
        free = self._grid.is_free(particles[:, 0], particles[:, 1])
        if not free.any():
            return loglik
        return np.where(free, loglik, -np.inf)

    def _posterior(
        self, log_prior: np.ndarray, loglik: np.ndarray, *, searching: bool
    ) -> np.ndarray:
        """Normalised weights ``prior · likelihood^β``, β the tempering.

        During a global search β is lowered, as far as needed, until the
        weights keep ``search_effective_fraction`` of the particles in play
        (adaptive tempering): from a sparse uniform set the full likelihood
        gives all the weight to the few particles that happen to lie closest
        to any place that fits, so of two places that fit alike (a symmetric
        room, a corridor's two ends) one dies by the luck of the draw. The
        scans' evidence still adds up over the updates.
        """
        weights = _normalised_exp(log_prior + self._temper(loglik))
        floor = self._cfg.filter.search_effective_fraction * len(weights)
        if not searching or 1.0 / np.sum(weights**2) >= floor:
            return weights
        lo, hi = 0.0, 1.0  # shares of the configured tempering
        for _ in range(12):
            mid = 0.5 * (lo + hi)
            trial = _normalised_exp(log_prior + mid * self._temper(loglik))
            if 1.0 / np.sum(trial**2) >= floor:
                lo, weights = mid, trial
            else:
                hi = mid
        return weights

    def _temper(self, loglik: np.ndarray) -> np.ndarray:
        if self._cfg.laser.combine == "log_sum":
            return self._cfg.laser.tempering * loglik
        return loglik

    def _track_average(self, w_avg: float) -> None:
        """Short- and long-term averages of the measurement likelihood (table 8.3).

        ``w_avg`` is ``Σ wᵢ·pᵢ`` over the normalised prior weights: the plain
        mean of table 8.3 when the weights are equal, and independent of the
        particle count as KLD sampling changes it. Like amcl, an average
        starts at the first value seen.
        """
        fc = self._cfg.filter
        if self._w_slow == 0.0:
            self._w_slow = w_avg
        else:
            self._w_slow += fc.recovery_alpha_slow * (w_avg - self._w_slow)
        if self._w_fast == 0.0:
            self._w_fast = w_avg
        else:
            self._w_fast += fc.recovery_alpha_fast * (w_avg - self._w_fast)

    def _p_random(self) -> float:
        """Share of random particles augmented MCL asks for (table 8.3)."""
        if self._w_slow <= 0.0:
            return 0.0
        return max(0.0, 1.0 - self._w_fast / self._w_slow)

    def _resample(self) -> None:
        """Low-variance draws, random injection, then KLD's count (tables 8.3, 8.4).

        Each draw is replaced by a pose uniform over free space with
        probability ``max(0, 1 - w_fast/w_slow)``; the draws then pass through
        KLD sampling, so injected particles widen the histogram and raise the
        count. While tracking the cap is ``max_particles``; during a global
        search (at start, or once lost) ``global_particles``, and at least
        ``global_random_fraction`` of the draws are random.
        """
        fc = self._cfg.filter
        p_random = self._p_random()
        if not self._tracking:
            p_random = max(p_random, fc.global_random_fraction)
        cap = fc.max_particles if self._tracking else fc.global_particles
        idx = low_variance_resample(self._weights, cap, self._rng)
        draws = self._particles[idx[self._rng.permutation(cap)]]
        if p_random > 0.0:
            inject = self._rng.random(cap) < p_random
            draws[inject] = self._grid.sample_free(int(inject.sum()), self._rng)
        keys = bin_keys(bin_indices(draws, fc.kld_bin_xy_m, fc.kld_bin_yaw_rad))
        floor = fc.min_particles if self._tracking else fc.search_min_particles
        n = kld_count(keys, fc.kld_err, fc.kld_z, min(floor, cap), cap)
        self._particles = draws[:n]
        self._weights = np.full(n, 1.0 / n)

    # -- read-outs ----------------------------------------------------------

    @property
    def estimate(self) -> Estimate | None:
        """The latest estimate, ``None`` before the first update."""
        return self._estimate

    def particles(self) -> Particles:
        """A copy of the particle set, for display or inspection."""
        return Particles(poses=self._particles.copy(), weights=self._weights.copy())


def _near(a: Pose2, b: Pose2, cc) -> bool:
    """Within the replay check's agreement distance and angle."""
    d_yaw = abs(float(wrap_angle(a.yaw - b.yaw)))
    return bool(
        np.hypot(a.x - b.x, a.y - b.y) <= cc.replay_agree_m
        and d_yaw <= cc.replay_agree_rad
    )


def _normalised_exp(log_w: np.ndarray) -> np.ndarray:
    """``exp(log_w)`` scaled to sum to one, without overflow."""
    w = np.exp(log_w - log_w.max())
    return w / w.sum()
