"""hrdanger: a JAX danger-field engine for robots sharing space with people.

``import hrdanger as hd``. Models are JAX pytrees; every function works under ``jit``,
``vmap`` and ``grad`` and accepts leading batch dimensions. ``docs/method.md`` §12 lists the
names.

The fitted models ship with the package (:func:`load_models`). What needs a pedestrian dataset
(the BIWI loader, fitting, evaluation) is the data layer :mod:`hrdanger.datasets`, which the
engine never imports.
"""

from hrdanger.costs import (
    COMBINE,
    EdgeCostCache,
    bucket_size,
    edge_costs,
    edge_costs_start,
    union_probability,
    warm_up,
)
from hrdanger.costs.timed import TimedEdgeCost
from hrdanger.danger import (
    DEFAULT_DS,
    DEFAULT_EPS,
    DEFAULT_N_MAX,
    danger_index,
    path_danger_index,
    pdi_gmm_line,
)
from hrdanger.em import FitResult, GMMInit, fit_gmm
from hrdanger.frames import from_human_frame, to_human_frame
from hrdanger.modelio import load_models
from hrdanger.models import (
    GMM,
    GMM_PDI,
    GMR,
    MixtureGMR,
    StochasticModel,
    TimedStochasticModel,
    combine_gmms,
    combine_gmrs,
    covariance_recursion,
)
from hrdanger.regions import (
    DEFAULT_HORIZON,
    future_region,
    region_polygon,
    segment_hits_polygon,
)
from hrdanger.timed import timed_danger_index, timed_path_danger_index
from hrdanger.xla import use_wide_vectors

__all__ = [
    "COMBINE",
    "DEFAULT_DS",
    "DEFAULT_EPS",
    "DEFAULT_HORIZON",
    "DEFAULT_N_MAX",
    "GMM",
    "GMM_PDI",
    "GMR",
    "EdgeCostCache",
    "FitResult",
    "GMMInit",
    "MixtureGMR",
    "StochasticModel",
    "TimedEdgeCost",
    "TimedStochasticModel",
    "bucket_size",
    "combine_gmms",
    "combine_gmrs",
    "covariance_recursion",
    "danger_index",
    "edge_costs",
    "edge_costs_start",
    "fit_gmm",
    "from_human_frame",
    "future_region",
    "load_models",
    "path_danger_index",
    "pdi_gmm_line",
    "region_polygon",
    "segment_hits_polygon",
    "timed_danger_index",
    "timed_path_danger_index",
    "to_human_frame",
    "union_probability",
    "use_wide_vectors",
    "warm_up",
]

__version__ = "0.1.0"
