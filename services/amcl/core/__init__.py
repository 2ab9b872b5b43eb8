"""AMCL's core: a particle filter on an occupancy grid, numpy in and numpy out.

Exceptions::

    AmclError
    ├── MapError     the occupancy grid cannot be used
    ├── ScanError    a scan's arrays or limits are inconsistent
    └── PoseError    an initial pose or covariance is unusable
"""

from .cluster import Cluster, cluster_labels, clusters
from .errors import AmclError, MapError, PoseError, ScanError
from .filter import (
    AMBIGUOUS,
    CONVERGED,
    LOCALIZING,
    LOST,
    STATES,
    Amcl,
    Estimate,
    Particles,
)
from .gridmap import LocalizationMap, build_grid, prepare_grid
from .motion import MOTION_MODELS, sample_diff, sample_omni, sample_omni_corrected
from .raycast import cast_rays
from .resample import kld_count, kld_limit, low_variance_resample, normalise
from .scan import Scan, SelectedBeams, select_beams
from .sensor import BeamModel, LikelihoodField, hit_fraction

__all__ = [
    "AMBIGUOUS",
    "CONVERGED",
    "LOCALIZING",
    "LOST",
    "STATES",
    "MOTION_MODELS",
    "Amcl",
    "AmclError",
    "BeamModel",
    "SelectedBeams",
    "Cluster",
    "Estimate",
    "LocalizationMap",
    "LikelihoodField",
    "MapError",
    "Particles",
    "PoseError",
    "Scan",
    "ScanError",
    "build_grid",
    "cast_rays",
    "cluster_labels",
    "clusters",
    "hit_fraction",
    "kld_count",
    "kld_limit",
    "low_variance_resample",
    "normalise",
    "prepare_grid",
    "sample_diff",
    "sample_omni",
    "sample_omni_corrected",
    "select_beams",
]
