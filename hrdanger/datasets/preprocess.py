"""From BIWI tracks to model inputs (method §9, §6).

Two kinds of windows are cut from the tracks:

- **Training paths** for the GMM/GMR (method §9): each resampled track's first ``duration``
  seconds (4.8 s, 49 samples at 0.1 s), translated and rotated into the human frame of its
  first pose (heading from the smoothed velocity), so that the path starts at the origin walking
  along +ln. Paths that ever take a negative ``p_ln`` are removed (the paper's "paths that do not
  follow one of the three main trends"); the rest are classed by their final lateral offset:
  straight ``|p_lt(end)| < 0.5 m``, leftward ``p_lt(end) >= 0.5``, rightward ``<= -0.5``.
  **choice**: one path per pedestrian, its first 4.8 s. On ETH that keeps exactly the 328
  pedestrians annotated for at least 4.8 s (the "about 130/100/98" of method §9 adds up to
  328), and a person's paths are never counted twice; overlapping windows would weight long
  tracks.
- **Prediction windows** for calibration and evaluation (method §6): the standard 20-frame
  protocol of the ETH/UCY benchmarks, 8 observed annotations (3.2 s) and 12 future ones (4.8 s),
  started at every annotation (stride 0.4 s). The person's pose at the last observation is
  causal: position of that annotation, heading and speed of the mean velocity over the last
  ``heading_lag`` annotation periods (default 2, i.e. 0.8 s: a causal version of §9's smoothed
  velocity; one period is the constant-velocity baseline's). True future positions at the
  evaluation horizons (1-4 s, between annotations) come from the track's interpolating spline.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from typing import NamedTuple

import numpy as np

from hrdanger.datasets.biwi import (
    ANNOTATION_PERIOD,
    BiwiSequence,
    ResampledTrack,
    Track,
    resample_track,
    track_spline,
)
from hrdanger.frames import to_human_frame
from hrdanger.modelio import CLASS_NAMES

__all__ = [
    "CLASS_NAMES",
    "PredictionWindows",
    "TrainingPaths",
    "class_observations",
    "classify_paths",
    "path_windows",
    "prediction_windows",
    "training_paths",
]

CLASS_LONG_NAMES = {"S": "straight", "R": "rightward", "L": "leftward"}


def _human_frame(xy: np.ndarray, pose: np.ndarray) -> np.ndarray:
    """World ``(..., n, 2)`` -> human frame of ``pose (..., 3)`` as NumPy float64."""
    return np.asarray(to_human_frame(xy, np.asarray(pose)[..., None, :]), dtype=float)


def path_windows(
    tracks: Iterable[ResampledTrack],
    duration: float = 4.8,
    dt: float = 0.1,
    stride: float | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Equal-duration windows of resampled tracks in the human frame of their first pose.

    Args:
      tracks: resampled tracks, all with period ``dt``.
      duration: window length in seconds.
      dt: the tracks' sampling period.
      stride: seconds between window starts within a track; ``None``: one window per track
        (its first ``duration`` seconds).

    Returns:
      ``paths (W, n, 2)`` with ``n = round(duration / dt) + 1`` samples ``(p_ln, p_lt)``
      (``paths[:, 0] == 0``), ``ped_id (W,)``, ``t0 (W,)`` start times, ``pose (W, 3)`` world
      start poses.
    """
    if not (np.isfinite(duration) and duration > 0):
        raise ValueError(f"duration={duration!r}: expected a positive number of seconds")
    if stride is not None and not (np.isfinite(stride) and stride > 0):
        raise ValueError(f"stride={stride!r}: expected a positive number of seconds or None")
    n = int(round(duration / dt)) + 1
    step = None if stride is None else max(1, int(round(stride / dt)))
    paths, ids, t0s, poses = [], [], [], []
    for r in tracks:
        if len(r.t) > 1 and abs((r.t[1] - r.t[0]) - dt) > 1e-6:
            raise ValueError(f"track {r.ped_id} has period {r.t[1] - r.t[0]:.3g} s, dt={dt}")
        if len(r.t) < n:
            continue
        starts = [0] if step is None else range(0, len(r.t) - n + 1, step)
        for i0 in starts:
            pose = np.array([r.xy[i0, 0], r.xy[i0, 1], r.heading[i0]])
            paths.append(r.xy[i0 : i0 + n])
            ids.append(r.ped_id)
            t0s.append(r.t[i0])
            poses.append(pose)
    if not paths:
        return np.zeros((0, n, 2)), np.zeros(0, int), np.zeros(0), np.zeros((0, 3))
    pose = np.asarray(poses)
    return _human_frame(np.asarray(paths), pose), np.asarray(ids), np.asarray(t0s), pose


def classify_paths(paths: np.ndarray, straight_tol: float = 0.5) -> np.ndarray:
    """Class of each path by its final lateral offset (method §9).

    Args:
      paths: ``(W, n, 2)`` human-frame paths.
      straight_tol: ``|p_lt(end)| < straight_tol`` is straight [m].

    Returns:
      ``(W,)`` indices into :data:`CLASS_NAMES`: 0 straight, 1 rightward (``p_lt < 0``, the
      right of a person walking along +ln), 2 leftward.
    """
    if not (np.isfinite(straight_tol) and straight_tol > 0):
        raise ValueError(f"straight_tol={straight_tol!r}: expected a positive distance in metres")
    end = np.asarray(paths)[:, -1, 1]
    return np.where(np.abs(end) < straight_tol, 0, np.where(end < 0, 1, 2))


class TrainingPaths(NamedTuple):
    """Training paths of method §9 after removal of backward paths.

    Attributes:
      paths: ``(W, n, 2)`` kept paths ``(p_ln, p_lt)`` at ``t = 0, dt, ..., duration``.
      labels: ``(W,)`` class indices into :data:`CLASS_NAMES`.
      ped_id: ``(W,)`` pedestrian ids.
      t0: ``(W,)`` start times [s].
      pose: ``(W, 3)`` world start poses.
      n_candidates: number of windows before removal.
      n_backward: windows removed because some ``p_ln < 0``.
      dt: sampling period [s].
    """

    paths: np.ndarray
    labels: np.ndarray
    ped_id: np.ndarray
    t0: np.ndarray
    pose: np.ndarray
    n_candidates: int
    n_backward: int
    dt: float

    def counts(self) -> dict[str, int]:
        """Number of paths per class, ``{"S": n_S, "R": n_R, "L": n_L}``."""
        return {c: int(np.sum(self.labels == i)) for i, c in enumerate(CLASS_NAMES)}


def training_paths(
    tracks: BiwiSequence | Iterable[Track | ResampledTrack],
    duration: float = 4.8,
    dt: float = 0.1,
    stride: float | None = None,
    straight_tol: float = 0.5,
) -> TrainingPaths:
    """method §9 end to end: resample, window, align, drop backward paths, class.

    Args:
      tracks: a ``BiwiSequence`` or tracks (raw ones are resampled at ``dt``).
      duration, dt, stride: see :func:`path_windows`.
      straight_tol: see :func:`classify_paths`.
    """
    if isinstance(tracks, BiwiSequence):
        tracks = tracks.tracks.values()
    resampled = [tr if isinstance(tr, ResampledTrack) else resample_track(tr, dt) for tr in tracks]
    paths, ids, t0, pose = path_windows(resampled, duration, dt, stride)
    backward = np.any(paths[..., 0] < 0, axis=-1)
    keep = ~backward
    return TrainingPaths(
        paths=paths[keep],
        labels=classify_paths(paths[keep], straight_tol),
        ped_id=ids[keep],
        t0=t0[keep],
        pose=pose[keep],
        n_candidates=len(paths),
        n_backward=int(backward.sum()),
        dt=dt,
    )


def class_observations(tp: TrainingPaths, include_origin: bool = False) -> dict[str, np.ndarray]:
    """GMM observations ``xi = (p_ln, p_lt)`` per class, time dropped (method §3, §9).

    **choice**: the first sample of every path is ``(0, 0)`` by construction; it carries no
    information and, repeated once per path, is a point mass that EM would give a component of
    its own with a ``reg_covar``-sized covariance. It is left out unless ``include_origin``.

    Returns:
      ``{"S": (n_S, 2), "R": ..., "L": ...}`` observations, paths concatenated in order.
    """
    first = 0 if include_origin else 1
    return {c: tp.paths[tp.labels == i, first:].reshape(-1, 2) for i, c in enumerate(CLASS_NAMES)}


class PredictionWindows(NamedTuple):
    """Prediction windows of one sequence (module docstring).

    Attributes:
      ped_id: ``(W,)`` pedestrian ids.
      t0: ``(W,)`` time of the last observation [s].
      observed: ``(W, obs_len, 2)`` world positions of the observed annotations.
      future: ``(W, pred_len, 2)`` world positions of the next annotations (every 0.4 s).
      pose: ``(W, 3)`` pose at the last observation (causal heading).
      speed: ``(W,)`` observed speed [m/s] over the last ``heading_lag`` periods.
      last_velocity: ``(W, 2)`` velocity of the last observed period (the CV baseline's).
      horizons: ``(Hn,)`` evaluation horizons [s].
      future_at: ``(W, Hn, 2)`` true world positions at ``t0 + horizons`` (track spline).
      future_hf: ``(W, Hn, 2)`` the same in the human frame of ``pose``.
    """

    ped_id: np.ndarray
    t0: np.ndarray
    observed: np.ndarray
    future: np.ndarray
    pose: np.ndarray
    speed: np.ndarray
    last_velocity: np.ndarray
    horizons: np.ndarray
    future_at: np.ndarray
    future_hf: np.ndarray

    def __len__(self) -> int:
        return len(self.t0)

    def select(self, mask: np.ndarray) -> PredictionWindows:
        """The windows where ``mask (W,)`` is true."""
        mask = np.asarray(mask)
        return PredictionWindows(
            *(f if name == "horizons" else f[mask] for name, f in zip(self._fields, self))
        )


def prediction_windows(
    seq: BiwiSequence | Iterable[Track],
    obs_len: int = 8,
    pred_len: int = 12,
    horizons: Sequence[float] = (1.0, 2.0, 3.0, 4.0),
    heading_lag: int = 2,
    stride: int = 1,
) -> PredictionWindows:
    """Observed/future windows of ``obs_len + pred_len`` consecutive annotations (method §6).

    Args:
      seq: a ``BiwiSequence`` or its tracks.
      obs_len: observed annotations (8 = 3.2 s), at least ``heading_lag + 1``.
      pred_len: future annotations (12 = 4.8 s).
      horizons: seconds after the last observation, each at most ``pred_len * 0.4``.
      heading_lag: annotation periods of the velocity that gives heading and speed.
      stride: annotations between window starts.

    Returns:
      :class:`PredictionWindows`.
    """
    if obs_len < heading_lag + 1 or heading_lag < 1:
        raise ValueError(
            f"obs_len={obs_len}, heading_lag={heading_lag}: need heading_lag >= 1 and "
            "obs_len > heading_lag"
        )
    if pred_len < 1 or stride < 1:
        raise ValueError(f"pred_len={pred_len}, stride={stride}: expected positive integers")
    horizons = np.asarray(horizons, dtype=float)
    if np.any(horizons <= 0) or np.any(horizons > pred_len * ANNOTATION_PERIOD + 1e-9):
        raise ValueError(
            f"horizons={horizons.tolist()}: expected values in (0, {pred_len * ANNOTATION_PERIOD}]"
        )
    tracks = seq.tracks.values() if isinstance(seq, BiwiSequence) else seq
    n = obs_len + pred_len
    cols: dict[str, list] = {k: [] for k in ("id", "t0", "obs", "fut", "pose", "v", "vl", "at")}
    for tr in tracks:
        if len(tr) < n:
            continue
        spline = track_spline(tr)
        regular = np.abs(np.diff(tr.t) - ANNOTATION_PERIOD) < 1e-6
        for j in range(0, len(tr) - n + 1, stride):
            if not regular[j : j + n - 1].all():
                continue  # a gap in the annotations (none in BIWI, but other copies may have)
            last = j + obs_len - 1
            xy = tr.xy[j : j + n]
            v = (tr.xy[last] - tr.xy[last - heading_lag]) / (tr.t[last] - tr.t[last - heading_lag])
            vl = (tr.xy[last] - tr.xy[last - 1]) / (tr.t[last] - tr.t[last - 1])
            cols["id"].append(tr.ped_id)
            cols["t0"].append(tr.t[last])
            cols["obs"].append(xy[:obs_len])
            cols["fut"].append(xy[obs_len:])
            cols["pose"].append([*tr.xy[last], np.arctan2(v[1], v[0])])
            cols["v"].append(np.hypot(*v))
            cols["vl"].append(vl)
            cols["at"].append(spline(tr.t[last] + horizons))
    if not cols["id"]:
        raise ValueError(f"no track has {n} annotations (obs_len={obs_len}, pred_len={pred_len})")
    pose = np.asarray(cols["pose"])
    at = np.asarray(cols["at"])
    return PredictionWindows(
        ped_id=np.asarray(cols["id"]),
        t0=np.asarray(cols["t0"]),
        observed=np.asarray(cols["obs"]),
        future=np.asarray(cols["fut"]),
        pose=pose,
        speed=np.asarray(cols["v"]),
        last_velocity=np.asarray(cols["vl"]),
        horizons=horizons,
        future_at=at,
        future_hf=_human_frame(at, pose),
    )
