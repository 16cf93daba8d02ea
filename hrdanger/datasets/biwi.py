"""Recordings in the BIWI layout: tracks, static obstacles and the homography (method §9).

BIWI Walking Pedestrians (EWAP, ``seq_eth``, ``seq_hotel``) and the UCY scenes of the OpenTraj
collection (``zara01``, ``zara02``, ``students03``) share one layout. The datasets are never part
of the repository: every function reads the data folder that the caller names (an argument) or
that the ``HRDANGER_DATA`` environment variable names (:mod:`hrdanger.datasets.folders` finds a
scene's folder in it). A scene's folder holds

- ``obsmat.txt``: one row per observation, ``frame id pos_x pos_z pos_y v_x v_z v_y`` (metres,
  m/s; z unused), annotated at 2.5 fps;
- ``H.txt``: the 3x3 homography from image pixels to world metres;
- ``map.xml``: obstacle lines and circles in world coordinates (OpenTraj format);
- ``map.png``: the obstacle mask and ``reference.png`` a camera frame, both in image pixels.

Image coordinates. ``H.txt`` acts on homogeneous ``(row, col, 1)`` pixel coordinates, not on
``(col, row, 1)``: only in that order do the annotated tracks land on free pixels of ``map.png``
and the Hotel poles of ``map.xml`` on its obstacle pixels (checked in the tests). The public
methods below take and return ``uv = (u, v) = (col, row)``, the order of
``matplotlib.pyplot.imshow`` overlays, and swap internally.

UCY. ``H.txt`` of ``zara01`` maps its tracks onto ``reference.png`` in the same ``(row, col, 1)``
order. The tracks of ``zara02`` and ``students03`` are in other world frames than their
``H.txt``: in neither order do they land on the camera frame (``zara02``'s ``H.txt`` is
``zara01``'s, the same camera, and its tracks sit 15.7 m off along y). Their ``homography_fits``
is ``False``; overlays of those two scenes are not to be trusted. UCY annotates every 10 frames
of a 25 fps video, 0.4 s, as BIWI.

Time. BIWI annotates one frame every 0.4 s. Hotel frame numbers step by 10 (a 25 fps video), ETH
frame numbers step by 6 (the ETH video runs at 15 fps). Counting ETH frames at 25 fps would make
everybody walk at 0.6 of their speed and contradict the ``v_x, v_y`` columns of ``obsmat.txt``,
which match the position differences over 0.4 s. So ``Track.t`` is
``(frame - first annotated frame) / fps`` with ``fps = annotation step / 0.4 s``: 25 for Hotel,
15 for ETH (``BiwiSequence.fps``).
"""

from __future__ import annotations

import os
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path
from typing import NamedTuple

import numpy as np
from scipy.interpolate import make_interp_spline

from hrdanger.datasets.folders import DATASET_SCENES, data_dir, scene_dir

__all__ = [
    "ANNOTATION_PERIOD",
    "BiwiFormatError",
    "BiwiSequence",
    "DatasetFormatError",
    "HOMOGRAPHY_FITS",
    "Recording",
    "ResampledTrack",
    "SEQUENCES",
    "Track",
    "data_dir",
    "load_biwi",
    "load_recording",
    "read_numeric_rows",
    "resample_track",
    "track_spline",
]

#: Seconds between two annotated frames in both BIWI sequences (the dataset's ``info.txt``).
ANNOTATION_PERIOD = 0.4

#: BIWI sequence name -> sub-folder of the BIWI folder.
SEQUENCES = {"eth": "seq_eth", "hotel": "seq_hotel"}

#: Whether ``H.txt`` maps a scene's tracks onto its ``reference.png`` (module docstring; tested).
HOMOGRAPHY_FITS = {
    "biwi-eth": True,
    "biwi-hotel": True,
    "ucy-zara01": True,
    "ucy-zara02": False,
    "ucy-students03": False,
}

_OBSMAT_COLUMNS = 8


class BiwiFormatError(ValueError):
    """A dataset file that cannot be parsed; the message names the file and the line."""


#: Any dataset file that cannot be parsed (BIWI, UCY, the benchmark's): the same class.
DatasetFormatError = BiwiFormatError


@dataclass(frozen=True)
class Track:
    """One pedestrian's annotated positions.

    Attributes:
      ped_id: the pedestrian id of ``obsmat.txt``.
      frame: ``(n,)`` int video frame numbers, increasing.
      t: ``(n,)`` seconds since the sequence's first annotated frame (module docstring).
      xy: ``(n, 2)`` world positions in metres.
    """

    ped_id: int
    frame: np.ndarray
    t: np.ndarray
    xy: np.ndarray

    def __len__(self) -> int:
        return len(self.t)

    @property
    def duration(self) -> float:
        """Seconds between the first and the last annotation."""
        return float(self.t[-1] - self.t[0])


class ResampledTrack(NamedTuple):
    """A track interpolated with splines and resampled on a regular grid (method §9).

    Attributes:
      ped_id: the pedestrian id.
      t: ``(m,)`` seconds, ``t_first + k dt`` (the sequence clock, from the first annotation).
      xy: ``(m, 2)`` interpolated world positions (the spline passes through the annotations).
      heading: ``(m,)`` walking direction in radians, ``atan2`` of the smoothed velocity; kept from
        the last moving sample while the person stands still.
      velocity: ``(m, 2)`` smoothed world velocity in m/s.
    """

    ped_id: int
    t: np.ndarray
    xy: np.ndarray
    heading: np.ndarray
    velocity: np.ndarray


@dataclass(frozen=True)
class Recording:
    """One recorded scene: raw observations, tracks, static obstacles (world), the homography.

    Attributes:
      name: the sequence's short name, ``"eth"``, ``"hotel"``, ``"zara01"``, ``"zara02"`` or
        ``"students03"``.
      path: the scene's folder.
      obsmat: ``(N, 8)`` the raw rows of ``obsmat.txt``.
      frames: ``(F,)`` the annotated frame numbers, sorted and unique.
      fps: video frames per second implied by the 0.4 s annotation period (module docstring).
      tracks: pedestrian id -> ``Track``.
      lines: ``(L, 2, 2)`` obstacle segments of ``map.xml`` (world).
      polygons: closed chains of those segments, each ``(m, 2)`` without the repeated vertex.
      polylines: open chains of those segments (walls), each ``(m, 2)``.
      circles: ``(cx, cy, r)`` discs of ``map.xml`` (world).
      H: ``(3, 3)`` homography image ``(row, col, 1)`` -> world.
      scene: the scene name of :mod:`~hrdanger.datasets.folders` (``"biwi-hotel"``, ...).
      homography_fits: whether ``H`` maps the tracks onto ``reference.png`` (module docstring);
        ``False`` for ``ucy-zara02`` and ``ucy-students03``.
    """

    name: str
    path: Path
    obsmat: np.ndarray
    frames: np.ndarray
    fps: float
    tracks: dict[int, Track]
    lines: np.ndarray
    polygons: list[np.ndarray]
    polylines: list[np.ndarray]
    circles: list[tuple[float, float, float]]
    H: np.ndarray
    _H_inv: np.ndarray = field(repr=False)
    scene: str = ""
    homography_fits: bool = True

    def image_to_world(self, uv: np.ndarray) -> np.ndarray:
        """Pixels ``(..., 2)`` as ``(u, v) = (col, row)`` -> world metres ``(..., 2)``."""
        uv = np.asarray(uv, dtype=float)
        return _apply_homography(self.H, uv[..., ::-1])

    def world_to_image(self, xy: np.ndarray) -> np.ndarray:
        """World metres ``(..., 2)`` -> pixels ``(..., 2)`` as ``(u, v) = (col, row)``."""
        return _apply_homography(self._H_inv, np.asarray(xy, dtype=float))[..., ::-1]

    def reference_image(self) -> np.ndarray:
        """The camera frame ``reference.png`` as an ``(rows, cols, channels)`` array."""
        import matplotlib.image as mpimg

        return mpimg.imread(self.path / "reference.png")

    def obstacle_mask(self) -> np.ndarray:
        """The obstacle mask ``map.png`` as a ``(rows, cols)`` float array (1 = obstacle)."""
        import matplotlib.image as mpimg

        mask = mpimg.imread(self.path / "map.png")
        return mask if mask.ndim == 2 else mask[..., 0]

    @property
    def bounds(self) -> tuple[tuple[float, float], tuple[float, float]]:
        """``((x_min, x_max), (y_min, y_max))``: the box of every annotated position (world)."""
        xy = self.obsmat[:, [2, 4]]
        lo, hi = xy.min(axis=0), xy.max(axis=0)
        return (float(lo[0]), float(hi[0])), (float(lo[1]), float(hi[1]))

    @property
    def duration(self) -> float:
        """Seconds from the first to the last annotated frame."""
        return float((self.frames[-1] - self.frames[0]) / self.fps)


#: The first name of ``Recording``, from when the project read BIWI only.
BiwiSequence = Recording


def _apply_homography(h: np.ndarray, p: np.ndarray) -> np.ndarray:
    ph = p @ h[:, :2].T + h[:, 2]
    return ph[..., :2] / ph[..., 2:]


def read_numeric_rows(path: Path, n_columns: int) -> np.ndarray:
    """Rows of whitespace-separated finite numbers (spaces or tabs); blank lines skipped.

    Returns:
      ``(N, n_columns)`` float array.

    Raises:
      BiwiFormatError: a row with another number of fields, a non-number, NaN or infinity
        (naming the file and the line), or a file without rows.
    """
    rows = []
    with open(path, encoding="utf-8") as f:
        for lineno, line in enumerate(f, start=1):
            fields = line.split()
            if not fields:
                continue
            if len(fields) != n_columns:
                raise BiwiFormatError(
                    f"{path}, line {lineno}: expected {n_columns} numbers, found {len(fields)} "
                    f"fields: {line.strip()!r}"
                )
            try:
                values = [float(x) for x in fields]
            except ValueError:
                raise BiwiFormatError(
                    f"{path}, line {lineno}: not a number in {line.strip()!r}"
                ) from None
            if not all(np.isfinite(values)):
                raise BiwiFormatError(
                    f"{path}, line {lineno}: NaN or infinite value in {line.strip()!r}"
                )
            rows.append(values)
    if not rows:
        raise BiwiFormatError(f"{path}: no data rows")
    return np.asarray(rows, dtype=float)


def _read_homography(path: Path) -> np.ndarray:
    h = read_numeric_rows(path, 3)
    if h.shape != (3, 3):
        raise BiwiFormatError(f"{path}: expected 3 rows of 3 numbers, found {h.shape[0]} rows")
    if abs(np.linalg.det(h)) < 1e-15:
        raise BiwiFormatError(f"{path}: the homography is singular (det {np.linalg.det(h):.3g})")
    return h


def _read_map_xml(path: Path) -> tuple[np.ndarray, list[tuple[float, float, float]]]:
    """Segments ``(L, 2, 2)`` and circles of an OpenTraj ``map.xml``; namespaces ignored."""
    try:
        root = ET.parse(path).getroot()
    except ET.ParseError as e:
        raise BiwiFormatError(f"{path}, line {e.position[0]}: malformed XML ({e})") from None
    lines, circles = [], []
    for el in root.iter():
        tag = el.tag.rsplit("}", 1)[-1]
        try:
            if tag == "Line":
                a = el.attrib
                lines.append([[float(a["x1"]), float(a["y1"])], [float(a["x2"]), float(a["y2"])]])
            elif tag == "Circle":
                a = el.attrib
                circles.append((float(a["x"]), float(a["y"]), float(a["radius"])))
        except (KeyError, ValueError) as e:
            raise BiwiFormatError(
                f"{path}: bad <{tag}> element {el.attrib} ({type(e).__name__}: {e})"
            ) from None
    for c in circles:
        if not (np.all(np.isfinite(c)) and c[2] > 0):
            raise BiwiFormatError(f"{path}: bad circle {c} (radius must be positive)")
    seg = np.asarray(lines, dtype=float).reshape(-1, 2, 2)
    if not np.all(np.isfinite(seg)):
        raise BiwiFormatError(f"{path}: NaN or infinite line coordinate")
    return seg, circles


def _chain_segments(
    seg: np.ndarray, tol: float = 1e-6
) -> tuple[list[np.ndarray], list[np.ndarray]]:
    """Join segments that share end points (in file order) into closed polygons and open chains."""
    polygons, polylines = [], []
    chain: list[np.ndarray] = []
    for a, b in seg:
        if chain and np.linalg.norm(chain[-1] - a) <= tol:
            chain.append(b)
        else:
            if chain:
                polylines.append(np.asarray(chain))
            chain = [a, b]
        if len(chain) > 3 and np.linalg.norm(chain[-1] - chain[0]) <= tol:
            polygons.append(np.asarray(chain[:-1]))
            chain = []
    if chain:
        polylines.append(np.asarray(chain))
    return polygons, polylines


def load_biwi(sequence: str = "hotel", data_dir: str | os.PathLike | None = None) -> Recording:
    """Load one BIWI sequence (method §9): ``load_recording("biwi-" + sequence, data_dir)``.

    Args:
      sequence: ``"hotel"`` or ``"eth"``.
      data_dir: the data folder (it holds ``biwi/``, or ``seq_<sequence>/`` directly); ``None``
        uses ``HRDANGER_DATA``.

    Raises:
      ValueError: unknown sequence, no data folder, or a malformed file (``BiwiFormatError``,
        naming the file and the line).
      FileNotFoundError: the sequence's ``obsmat.txt`` is missing.
    """
    key = str(sequence).lower()
    if key not in SEQUENCES:
        raise ValueError(f"sequence={sequence!r}: expected one of {sorted(SEQUENCES)}")
    return load_recording("biwi-" + key, data_dir)


def load_recording(scene: str, data_dir: str | os.PathLike | None = None) -> Recording:
    """Load one recorded scene in the BIWI layout: BIWI ETH / Hotel or a UCY scene.

    Args:
      scene: one of ``biwi-eth``, ``biwi-hotel``, ``ucy-zara01``, ``ucy-zara02``,
        ``ucy-students03``.
      data_dir: the data folder; ``None`` uses ``HRDANGER_DATA``.

    Returns:
      A ``Recording``; tracks are sorted by frame, obstacles (``map.xml``, where the scene has
      one) are in world coordinates, ``Track.t`` counts seconds from the first annotated frame.

    Raises:
      ValueError: unknown scene, no data folder, or a malformed file (``BiwiFormatError``,
        naming the file and the line).
      FileNotFoundError: the scene's ``obsmat.txt`` is missing (the message names it).
    """
    key = str(scene).lower()
    path = scene_dir(key, data_dir)
    name = DATASET_SCENES[key][1].removeprefix("seq_")

    obsmat = read_numeric_rows(path / "obsmat.txt", _OBSMAT_COLUMNS)
    frames = np.unique(obsmat[:, 0])
    order = np.lexsort((obsmat[:, 0], obsmat[:, 1]))
    rows = obsmat[order]
    # The annotation step is the frame difference within tracks (every one of them in BIWI);
    # differences between the frames of different people need not be multiples of it (ETH).
    within = np.diff(rows[:, 0])[np.diff(rows[:, 1]) == 0]
    within = within[within > 0]
    if len(within) == 0:
        raise BiwiFormatError(f"{path / 'obsmat.txt'}: no pedestrian is annotated twice")
    steps, counts = np.unique(within, return_counts=True)
    fps = float(steps[np.argmax(counts)]) / ANNOTATION_PERIOD
    f0 = frames[0]

    tracks: dict[int, Track] = {}
    ids, starts = np.unique(rows[:, 1], return_index=True)
    for pid, block in zip(ids, np.split(rows, starts[1:])):
        frame = block[:, 0].astype(np.int64)
        if np.any(np.diff(frame) == 0):
            dup = int(frame[np.nonzero(np.diff(frame) == 0)[0][0]])
            raise BiwiFormatError(
                f"{path / 'obsmat.txt'}: pedestrian {int(pid)} annotated twice in frame {dup}"
            )
        tracks[int(pid)] = Track(
            ped_id=int(pid),
            frame=frame,
            t=(block[:, 0] - f0) / fps,
            xy=block[:, [2, 4]].copy(),
        )

    seg, circles = (
        _read_map_xml(path / "map.xml")
        if (path / "map.xml").is_file()
        else (np.zeros((0, 2, 2)), [])
    )
    polygons, polylines = _chain_segments(seg)
    h = _read_homography(path / "H.txt")
    return Recording(
        name=name,
        path=path,
        obsmat=obsmat,
        frames=frames.astype(np.int64),
        fps=fps,
        tracks=tracks,
        lines=seg,
        polygons=polygons,
        polylines=polylines,
        circles=circles,
        H=h,
        _H_inv=np.linalg.inv(h),
        scene=key,
        homography_fits=HOMOGRAPHY_FITS[key],
    )


def track_spline(track: Track):
    """The interpolating spline of a track's positions over time (``len(track) >= 2``).

    Cubic not-a-knot from 4 annotations on, of degree ``len - 1`` below. Returns a
    ``scipy.interpolate.BSpline``: ``spline(t) -> (..., 2)`` world positions,
    ``spline.derivative()(t)`` velocities. Outside ``[t_first, t_last]`` it extrapolates.
    """
    if len(track.t) < 2:
        raise ValueError(f"track {track.ped_id}: a spline needs 2 annotations, got {len(track.t)}")
    return make_interp_spline(
        np.asarray(track.t, float), np.asarray(track.xy, float), k=min(3, len(track.t) - 1)
    )


def resample_track(
    track: Track,
    dt: float = 0.1,
    *,
    smoothing: float = 0.4,
    still_speed: float = 0.1,
) -> ResampledTrack:
    """Spline-interpolate a track, resample it every ``dt`` s and estimate headings (method §9).

    Positions: an interpolating spline through the annotations (cubic from 4 annotations on,
    of lower degree below), evaluated on the grid ``t_first + k dt`` inside the track's time
    span. Velocity: the spline's derivative smoothed by a Gaussian kernel of standard deviation
    ``smoothing`` seconds (one annotation period by default, which removes the frame-to-frame
    annotation jitter a raw spline derivative amplifies), normalised at the track ends.
    Heading: ``atan2(v_y, v_x)`` where the smoothed speed is at least ``still_speed``; a person
    standing still keeps the last heading (samples before the first movement take the first one;
    a person who never moves has heading 0).

    Args:
      track: a ``Track``.
      dt: resampling period in seconds (the planner's period, 0.1 s).
      smoothing: standard deviation of the velocity smoothing kernel in seconds (0: none).
      still_speed: speed in m/s below which a person counts as standing still.

    Returns:
      ``ResampledTrack`` with ``m = floor((t_last - t_first) / dt) + 1`` samples.
    """
    if not (np.isfinite(dt) and dt > 0):
        raise ValueError(f"dt={dt!r}: expected a positive period in seconds")
    if not (np.isfinite(smoothing) and smoothing >= 0):
        raise ValueError(f"smoothing={smoothing!r}: expected a non-negative time in seconds")
    t_obs, xy_obs = np.asarray(track.t, float), np.asarray(track.xy, float)
    if len(t_obs) == 0:
        raise ValueError(f"track {track.ped_id}: no annotations")
    # The grid starts at the first annotation: ETH has annotated frames off the 0.4 s grid of its
    # first frame, and a sequence-wide grid would cut a sample off their tracks. (On Hotel every
    # annotation is on that grid, so resampled tracks share ticks.)
    n = int(np.floor((t_obs[-1] - t_obs[0]) / dt + 1e-9)) + 1
    t = t_obs[0] + dt * np.arange(n)
    if len(t_obs) == 1:
        xy = np.repeat(xy_obs, len(t), axis=0)
        vel = np.zeros_like(xy)
    else:
        spline = track_spline(track)
        tc = np.clip(t, t_obs[0], t_obs[-1])
        xy = spline(tc)
        vel = spline.derivative()(tc)
        if smoothing > 0 and len(t) > 1:
            vel = _gaussian_smooth(vel, smoothing / dt)
    heading = _hold_heading(vel, still_speed)
    return ResampledTrack(ped_id=track.ped_id, t=t, xy=xy, heading=heading, velocity=vel)


def _gaussian_smooth(x: np.ndarray, sigma: float) -> np.ndarray:
    """Gaussian smoothing along axis 0 with ``sigma`` in samples, renormalised at the ends."""
    half = max(1, int(np.ceil(3 * sigma)))
    offsets = np.arange(-half, half + 1)
    w = np.exp(-0.5 * (offsets / sigma) ** 2)
    n = len(x)
    idx = np.arange(n)[:, None] + offsets[None, :]
    valid = (idx >= 0) & (idx < n)
    wv = np.where(valid, w[None, :], 0.0)
    gathered = x[np.clip(idx, 0, n - 1)]
    return np.einsum("nk,nkd->nd", wv, gathered) / wv.sum(axis=1)[:, None]


def _hold_heading(vel: np.ndarray, still_speed: float) -> np.ndarray:
    speed = np.hypot(vel[:, 0], vel[:, 1])
    raw = np.arctan2(vel[:, 1], vel[:, 0])
    moving = speed >= still_speed
    if not moving.any():
        return np.zeros(len(vel))
    # Index of the last moving sample at or before each sample (forward fill); leading still
    # samples take the first moving one.
    last = np.where(moving, np.arange(len(vel)), -1)
    last = np.maximum.accumulate(last)
    last = np.where(last < 0, np.argmax(moving), last)
    return raw[last]
