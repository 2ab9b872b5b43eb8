"""Pure SLAM core: scan matching on submaps, loop closure, gtsam pose graph.

Exceptions::

    SlamError
     ├── ScanError   (ValueError) a scan whose arrays do not fit or is out of order
     ├── GridError   (ValueError) a grid with impossible geometry
     └── StateError  (ValueError) a saved state whose parts do not fit together
"""

from services.slam.core.errors import GridError, ScanError, SlamError, StateError
from services.slam.core.grid import MapGrid
from services.slam.core.slam import Slam, SlamStats, Trajectory
from services.slam.core.state import SlamState

__all__ = [
    "GridError",
    "MapGrid",
    "ScanError",
    "Slam",
    "SlamError",
    "SlamState",
    "SlamStats",
    "StateError",
    "Trajectory",
]
