"""The data layer: what needs a pedestrian dataset (BIWI), on top of the engine.

- :mod:`~hrdanger.datasets.biwi`: the BIWI loader (tracks, obstacles, homography);
- :mod:`~hrdanger.datasets.preprocess`: training paths and prediction windows;
- :mod:`~hrdanger.datasets.fit`: fitting the models (``hrnav fit``), written to ``data/models``;
- :mod:`~hrdanger.datasets.evaluate`: evaluating them on held-out data (``hrnav evaluate``);
- :mod:`~hrdanger.datasets.figures`: the paper's model figures.

The engine (``import hrdanger``, ``hd.load_models()``) never imports this package.
"""

from hrdanger.datasets.biwi import (
    BiwiFormatError,
    BiwiSequence,
    ResampledTrack,
    Track,
    data_dir,
    load_biwi,
    resample_track,
)

__all__ = [
    "BiwiFormatError",
    "BiwiSequence",
    "ResampledTrack",
    "Track",
    "data_dir",
    "load_biwi",
    "resample_track",
]
