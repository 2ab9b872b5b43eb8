"""The console's pure logic: map tiles, scan projection, downsampling, views.

Numpy and stdlib only (plus the message schemas it converts); no Zenoh, no
sockets, no clocks: times come in as arguments.

Errors::

    ConsoleError           (ValueError)
    ├── BadCommand         a browser message that is not a known command
    └── GridMismatch       a map update that does not fit the grid held
"""

from services.console.core.commands import (
    Cancel,
    Command,
    Goal,
    SaveMap,
    SetPose,
    Stop,
    Teleop,
    navigate_request,
    parse_command,
    pose_estimate,
    teleop_twist,
)
from services.console.core.deadman import Deadman
from services.console.core.errors import BadCommand, ConsoleError, GridMismatch
from services.console.core.frames import (
    Frame,
    grid_frame,
    local_grid_frame,
    pack_frame,
    unpack_frame,
)
from services.console.core.sampling import evenly
from services.console.core.scan import project_scan
from services.console.core.tiles import GridChange, GridGeometry, GridLayer, Tile
from services.console.core.views import (
    BaseView,
    LiveFrame,
    NavView,
    PoseView,
    base_view,
    converged,
    flat_points,
    nav_view,
    pose_view,
)

__all__ = [
    "BadCommand",
    "BaseView",
    "Cancel",
    "Command",
    "ConsoleError",
    "Deadman",
    "Frame",
    "Goal",
    "GridChange",
    "GridGeometry",
    "GridLayer",
    "GridMismatch",
    "LiveFrame",
    "NavView",
    "PoseView",
    "SaveMap",
    "SetPose",
    "Stop",
    "Teleop",
    "Tile",
    "base_view",
    "converged",
    "evenly",
    "flat_points",
    "grid_frame",
    "local_grid_frame",
    "nav_view",
    "navigate_request",
    "pack_frame",
    "parse_command",
    "pose_estimate",
    "pose_view",
    "project_scan",
    "teleop_twist",
    "unpack_frame",
]
