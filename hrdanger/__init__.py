"""hrdanger: a JAX danger-field engine for robots sharing space with people.

``import hrdanger as hd``. Models are JAX pytrees; every function works under ``jit``,
``vmap`` and ``grad`` and accepts leading batch dimensions. See ``SPEC.md`` §12 for the names.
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
from hrdanger.danger import danger_index, path_danger_index, pdi_gmm_line
from hrdanger.em import FitResult, GMMInit, fit_gmm
from hrdanger.frames import from_human_frame, to_human_frame
from hrdanger.models import (
    GMM,
    GMR,
    MixtureGMR,
    StochasticModel,
    combine_gmms,
    combine_gmrs,
    covariance_recursion,
)
from hrdanger.regions import future_region, region_polygon, segment_hits_polygon

__all__ = [
    "COMBINE",
    "GMM",
    "GMR",
    "EdgeCostCache",
    "FitResult",
    "GMMInit",
    "MixtureGMR",
    "StochasticModel",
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
    "path_danger_index",
    "pdi_gmm_line",
    "region_polygon",
    "segment_hits_polygon",
    "to_human_frame",
    "union_probability",
    "warm_up",
]

__version__ = "0.1.0"

# --- BIWI data, fitted models (issue 3; hrdanger/datasets.py, preprocess.py, modelio.py) ---
from hrdanger.datasets import (  # noqa: E402
    BiwiSequence,
    ResampledTrack,
    Track,
    data_dir,
    load_biwi,
    resample_track,
)
from hrdanger.modelio import load_models  # noqa: E402

__all__ += [
    "BiwiSequence",
    "ResampledTrack",
    "Track",
    "data_dir",
    "load_biwi",
    "load_models",
    "resample_track",
]
