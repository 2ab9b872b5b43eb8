"""The robot's rectangular footprint: radii and outline points for collisions."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .errors import InvalidInput


@dataclass(frozen=True, slots=True)
class Footprint:
    """A rectangle centred on ``base_link``: metres, padding already added."""

    length_m: float
    width_m: float

    def __post_init__(self) -> None:
        if not (self.length_m > 0.0 and self.width_m > 0.0):
            raise InvalidInput(
                f"footprint needs positive sides, got {self.length_m} × "
                f"{self.width_m} m"
            )

    @property
    def inscribed_radius_m(self) -> float:
        return 0.5 * min(self.length_m, self.width_m)

    @property
    def circumscribed_radius_m(self) -> float:
        return math.hypot(0.5 * self.length_m, 0.5 * self.width_m)

    def perimeter(self, spacing_m: float) -> np.ndarray:
        """Points (n, 2) along the rectangle's edges, at most ``spacing_m`` apart."""
        hl, hw = 0.5 * self.length_m, 0.5 * self.width_m
        corners = np.array([[hl, hw], [-hl, hw], [-hl, -hw], [hl, -hw], [hl, hw]])
        points = []
        for a, b in zip(corners[:-1], corners[1:], strict=True):
            n = max(1, math.ceil(np.linalg.norm(b - a) / spacing_m))
            t = np.arange(n)[:, None] / n
            points.append(a + t * (b - a))
        return np.concatenate(points)
