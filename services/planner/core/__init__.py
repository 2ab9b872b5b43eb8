"""The planner's pure core: costmaps, global planning and the local controller.

Numpy in, numpy out; no Zenoh, clocks or files (a planning timeout reads a
clock the caller injects). Exceptions::

    PlannerError
    ├── InvalidInput (also ValueError)   bad array shape, pose or parameter
    └── PlanningError                    the global planner found no plan
        ├── StartOccupied                start lethal / inscribed / unknown / outside
        ├── GoalOccupied                 goal likewise
        ├── NoValidPathCouldBeFound      both free, nothing connects them
        └── PlanningTimeout              past ``timeout_s``

The controller does not raise when it cannot move: it returns
``ControlStatus.NO_VALID_TRAJECTORY`` so the navigator can recover.
"""

from .controller import Controller, ControlResult, ControlStatus
from .costmap import (
    FREE_SPACE,
    INSCRIBED,
    LETHAL,
    MAX_NON_OBSTACLE,
    NO_INFORMATION,
    Costmap,
    downsample,
    static_layer,
    to_occupancy,
)
from .errors import (
    GoalOccupied,
    InvalidInput,
    NoValidPathCouldBeFound,
    PlannerError,
    PlanningError,
    PlanningTimeout,
    StartOccupied,
)
from .footprint import Footprint
from .geometry import GridGeometry
from .global_planner import GlobalPlanner
from .inflation import Inflation, inflate, inflation_cost
from .layered import GlobalCostmap, LocalCostmap, inflation_for
from .navigator import Navigator, NavProgress, NavState, NavStep, Recovery
from .obstacle import ObstacleLayer, Scan
from .path import Plan, path_blocked
from .safety import CollisionMonitor, SafetyAction, Verdict

__all__ = [
    "FREE_SPACE",
    "INSCRIBED",
    "LETHAL",
    "MAX_NON_OBSTACLE",
    "NO_INFORMATION",
    "CollisionMonitor",
    "ControlResult",
    "ControlStatus",
    "Controller",
    "Costmap",
    "Footprint",
    "GlobalCostmap",
    "GlobalPlanner",
    "GoalOccupied",
    "GridGeometry",
    "Inflation",
    "InvalidInput",
    "LocalCostmap",
    "NavState",
    "NavProgress",
    "NavStep",
    "Navigator",
    "NoValidPathCouldBeFound",
    "ObstacleLayer",
    "Plan",
    "PlannerError",
    "PlanningError",
    "PlanningTimeout",
    "Recovery",
    "SafetyAction",
    "Scan",
    "StartOccupied",
    "Verdict",
    "downsample",
    "inflate",
    "inflation_cost",
    "inflation_for",
    "path_blocked",
    "static_layer",
    "to_occupancy",
]
