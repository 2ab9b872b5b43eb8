"""``mecanav demo``: the CLI's parsed arguments into :func:`run_demo`."""

from __future__ import annotations

import argparse
import logging

from mecanav.runtime import exit_on_sigterm

from .errors import DemoError
from .run import DemoOptions, run_demo

log = logging.getLogger("mecanav")


def run(args: argparse.Namespace) -> int:
    if args.speed < 0:
        log.error(
            "--speed must be 0 (as fast as possible) or above, got %g", args.speed
        )
        return 2
    options = DemoOptions(
        world=args.world,
        speed=args.speed,
        out=args.out,
        seed=args.seed,
        console_port=args.console_port,
        headless=args.headless,
        explore_budget_s=args.budget,
    )
    exit_on_sigterm()  # the demo's stack of processes goes down with it
    try:
        run_demo(options, lambda line: print(line, flush=True))
    except DemoError as err:
        log.error("demo failed: %s", err)
        return 1
    return 0
