"""The model-independent unit between a decoder and the assembler: a run of samples."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True, slots=True)
class SampleBlock:
    """Consecutive samples in the order the device measured them.

    Attributes
    ----------
    angles_rad : float64 array, the device's own angle of each sample, [0, 2π),
        increasing in the device's direction of rotation.
    ranges_m : float64 array, metres; ``inf`` where the device flagged no return.
    intensities : float32 array, the device's quality / intensity value.
    stamp_ns : estimated host time the first sample was measured.
    speed_rev_s : rotation speed the device reported, ``nan`` if it reports none.
    """

    angles_rad: np.ndarray
    ranges_m: np.ndarray
    intensities: np.ndarray
    stamp_ns: int
    speed_rev_s: float = math.nan

    def __len__(self) -> int:
        return int(self.angles_rad.shape[0])
