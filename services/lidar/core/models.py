"""The supported lidar models: decoder, block adapter and datasheet range limits."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Literal

from . import delta2a, ld06, rplidar
from .baud import Decoder
from .block import SampleBlock

ModelName = Literal["delta2a", "rplidar", "ld06"]


@dataclass(frozen=True, slots=True)
class LidarModel:
    """What the node needs to drive one model; ranges are datasheet figures."""

    name: ModelName
    make_decoder: Callable[[float], Decoder]
    to_blocks: Callable[[list[Any]], list[SampleBlock]]
    range_min_m: float
    range_max_m: float


MODELS: dict[str, LidarModel] = {
    # Seed thesis table 2.2: 0.13-8 m.
    "delta2a": LidarModel(
        name="delta2a",
        make_decoder=lambda byte_ns: delta2a.Delta2aDecoder(byte_ns),
        to_blocks=delta2a.to_blocks,
        range_min_m=0.13,
        range_max_m=8.0,
    ),
    # Slamtec A1M8 datasheet: 0.15-12 m.
    "rplidar": LidarModel(
        name="rplidar",
        make_decoder=lambda byte_ns: rplidar.RplidarDecoder(byte_ns),
        to_blocks=rplidar.to_blocks,
        range_min_m=0.15,
        range_max_m=12.0,
    ),
    # LDROBOT LD06 datasheet: 0.02-12 m.
    "ld06": LidarModel(
        name="ld06",
        make_decoder=lambda byte_ns: ld06.Ld06Decoder(byte_ns),
        to_blocks=ld06.to_blocks,
        range_min_m=0.02,
        range_max_m=12.0,
    ),
}


def byte_period_ns(baud: int) -> float:
    """Time one 8N1 byte (10 bits) takes on the wire."""
    return 10.0e9 / baud
