"""The data layer: what needs a pedestrian dataset, on top of the engine.

- :mod:`~hrdanger.datasets.folders`: the data folder (``HRDANGER_DATA`` / ``--data-dir``) and
  where each scene's files lie in it;
- :mod:`~hrdanger.datasets.biwi`: recordings in the BIWI layout (BIWI ETH and Hotel, the UCY
  scenes): tracks, obstacles, homography, resampling;
- :mod:`~hrdanger.datasets.ethucy`: the ETH/UCY leave-one-out benchmark files;
- :mod:`~hrdanger.datasets.preprocess`: training paths and prediction windows;
- :mod:`~hrdanger.datasets.fit`: fitting the models (``hrnav fit``), written to ``data/models``;
- :mod:`~hrdanger.datasets.evaluate`: evaluating them on held-out data (``hrnav evaluate``);
- :mod:`~hrdanger.datasets.figures`: the paper's model figures.

The engine (``import hrdanger``, ``hd.load_models()``) never imports this package.
"""

from hrdanger.datasets.biwi import (
    BiwiFormatError,
    BiwiSequence,
    DatasetFormatError,
    Recording,
    ResampledTrack,
    Track,
    load_biwi,
    load_recording,
    resample_track,
)
from hrdanger.datasets.ethucy import BenchmarkFile, load_benchmark, read_benchmark_file
from hrdanger.datasets.folders import (
    BENCHMARK_SCENES,
    DATASET_SCENES,
    DataFolders,
    benchmark_dir,
    data_dir,
    data_folders,
    scene_dir,
)

__all__ = [
    "BENCHMARK_SCENES",
    "DATASET_SCENES",
    "BenchmarkFile",
    "BiwiFormatError",
    "BiwiSequence",
    "DataFolders",
    "DatasetFormatError",
    "Recording",
    "ResampledTrack",
    "Track",
    "benchmark_dir",
    "data_dir",
    "data_folders",
    "load_benchmark",
    "load_biwi",
    "load_recording",
    "read_benchmark_file",
    "resample_track",
    "scene_dir",
]
