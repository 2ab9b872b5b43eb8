"""Builds the lidar core's objects from a ``LidarConfig`` (shared by node and bench)."""

from __future__ import annotations

from .config import LidarConfig
from .core import MODELS, Assembler, AssemblerParams, LidarModel, Sector


def model_of(cfg: LidarConfig) -> LidarModel:
    return MODELS[cfg.model]


def assembler_params(cfg: LidarConfig) -> AssemblerParams:
    """The config's scan shaping, with the model's datasheet range limits by default."""
    model = model_of(cfg)
    return AssemblerParams(
        range_min_m=model.range_min_m
        if cfg.range_min_m == "model"
        else cfg.range_min_m,
        range_max_m=model.range_max_m
        if cfg.range_max_m == "model"
        else cfg.range_max_m,
        bins=None if cfg.bins == "native" else cfg.bins,
        min_range_m=cfg.min_range_m,
        crop=tuple(Sector(start_rad=s.start_rad, end_rad=s.end_rad) for s in cfg.crop),
        clockwise=cfg.clockwise,
        max_gap_rad=cfg.max_gap_rad,
        publish_incomplete=cfg.publish_incomplete,
    )


def assembler(cfg: LidarConfig) -> Assembler:
    return Assembler(assembler_params(cfg))
