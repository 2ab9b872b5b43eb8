"""``mecanav slam replay`` and ``mecanav eval relations``: SLAM's offline
sub-commands, which the CLI finds by name and hands its parsed arguments."""

from __future__ import annotations

import argparse
import logging
import sys

import msgspec

from mecanav.config import load_config

log = logging.getLogger("mecanav")


def _progress(line: str) -> None:
    print(line, file=sys.stderr, flush=True)


def replay(args: argparse.Namespace) -> int:
    """``mecanav slam replay``: a recording, a bag or a CARMEN log."""
    from services.slam.bags import BagError, is_bag
    from services.slam.datasets import DatasetError

    try:
        if args.log.suffix == ".mcap":
            from services.slam.recording import replay_recording

            config = load_config(args.config, robot=args.robot)
            result = replay_recording(args.log, config, args.out)
        else:
            # A log's scanner is not the robot's: without --config the
            # replay reads what the log says and defaults the rest.
            cfg = None
            if args.config is not None:
                cfg = load_config(args.config, robot=args.robot).slam
            if is_bag(args.log):
                from services.slam.bags import replay_bag

                result = replay_bag(
                    args.log,
                    cfg,
                    args.out,
                    args.scan_topic,
                    args.odom_topic,
                    progress=_progress,
                )
            else:
                from services.slam.replay import replay_carmen

                result = replay_carmen(args.log, cfg, args.out, progress=_progress)
    except (BagError, DatasetError, OSError, ValueError) as err:
        log.error("%s", err)
        return 2
    stats = result.stats
    delay = result.odometry_delay_s
    log.info(
        "%s: %d scans mapped in %.1f s (%.0fx real time); loop closures %d "
        "accepted, %d switched off; odometry %s, overruled by the scans on %d "
        "scans; map and trajectories in %s",
        args.log,
        stats.scans,
        result.wall_s,
        result.realtime_factor,
        stats.loop_closures_active,
        stats.loop_closures - stats.loop_closures_active,
        "delay not fitted" if delay is None else f"{delay * 1e3:+.0f} ms late",
        stats.odometry_overruled,
        args.out,
    )
    return 0


def eval_relations(args: argparse.Namespace) -> int:
    """``mecanav eval relations``: the metric of Kümmerle et al. (2009)."""
    from services.slam.datasets import (
        DatasetError,
        read_relations,
        read_tum,
        relations_error,
    )

    try:
        stamps_ns, xyyaw = read_tum(args.trajectory)
        err = relations_error(stamps_ns, xyyaw, read_relations(args.relations))
    except (DatasetError, OSError) as exc:
        log.error("%s", exc)
        return 2
    if args.json:
        print(msgspec.json.encode(err).decode())
        return 0
    print(
        f"relations: {err.count} scored, {err.skipped} outside the trajectory\n"
        f"translation: {err.trans_mean_m:.4f} ± {err.trans_std_m:.4f} m "
        f"(squared {err.trans_sq_mean_m2:.5f} ± {err.trans_sq_std_m2:.5f} m²)\n"
        f"rotation:    {err.rot_mean_deg:.3f} ± {err.rot_std_deg:.3f}° "
        f"(squared {err.rot_sq_mean_deg2:.3f} ± {err.rot_sq_std_deg2:.3f} deg²)"
    )
    return 0
