"""Edge costs of the planner: path length, or length weighted by the path danger index.

The planner asks a cost object for the PDI of batches of *spatial* segments and forms the
edge cost ``d(v, u) (1 + PDI(pi(v, u)))`` itself (method §7), with ``d`` the length of the space
(Euclidean, or the space-time length of method §8). A cost object is a :class:`CostModel`:

- ``set_humans(poses (H, 3))``: the humans whose danger the next calls measure;
- ``pdi(starts (E, 2), ends (E, 2)) -> (E,)``: one batched evaluation (one engine call);
- ``pdi_start(starts, ends)``: the same call started, returning a function that waits for it
  (the planner tests pedestrian collisions meanwhile); costs computed on the host compute at
  once and return the values. The function may have an ``advance()`` method, which starts the
  call's next stage now (:class:`Pending`, :func:`advance`): the planner calls it between two
  pieces of host work;
- ``gates() -> list[(centre (2,), radius)]``: circles outside which every PDI is exactly 0
  (the future position regions' bounding circles), so the planner re-costs only edges near them.
- optionally ``uses_time = True``: in space-time the planner then passes ``(E, 3)`` segments
  ``(x, y, t)`` (:func:`with_times`) and ``set_humans(poses, time=t_obs)``, the observation's
  time on the same clock: the timed danger and the space-time sampling of method §5b.

``DangerCost`` is the danger-aware cost of the paper, computed by ``hrdanger.edge_costs``
(region gating and the several-humans combination happen there). ``RadialDangerCost`` is a
small NumPy stand-in with the same interface (a Gaussian bump around each human, cut off
outside a disc), for tests and demos that need no danger engine.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Protocol

import jax
import jax.numpy as jnp
import numpy as np

import hrdanger as hd
from hrdanger import COMBINE, DEFAULT_DS, DEFAULT_EPS, DEFAULT_HORIZON, DEFAULT_N_MAX
from hrdanger import timed as hd_timed
from hrdanger.costs.timed import TimedEdgeCost
from hrdanger.timed import DEFAULT_V_REF, SAMPLINGS
from planner.arrays import row_norms, take_rows
from planner.obstacles import (
    check_poses,
    circle_boxes_meet_segment_boxes,
    point_segment_distance,
)

__all__ = [
    "CostModel",
    "LengthCost",
    "DangerCost",
    "RadialDangerCost",
    "Pending",
    "advance",
    "gated_pdi",
    "gated_pdi_start",
    "with_times",
]


class Pending:
    """A started PDI evaluation (what :meth:`CostModel.pdi_start` returns): calling it waits
    for the ``(E,)`` values and returns them; :meth:`advance` starts the evaluation's next
    stage now (the danger engine's second pass, :class:`hrdanger.costs.PendingCosts`), so that
    the caller's host work before it overlaps the first stage and its work after it the
    second."""

    __slots__ = ("_done", "_advance")

    def __init__(self, done: Callable[[], np.ndarray], advance: Callable[[], None] | None = None):
        self._done = done
        self._advance = advance

    def advance(self) -> None:
        """Start the next stage (once; nothing when there is none)."""
        step, self._advance = self._advance, None
        if step is not None:
            step()

    def __call__(self) -> np.ndarray:
        return self._done()


def advance(pending: Callable[[], np.ndarray]) -> None:
    """``pending.advance()`` when the started evaluation ``pending`` has one (a cost's own
    ``pdi_start`` may return a plain function)."""
    step = getattr(pending, "advance", None)
    if step is not None:
        step()


class CostModel(Protocol):
    """What the planner asks of an edge cost (module docstring); segments ``(E, 2)`` each."""

    def set_humans(self, poses: np.ndarray) -> None:
        """The humans ``(H, 3)`` (world frame ``x, y, theta``) of the next evaluations."""

    def pdi(self, starts: np.ndarray, ends: np.ndarray) -> np.ndarray:
        """``(E,)`` path danger index of the segments ``[starts[i], ends[i]]``."""

    def pdi_start(self, starts: np.ndarray, ends: np.ndarray) -> Callable[[], np.ndarray]:
        """:meth:`pdi` started: a function that waits for the ``(E,)`` values and returns them."""

    def gates(self) -> list[tuple[np.ndarray, float]]:
        """``(centre (2,), radius)`` circles outside which every segment's PDI is exactly 0."""


def with_times(cost, starts: np.ndarray, ends: np.ndarray, times=None):
    """The segments a cost's ``pdi`` takes: ``(E, 2)`` spatial ones, or, for a cost that
    depends on time (``cost.uses_time`` true) and ``times = (t_a, t_b)`` given (space-time),
    ``(E, 3)`` rows ``(x, y, t)``. Other costs never see the times."""
    if times is None or not getattr(cost, "uses_time", False):
        return starts, ends
    ta, tb = times
    # np.concatenate, not np.c_: its index machinery cost 30-130 us a call on a Hotel tick
    return np.concatenate([starts, ta[:, None]], 1), np.concatenate([ends, tb[:, None]], 1)


def gated_pdi(cost: CostModel, starts: np.ndarray, ends: np.ndarray, times=None) -> np.ndarray:
    """``(E,)`` PDI of segments, with one ``cost.pdi`` call for those that come near a gate
    circle (the others are exactly 0 by the gates' definition); ``times = (t_a, t_b)``, the
    ends' times in space-time, go to a cost that uses them (:func:`with_times`)."""
    return gated_pdi_start(cost, starts, ends, times)()


def gated_pdi_start(
    cost: CostModel, starts: np.ndarray, ends: np.ndarray, times=None
) -> Callable[[], np.ndarray]:
    """:func:`gated_pdi` without waiting for the engine (``cost.pdi_start``): returns a
    function that waits and returns the ``(E,)`` PDI, so the caller can test collisions while
    the kernels run."""
    out = np.zeros(starts.shape[0])
    gates = cost.gates()
    if not gates or starts.shape[0] == 0:
        return lambda: out
    near = np.zeros(starts.shape[0], dtype=bool)
    cen = np.array([c for c, _ in gates], dtype=float).reshape(-1, 2)
    rad = np.array([r for _, r in gates], dtype=float)
    # the exact distance only where the segment's bounding box meets the circle's (a
    # necessary condition: a batch of new edges lies mostly far from any one person), for
    # every (segment, gate) pair at once: no loop over the people
    j, i = np.nonzero(circle_boxes_meet_segment_boxes(starts, ends, cen, rad))
    if i.size:
        hit = (
            point_segment_distance(take_rows(cen, j), take_rows(starts, i), take_rows(ends, i))
            <= rad[j]
        )
        near[i[hit]] = True
    if not np.any(near):
        return lambda: out
    if times is not None:
        times = (times[0][near], times[1][near])
    pending = cost.pdi_start(
        *with_times(cost, take_rows(starts, near), take_rows(ends, near), times)
    )

    def done() -> np.ndarray:
        out[near] = pending()
        return out

    return Pending(done, getattr(pending, "advance", None))


class LengthCost:
    """``cost = d``: the length-only baseline (PDI identically 0)."""

    def set_humans(self, poses: np.ndarray) -> None:
        pass

    def pdi(self, starts: np.ndarray, ends: np.ndarray) -> np.ndarray:
        return np.zeros(np.shape(starts)[0])

    def pdi_start(self, starts: np.ndarray, ends: np.ndarray) -> Callable[[], np.ndarray]:
        values = self.pdi(starts, ends)
        return lambda: values

    def gates(self) -> list[tuple[np.ndarray, float]]:
        return []


class DangerCost:
    """PDI of world-frame segments from ``hrdanger.edge_costs`` (method §5, §7).

    Args:
      model: an ``hrdanger`` motion model (``StochasticModel``, ``GMM``, ``GMR``, ``MixtureGMR``).
      eps: vicinity radius of the danger index (the engine's default, 0.25 m).
      ds: discretisation step of the PDI sum (the engine's default, 0.1 m).
      combine: several humans, one of the engine's ``COMBINE``: ``"union"`` (default), ``"sum"``
        or ``"mean"`` (method §5).
      horizon: future-region horizon ``T_R`` (the engine's default, 4 s).
      n_max: static cap on the sample points per segment (a constant, so that the engine's
        kernels compile for few shapes; the PDI does not depend on it while
        ``1 + ceil(L / ds) <= n_max``, i.e. for segments up to 6.3 m at ds = 0.1 m).
      dtype: float dtype of the engine call (``None``: JAX's default; float32 is faster).
      timed: the timed danger of method §5b: ``model`` is a ``hd.TimedStochasticModel`` and a
        space-time edge's PDI sums the probability that the person is near each space-time
        sample *at its time* (``hrdanger.timed``), gated by the timed region.
      sampling: how the untimed models sample a space-time edge: ``"spacetime"`` (default,
        method §5b: along its space-time length, so a waiting edge counts its duration) or
        ``"spatial"`` (the paper: along its spatial projection only). The timed cost always
        samples in space-time.
      v_ref: the space-time sampling's reference speed [m/s] (samples every ``ds`` in space
        and ``ds / v_ref`` in time; default the robot's 2 m/s speed limit).
      small_calls: with ``timed``, every call is a few segments (a plan's, judged before it
        is executed: the navigator's ``retime_danger``): the timed engine runs its direct
        kernel only, so :meth:`warm_up` compiles one kernel per human bucket instead of
        thirteen (``TimedEdgeCost``'s ``direct_only``; the same values).
      warm: compile every engine kernel of a human bucket on the first call with it
        (:meth:`warm_up`'s work for that bucket), so that a replanner compiles nothing later
        (default); ``False``: compile what each call runs, when it runs (a few one-off calls:
        a notebook cell, a test). The attribute of that name can be changed later.

    ``hd.edge_costs`` runs fixed-shape kernels, and the first call for each human bucket runs
    ``hd.warm_up``, so a long run compiles everything up front and then nothing.

    Segments come as ``(E, 2)`` (the plane, or ``sampling="spatial"``) or, from a space-time
    planner when :attr:`uses_time` is true, as ``(E, 3)`` rows ``(x, y, t)`` with the times on
    the clock of :meth:`set_humans`'s ``time``.
    """

    def __init__(
        self,
        model,
        eps: float = DEFAULT_EPS,
        ds: float = DEFAULT_DS,
        combine: str = COMBINE[0],
        horizon: float = DEFAULT_HORIZON,
        n_max: int = DEFAULT_N_MAX,
        dtype=None,
        timed: bool = False,
        sampling: str = SAMPLINGS[0],
        v_ref: float = DEFAULT_V_REF,
        small_calls: bool = False,
        warm: bool = True,
    ):
        if sampling not in SAMPLINGS:
            raise ValueError(f"sampling must be one of {', '.join(SAMPLINGS)}, got {sampling!r}")
        if not (np.isfinite(v_ref) and v_ref > 0):
            raise ValueError(f"v_ref must be > 0, got {v_ref!r}")
        if timed and not isinstance(model, hd.TimedStochasticModel):
            raise ValueError(
                "timed=True needs a TimedStochasticModel (hd.load_models()['sm_timed']), got "
                f"{type(model).__name__}"
            )
        if small_calls and not timed:
            raise ValueError("small_calls=True applies to the timed cost only (timed=True)")
        if not timed and isinstance(model, hd.TimedStochasticModel):
            raise ValueError("a TimedStochasticModel needs timed=True (or pass its .sm untimed)")
        if not (np.isfinite(eps) and eps >= 0):
            raise ValueError(f"eps must be finite and >= 0, got {eps!r}")
        if not (np.isfinite(ds) and ds > 0):
            raise ValueError(f"ds must be > 0, got {ds!r}")
        if combine not in COMBINE:
            raise ValueError(f"combine must be one of {', '.join(COMBINE)}, got {combine!r}")
        if int(n_max) < 2:
            raise ValueError(f"n_max must be >= 2, got {n_max!r}")
        if not (np.isfinite(horizon) and horizon > 0):
            raise ValueError(f"horizon must be > 0, got {horizon!r}")
        self.model = model
        self.eps, self.ds, self.combine, self.horizon, self.n_max = eps, ds, combine, horizon, n_max
        self.dtype = jnp.zeros(()).dtype if dtype is None else jnp.dtype(dtype)
        self.timed, self.sampling, self.v_ref = bool(timed), sampling, float(v_ref)
        #: whether a space-time planner passes ``(x, y, t)`` segments (:func:`with_times`)
        self.uses_time = self.timed or sampling == "spacetime"
        # the GMM with the paper's line integral: a density per metre, not a sum over points
        self._line = hd.models.is_line_gmm(model)
        self._t_obs = 0.0
        self.timed_cost = None
        if self.timed:
            self.timed_cost = TimedEdgeCost(
                model,
                eps=eps,
                ds=ds,
                v_ref=v_ref,
                horizon=horizon,
                n_max=n_max,
                combine=combine,
                dtype=dtype,
                warm=warm,
                direct_only=small_calls,
            )
        self._warm = bool(warm)

        def _regions(poses):
            return hd.future_region(model, poses, horizon=horizon)

        self._regions = None if self.timed else jax.jit(_regions)
        self._poses = np.zeros((0, 3))
        self._gates: list[tuple[np.ndarray, float]] = []
        self._local_gate = None  # (centre, radius) of the region's circle in the human frame
        # the engine's caches (region polygon, device-side arguments, warmed kernels), held
        # here so that every call of this cost reuses them
        self._cache = hd.EdgeCostCache()
        # the model with NumPy leaves of the engine's dtype, and the human buckets warmed with
        # it: both as of the model and settings they were made for (_engine_model)
        self._host: tuple = (None, None, None)
        self._warmed: set[tuple] = set()

    def set_humans(self, poses: np.ndarray, time: float | None = None) -> None:
        """The people ``poses (H, 3)`` of the next calls, observed at ``time`` (the clock of the
        segments' times; only the timed cost uses it)."""
        poses = check_poses(poses)
        if time is not None:
            if not np.isfinite(time):
                raise ValueError(f"set_humans: time must be finite, got {time!r}")
            self._t_obs = float(time)
        self._poses = poses
        self._gates = []
        if poses.shape[0]:
            (cx, cy), r = self._human_frame_gate()
            co, si = np.cos(poses[:, 2]), np.sin(poses[:, 2])
            centres = np.c_[poses[:, 0] + co * cx - si * cy, poses[:, 1] + si * cx + co * cy]
            self._gates = [(c, r) for c in centres]

    def _human_frame_gate(self) -> tuple[np.ndarray, float]:
        """The bounding circle of the future region in the human frame. The region is one
        polygon in the human frame, moved to each pose (method §5): its circle is computed once
        and moved along with the poses."""
        if self._local_gate is None and self.timed:
            # the timed region: the box that holds every n_sigma box of the position over the
            # prediction (hrdanger.timed.timed_region_extent); its circle pre-selects, the
            # engine's per-pair timed gate decides
            lo, hi, half = hd_timed.timed_region_extent(self.model, self.horizon, self.eps)
            c = np.array([0.5 * (lo + hi), 0.0])
            r = float(np.hypot(0.5 * (hi - lo), half)) * (1 + 1e-5) + 1e-4
            self._local_gate = (c, r)
        if self._local_gate is None:
            poly = np.asarray(self._regions(jnp.zeros((1, 3), self.dtype)))[0]
            poly = poly.astype(float)
            lo, hi = poly.min(axis=0), poly.max(axis=0)
            c = 0.5 * (lo + hi)
            # Slack for float32 vertices and frame changes: a gate never cuts a nonzero PDI.
            r = float(np.max(np.linalg.norm(poly - c, axis=1))) * (1 + 1e-5) + 1e-4
            self._local_gate = (c, r)
        return self._local_gate

    def warm_up(self, max_humans: int) -> None:
        """Compile, before a run, everything its ticks can need for up to ``max_humans``
        people at once: the region polygon and the engine's kernels of every human bucket
        (``hd.warm_up`` for 1, 2, 4, ... and ``max_humans``: each bucket holds a power of two,
        and an already warm configuration costs a lookup)."""
        if max_humans < 1:
            return
        self._human_frame_gate()
        n = 1
        sizes = []
        while n < max_humans:
            sizes.append(n)
            n *= 2
        sizes.append(int(max_humans))
        if self.timed:
            # every bucket, not only the largest: a tick with fewer people than max_humans
            # runs a smaller bucket's kernels (a warm bucket costs a lookup)
            for h in sizes:
                self.timed_cost.warm_up(h)
            return
        for h in sizes:
            hd.warm_up(
                self.model,
                h,
                dtype=np.dtype(self.dtype.name),
                combine=self.combine,
                horizon=self.horizon,
                n_max=self.n_max,
                cache=self._cache,
            )
        if self.uses_time and self._line:
            # the point term of waiting edges (pdi_start), for the waiting-edge buckets a
            # tick meets (up to 1,024 at once; more compile once per bucket)
            npdt = np.dtype(self.dtype.name)
            for hb in sorted({hd.bucket_size(h, 16) for h in sizes}):
                for n in (64, 128, 256, 512, 1024):
                    hd_timed.gmm_density_at(
                        self.model,
                        np.zeros((n, 2), npdt),
                        np.full((hb, 3), 1e6, npdt),
                        eps=self.eps,
                        combine="sum" if self.combine == "mean" else self.combine,
                        horizon=self.horizon,
                    ).block_until_ready()

    @property
    def warm(self) -> bool:
        """Whether a call warms its human bucket first (the constructor's ``warm``)."""
        return self._warm

    @warm.setter
    def warm(self, value: bool) -> None:
        self._warm = bool(value)
        if self.timed_cost is not None:
            self.timed_cost.warm = self._warm

    def gates(self) -> list[tuple[np.ndarray, float]]:
        return list(self._gates)

    def pdi(self, starts: np.ndarray, ends: np.ndarray) -> np.ndarray:
        return self.pdi_start(starts, ends)()

    def _engine_model(self, dtype: np.dtype):
        """:attr:`model` with NumPy leaves of ``dtype``, as the engine's eager path takes it:
        converted once per model and dtype, not every call (rebuilding a model validates each
        field). A new model also forgets the human buckets warmed with the old one."""
        model, dt, host = self._host
        if model is not self.model or dt != dtype:
            host = jax.tree.map(lambda x: np.asarray(x, dtype), self.model)
            self._host = (self.model, dtype, host)
            self._warmed = set()
        return host

    def pdi_start(self, starts: np.ndarray, ends: np.ndarray) -> Callable[[], np.ndarray]:
        """:meth:`pdi` without waiting: returns a function that waits for the engine and
        returns the ``(E,)`` PDI, so the planner can test collisions while the kernels run."""
        starts = np.asarray(starts, dtype=float)
        ends = np.asarray(ends, dtype=float)
        dim = starts.shape[-1] if starts.ndim == 2 else 2
        if dim not in (2, 3) or ends.shape != starts.shape:
            raise ValueError(
                f"segments must be (E, 2) or (E, 3) with (x, y, t), got {starts.shape} and "
                f"{ends.shape}"
            )
        e = starts.shape[0]
        h = self._poses.shape[0]
        if self.timed and dim != 3:
            raise ValueError(
                "the timed danger cost needs space-time segments (E, 3) rows (x, y, t); got "
                f"{starts.shape}"
            )
        if e == 0 or h == 0:
            return lambda: np.zeros(e)
        if self.timed:
            return self.timed_cost.start(starts, ends, self._poses, self._t_obs)
        scale = None
        if dim == 3:
            dur = ends[:, 2] - starts[:, 2]
            if self.sampling == "spacetime":
                scale = hd_timed.spacetime_scale(
                    "line" if self._line else hd.models.model_kind(self.model),
                    row_norms(ends[:, :2] - starts[:, :2]),
                    dur,
                    self.ds,
                    self.n_max,
                    self.v_ref,
                )
                scale = np.asarray(scale, dtype=float)
            starts, ends = starts[:, :2], ends[:, :2]
        npdt = np.dtype(self.dtype.name)
        model = self._engine_model(npdt)
        bucket = (
            hd.bucket_size(h, 16),
            npdt.str,
            self.combine,
            float(self.horizon),
            self.n_max,
            bool(jax.config.jax_enable_x64),
        )
        if self._warm and bucket not in self._warmed:
            # compile every engine kernel this configuration can need now, not in the middle
            # of a replanning tick the first time an edge meets, say, five regions (a warm
            # configuration is remembered here: the engine's own lookup costs ~40 us a call)
            hd.warm_up(
                model,
                h,
                dtype=npdt,
                combine=self.combine,
                horizon=self.horizon,
                n_max=self.n_max,
                cache=self._cache,
            )
            self._warmed.add(bucket)
        finish = hd.edge_costs_start(
            model,
            starts.astype(npdt),
            ends.astype(npdt),
            self._poses.astype(npdt),
            eps=self.eps,
            ds=self.ds,
            combine=self.combine,
            horizon=self.horizon,
            n_max=self.n_max,
            cache=self._cache,
        )
        if scale is None:
            return Pending(lambda: np.asarray(finish()[1], dtype=float), finish.advance)
        point = None
        if self._line:
            # the line-integral GMM's PDI is 0 on a waiting edge: its space-time PDI there
            # is the danger density at the point times the space-time length
            wait = np.flatnonzero(np.all(starts == ends, axis=1))
            if wait.size:
                span = self.v_ref * np.abs(dur[wait])
                # padded to power-of-two buckets (points and people; padded people far away,
                # outside every region), so a changing number of waiting edges compiles a
                # bounded number of times
                pts = np.zeros((hd.bucket_size(wait.size), 2), npdt)
                pts[: wait.size] = starts[wait]
                hum = np.full((hd.bucket_size(h, 16), 3), 1e6, npdt)
                hum[:h] = self._poses
                dens = hd_timed.gmm_density_at(
                    self.model,
                    pts,
                    hum,
                    eps=self.eps,
                    combine="sum" if self.combine == "mean" else self.combine,
                    horizon=self.horizon,
                )
                point = (wait, span / (h if self.combine == "mean" else 1.0), dens)

        def done() -> np.ndarray:
            out = scale * np.asarray(finish()[1], dtype=float)
            if point is not None:
                wait, span, dens = point
                out[wait] = span * np.asarray(dens, dtype=float)[: wait.size]
            return out

        return Pending(done, finish.advance)


class RadialDangerCost:
    """NumPy stand-in danger: ``PDI = sum_i w exp(-|x_i - h|^2 / (2 s^2))`` over the sample
    points ``x_i`` of method §5 (``N = 1 + ceil(L / ds)``), summed over humans, and exactly 0 for
    a segment that misses the disc of radius ``cutoff`` around every human (the gating)."""

    def __init__(
        self, weight: float = 1.0, sigma: float = 0.5, cutoff: float = 1.5, ds: float = DEFAULT_DS
    ):
        self.weight, self.sigma, self.cutoff, self.ds = weight, sigma, cutoff, ds
        self._poses = np.zeros((0, 3))

    def set_humans(self, poses: np.ndarray) -> None:
        self._poses = np.asarray(poses, dtype=float).reshape(-1, 3)

    def gates(self) -> list[tuple[np.ndarray, float]]:
        return [(p[:2].copy(), self.cutoff) for p in self._poses]

    def pdi_start(self, starts: np.ndarray, ends: np.ndarray) -> Callable[[], np.ndarray]:
        values = self.pdi(starts, ends)
        return lambda: values

    def pdi(self, starts: np.ndarray, ends: np.ndarray) -> np.ndarray:
        a = np.asarray(starts, dtype=float).reshape(-1, 2)
        b = np.asarray(ends, dtype=float).reshape(-1, 2)
        out = np.zeros(a.shape[0])
        if a.shape[0] == 0 or self._poses.shape[0] == 0:
            return out
        n = 1 + np.ceil(np.linalg.norm(b - a, axis=1) / self.ds).astype(int)
        nmax = int(n.max())
        k = np.arange(nmax)[None, :]
        frac = np.where(n[:, None] > 1, k / np.maximum(n[:, None] - 1, 1), 0.0)
        valid = k < n[:, None]
        pts = a[:, None, :] + frac[..., None] * (b - a)[:, None, :]
        for h in self._poses:
            near = point_segment_distance(h[:2], a, b) <= self.cutoff
            d2 = np.sum((pts - h[:2]) ** 2, axis=-1)
            val = np.where(valid, self.weight * np.exp(-d2 / (2 * self.sigma**2)), 0.0).sum(axis=1)
            out += np.where(near, val, 0.0)
        return out
