"""The ETH/UCY leave-one-out benchmark files (the split of Social GAN and Trajectron++).

For each scene ``S`` of ``eth, hotel, univ, zara1, zara2`` the benchmark folder holds
``S/test/`` (the scene's own recordings) and ``S/train/``, ``S/val/`` (the other scenes'
recordings, cut in time into a training and a validation part). Every file is one observation a
line, tab-separated ``frame ped_id x y`` (metres, the scene's world frame), one annotation every
10 frames, counted as 0.4 s by the benchmark's protocol (8 observed and 12 predicted steps).

Time. ``Track.t`` is ``(frame - first frame of the file) * 0.4 / 10`` seconds: the protocol's
clock. For ``biwi_eth`` it is not the recording's clock: that file samples the 15 fps ETH video
every 10 frames, 0.667 s apart (its positions are BIWI's linearly interpolated there), so on the
protocol's clock the ETH pedestrians walk 1.67 times their real speed. Every published ETH figure
has the same time base; the benchmark's report (``hrnav evaluate --benchmark eth-ucy``) says so.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from hrdanger.datasets.biwi import BiwiFormatError, Track, read_numeric_rows
from hrdanger.datasets.folders import BENCHMARK_SCENES, BENCHMARK_SPLITS, benchmark_dir

__all__ = [
    "BENCHMARK_FRAME_STEP",
    "BENCHMARK_PERIOD",
    "BenchmarkFile",
    "load_benchmark",
    "read_benchmark_file",
]

#: Seconds between two annotations on the protocol's clock.
BENCHMARK_PERIOD = 0.4

#: Frame numbers between two annotations in every benchmark file.
BENCHMARK_FRAME_STEP = 10


@dataclass(frozen=True)
class BenchmarkFile:
    """One benchmark file.

    Attributes:
      path: the file.
      name: its stem, e.g. ``"biwi_hotel_train"`` or ``"students003"``.
      rows: ``(N, 4)`` the rows ``frame, ped_id, x, y`` in file order.
      tracks: pedestrian id -> ``Track`` (frames increasing; ``t`` on the protocol's clock from
        the file's first frame, module docstring).
    """

    path: Path
    name: str
    rows: np.ndarray
    tracks: dict[int, Track]


def read_benchmark_file(path: str | os.PathLike) -> BenchmarkFile:
    """Read one benchmark file (``frame ped_id x y`` per line, tabs or spaces).

    Raises:
      BiwiFormatError: a malformed line (field count, not a number, NaN; naming the file and the
        line), a frame number off the 10-frame grid, or a pedestrian annotated twice in one frame
        (naming the file, the line and the pedestrian).
    """
    path = Path(path)
    rows = read_numeric_rows(path, 4)
    off_grid = np.nonzero(rows[:, 0] % BENCHMARK_FRAME_STEP != 0)[0]
    if len(off_grid):
        i = int(off_grid[0])
        raise BiwiFormatError(
            f"{path}, line {_line_of(path, i)}: frame {rows[i, 0]:g} is not a multiple of "
            f"{BENCHMARK_FRAME_STEP}"
        )
    f0 = rows[:, 0].min()
    order = np.lexsort((rows[:, 0], rows[:, 1]))
    tracks: dict[int, Track] = {}
    ids, starts = np.unique(rows[order, 1], return_index=True)
    for pid, idx in zip(ids, np.split(order, starts[1:])):
        frame = rows[idx, 0].astype(np.int64)
        dup = np.nonzero(np.diff(frame) == 0)[0]
        if len(dup):
            i = int(max(idx[dup[0]], idx[dup[0] + 1]))
            raise BiwiFormatError(
                f"{path}, line {_line_of(path, i)}: pedestrian {pid:g} annotated twice in frame "
                f"{frame[dup[0]]}"
            )
        tracks[int(pid)] = Track(
            ped_id=int(pid),
            frame=frame,
            t=(rows[idx, 0] - f0) * (BENCHMARK_PERIOD / BENCHMARK_FRAME_STEP),
            xy=rows[idx][:, 2:4].copy(),
        )
    return BenchmarkFile(path=path, name=path.stem, rows=rows, tracks=tracks)


def _line_of(path: Path, row: int) -> int:
    """The 1-based line number of data row ``row`` (blank lines are skipped when reading)."""
    with open(path, encoding="utf-8") as f:
        k = -1
        for lineno, line in enumerate(f, start=1):
            if line.split():
                k += 1
                if k == row:
                    return lineno
    raise IndexError(row)


def load_benchmark(
    scene: str, split: str, data_dir: str | os.PathLike | None = None
) -> list[BenchmarkFile]:
    """The files of one scene's split, sorted by name.

    Args:
      scene: ``eth``, ``hotel``, ``univ``, ``zara1`` or ``zara2``.
      split: ``train``, ``val`` or ``test``.
      data_dir: the data folder holding ``eth-ucy/``; ``None`` uses ``HRDANGER_DATA``.

    Raises:
      ValueError: unknown scene or split, or a malformed file (naming the file and the line).
      FileNotFoundError: the split's folder is missing or empty (naming it).
    """
    if scene not in BENCHMARK_SCENES:
        raise ValueError(f"scene must be one of {', '.join(BENCHMARK_SCENES)}; got {scene!r}")
    if split not in BENCHMARK_SPLITS:
        raise ValueError(f"split must be one of {', '.join(BENCHMARK_SPLITS)}; got {split!r}")
    base = benchmark_dir(data_dir, scenes=(scene,))
    return [read_benchmark_file(p) for p in sorted((base / scene / split).glob("*.txt"))]
