"""``mecanav sim worlds``: the simulator's built-in worlds, one line each."""

from __future__ import annotations

import argparse
import sys

from services.sim.worlds import describe_world
from services.sim.worlds import list_worlds as world_names


def list_worlds(args: argparse.Namespace) -> int:
    names = world_names()
    width = max(len(n) for n in names)
    for name in names:
        sys.stdout.write(f"{name:<{width}}  {describe_world(name)}\n")
    return 0
