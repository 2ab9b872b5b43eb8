"""``mecanav demo``: explore, map, localize and navigate in simulation.

One run of the whole stack on a built-in world: the simulator and every
service start on a private router in sim time (:mod:`.services`); the phases
(:mod:`.phases`) explore and map with SLAM, save the map, localize with AMCL
from no initial pose, and drive to the world's goals past boxes that were
not in the map (:mod:`.scenario`); :mod:`.score` measures the map and the
errors against the simulator's truth and :mod:`.report` writes
``report.json`` and ``report.html``.

Errors::

    DemoError   a phase could not run (a service died, a call failed)
"""

from __future__ import annotations

from .errors import DemoError
from .run import DemoOptions, run_demo

__all__ = ["DemoError", "DemoOptions", "run_demo"]
