"""The simulator's pure core: world, ray casting, robot, sensors and their wire formats.

Numpy and the standard library only: no Zenoh, no files, no clocks. A node
feeds :class:`Simulation` wheel PWMs and forwards what each step returns.

Exceptions::

    SimError
     ├── WorldError (ValueError)    -- a world that cannot be built or started in
     └── CommandError (ValueError)  -- a command the hardware cannot take
"""

from .errors import CommandError, SimError, WorldError
from .imu import ImuSample, Motion, Mpu6050, Phone
from .lidar import FRAMES_PER_TURN, Delta2A, FrameSchedule, LidarFrame, encode_frame
from .phone import hyperimu_line, rotation_vector, sensorserver_messages
from .raycast import Hits, cast_boxes, cast_circles, cast_grid
from .robot import MecanumBase, forward_kinematics, inverse_kinematics
from .simulation import CollisionEvent, Simulation, StepOutput, footprint_samples
from .world import Box, Circle, Contact, MovingBox, World

__all__ = [
    "FRAMES_PER_TURN",
    "Box",
    "Circle",
    "CollisionEvent",
    "CommandError",
    "Contact",
    "Delta2A",
    "FrameSchedule",
    "Hits",
    "ImuSample",
    "LidarFrame",
    "MecanumBase",
    "Motion",
    "MovingBox",
    "Mpu6050",
    "Phone",
    "SimError",
    "Simulation",
    "StepOutput",
    "World",
    "WorldError",
    "cast_boxes",
    "cast_circles",
    "cast_grid",
    "encode_frame",
    "footprint_samples",
    "forward_kinematics",
    "hyperimu_line",
    "inverse_kinematics",
    "rotation_vector",
    "sensorserver_messages",
]
