"""The inflation layer: costs decaying exponentially with distance to obstacles.

costmap_2d ``InflationLayer::computeCost``: a cell at distance d from the
nearest lethal cell costs 254 at d = 0, 253 for d ≤ r_inscribed, and
``⌊252 · exp(−k (d − r_inscribed))⌋`` for r_inscribed < d ≤ inflation_radius,
with k the ``cost_scaling_factor``; farther cells get nothing.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import ndimage

from .costmap import INSCRIBED, LETHAL, MAX_NON_OBSTACLE, NO_INFORMATION
from .errors import InvalidInput


@dataclass(frozen=True, slots=True)
class Inflation:
    """Parameters of the decay: metres and 1/m."""

    inscribed_radius_m: float
    inflation_radius_m: float
    cost_scaling_factor: float

    def __post_init__(self) -> None:
        if self.inflation_radius_m < self.inscribed_radius_m:
            raise InvalidInput(
                f"inflation radius {self.inflation_radius_m} m is smaller than the "
                f"inscribed radius {self.inscribed_radius_m} m"
            )


def inflation_cost(distance_m: np.ndarray, inflation: Inflation) -> np.ndarray:
    """Cost (uint8) of cells at ``distance_m`` from the nearest lethal cell."""
    d = np.asarray(distance_m, dtype=np.float64)
    decay = np.exp(-inflation.cost_scaling_factor * (d - inflation.inscribed_radius_m))
    cost = np.floor(MAX_NON_OBSTACLE * decay)
    cost = np.where(d > inflation.inflation_radius_m, 0.0, cost)
    cost = np.where(d <= inflation.inscribed_radius_m, INSCRIBED, cost)
    cost = np.where(d <= 0.0, LETHAL, cost)
    return cost.astype(np.uint8)


def inflate(base: np.ndarray, resolution_m: float, inflation: Inflation) -> np.ndarray:
    """Master costs: ``base`` with inflation around its lethal cells (new array).

    Known cells take the larger of their own and the inflated cost; unknown
    cells stay unknown unless the inflation makes them inscribed or lethal
    (costmap_2d's behaviour with ``inflate_unknown`` false).
    """
    lethal = base == LETHAL
    if not lethal.any():
        return base.copy()
    # The exact Euclidean distance between cell centres, as costmap_2d uses.
    distance_m = ndimage.distance_transform_edt(~lethal) * resolution_m
    inflated = inflation_cost(distance_m, inflation)
    out = np.maximum(base, inflated)
    unknown_blocked = (base == NO_INFORMATION) & (inflated >= INSCRIBED)
    out[unknown_blocked] = inflated[unknown_blocked]
    return out
