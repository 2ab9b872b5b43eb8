"""Pure lidar core: byte-stream decoders per model and a revolution assembler.

Decoders never raise on bad input (they count it in ``DecoderStats``); the
exceptions are for requests that cannot be met::

    LidarError
    ├── BaudNotFoundError   no candidate baud gave a valid frame
    ├── ResponseError       a device reply does not match its announced layout
    └── ScanConfigError     assembly parameters that describe no scan
"""

from .assembler import Assembler, AssemblerParams, AssemblerStats, Scan, Sector
from .baud import BaudLock, Decoder, detect_baud
from .block import SampleBlock
from .delta2a import Delta2aDecoder
from .errors import BaudNotFoundError, LidarError, ResponseError, ScanConfigError
from .ld06 import Ld06Decoder
from .models import MODELS, LidarModel, ModelName, byte_period_ns
from .rplidar import RplidarDecoder
from .stream import DecoderStats

__all__ = [
    "MODELS",
    "Assembler",
    "AssemblerParams",
    "AssemblerStats",
    "BaudLock",
    "BaudNotFoundError",
    "Decoder",
    "DecoderStats",
    "Delta2aDecoder",
    "LidarError",
    "LidarModel",
    "Ld06Decoder",
    "ModelName",
    "ResponseError",
    "RplidarDecoder",
    "SampleBlock",
    "Scan",
    "ScanConfigError",
    "Sector",
    "byte_period_ns",
    "detect_baud",
]
