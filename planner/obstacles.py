"""Obstacles of the planar workspace and batched collision checks (method §8).

Every obstacle is checked against the robot disc: a point is in collision when it lies within
``robot_radius`` of the obstacle (the obstacle inflated by the robot radius, method §8 **choice**
0.2 m), a straight segment when any of its points is. All checks take batches of points or
segments as NumPy arrays; there is no per-edge Python loop.

Shapes: points ``(N, 2)``, segments as two arrays ``a (E, 2)``, ``b (E, 2)``.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from planner.arrays import take_rows
from planner.constants import HUMAN_DEPTH, HUMAN_WIDTH

__all__ = [
    "Disc",
    "Polygon",
    "HumanRect",
    "HumanRects",
    "points_in_collision",
    "segments_in_collision",
    "human_pair_hits",
    "humans_hit",
    "humans_hit_boxed",
    "humans_contain",
    "point_segment_distance",
    "human_rect_vertices",
    "check_poses",
]


def point_segment_distance(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Distance from points ``p (..., 2)`` to segments ``[a, b]`` (broadcast, ``(..., 2)``)."""
    d = b - a
    # Dot products of the last axis written out: the bits of einsum("...i,...i->...")
    # (p0 + p1, each product rounded), about three times faster on broadcast operands
    dd = _dot2(d, d)
    # A zero-length segment is a point: guard the division instead of producing NaN.
    t = _dot2(p - a, d) / np.where(dd > 0.0, dd, 1.0)
    t = np.clip(np.where(dd > 0.0, t, 0.0), 0.0, 1.0)
    q = p - (a + t[..., None] * d)
    return np.sqrt(_dot2(q, q))


def _dot2(u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """``u . v`` over the last axis of length 2 (broadcast): ``u0 v0 + u1 v1``."""
    return u[..., 0] * v[..., 0] + u[..., 1] * v[..., 1]


def _cross(u: np.ndarray, v: np.ndarray) -> np.ndarray:
    return u[..., 0] * v[..., 1] - u[..., 1] * v[..., 0]


def _segments_cross(a, b, c, d) -> np.ndarray:
    """Whether segments ``[a, b]`` and ``[c, d]`` intersect (broadcast; touching counts)."""
    r = b - a
    s = d - c
    denom = _cross(r, s)
    qp = c - a
    with np.errstate(divide="ignore", invalid="ignore"):
        t = _cross(qp, s) / denom
        u = _cross(qp, r) / denom
    proper = (denom != 0.0) & (t >= 0.0) & (t <= 1.0) & (u >= 0.0) & (u <= 1.0)
    # Parallel (or degenerate) pairs are caught by the endpoint-distance test of the callers.
    return proper


def _inside(p: np.ndarray, pa: np.ndarray, pb: np.ndarray) -> np.ndarray:
    """Even-odd point-in-polygon test of points ``p (N, 2)`` against polygons with edges
    ``pa -> pb`` (``(1, V, 2)``: one polygon for all points, or ``(N, V, 2)``: one per point)."""
    py = p[:, None, 1]
    px = p[:, None, 0]
    straddle = (pa[..., 1] > py) != (pb[..., 1] > py)
    with np.errstate(divide="ignore", invalid="ignore"):
        xint = pa[..., 0] + (py - pa[..., 1]) * (pb[..., 0] - pa[..., 0]) / (
            pb[..., 1] - pa[..., 1]
        )
    crossings = straddle & (px < xint)
    return (np.count_nonzero(crossings, axis=1) % 2) == 1


def _polygon_hits(
    a: np.ndarray, b: np.ndarray, pa: np.ndarray, pb: np.ndarray, margin: float
) -> np.ndarray:
    """Segments ``[a, b]`` (``(E, 2)`` each) meeting polygons with edges ``pa -> pb``
    (``(1, V, 2)`` or ``(E, V, 2)``, as :func:`_inside`) inflated by ``margin`` -> ``(E,)``.
    Elementwise operations only, so one pair gives the same bits in any batch."""
    sa = a[:, None, :]
    sb = b[:, None, :]
    cross = _segments_cross(sa, sb, pa, pb).any(axis=1)
    # Not crossing: the distance between two segments is attained at an endpoint.
    d = np.minimum(
        np.minimum(point_segment_distance(sa, pa, pb), point_segment_distance(sb, pa, pb)),
        np.minimum(point_segment_distance(pa, sa, sb), point_segment_distance(pb, sa, sb)),
    ).min(axis=1)
    return cross | (d <= margin) | _inside(a, pa, pb)


class Disc:
    """A disc obstacle ``|x - center| <= radius`` (before inflation by the robot radius)."""

    def __init__(self, center: Sequence[float], radius: float):
        c = np.asarray(center, dtype=float)
        if c.shape != (2,) or not np.all(np.isfinite(c)):
            raise ValueError(f"Disc center must be 2 finite numbers, got {center!r}")
        if not np.isfinite(radius) or radius < 0.0:
            raise ValueError(f"Disc radius must be finite and >= 0, got {radius!r}")
        self.center = c
        self.radius = float(radius)

    def bounding_circle(self) -> tuple[np.ndarray, float]:
        """Centre and radius of a circle holding the obstacle (for spatial gating)."""
        return self.center, self.radius

    def contains(self, p: np.ndarray, margin: float = 0.0) -> np.ndarray:
        """Points ``(N, 2)`` within ``margin`` of the disc -> ``(N,)`` bool."""
        p = np.asarray(p, dtype=float)
        return np.linalg.norm(p - self.center, axis=-1) <= self.radius + margin

    def hits(self, a: np.ndarray, b: np.ndarray, margin: float = 0.0) -> np.ndarray:
        """Segments ``[a, b]`` (``(E, 2)`` each) passing within ``margin`` -> ``(E,)`` bool."""
        return point_segment_distance(self.center, a, b) <= self.radius + margin

    def __repr__(self) -> str:
        return f"Disc(center={self.center.tolist()}, radius={self.radius})"


class Polygon:
    """A simple polygon obstacle given by its vertices ``(V, 2)`` (either orientation).

    Vertices are stored counter-clockwise. Convexity is not required: containment uses the
    even-odd rule and segment tests use edge crossings plus edge distances.
    """

    def __init__(self, vertices: Sequence[Sequence[float]]):
        v = np.asarray(vertices, dtype=float)
        if v.ndim != 2 or v.shape[1] != 2 or v.shape[0] < 3:
            raise ValueError(f"Polygon vertices must have shape (V>=3, 2), got {v.shape}")
        if not np.all(np.isfinite(v)):
            raise ValueError(f"Polygon vertices must be finite, got {vertices!r}")
        area2 = np.sum(_cross(v, np.roll(v, -1, axis=0)))
        if area2 == 0.0:
            raise ValueError(f"Polygon vertices enclose no area: {vertices!r}")
        self.vertices = v if area2 > 0 else v[::-1].copy()
        self._a = self.vertices
        self._b = np.roll(self.vertices, -1, axis=0)
        c = 0.5 * (self.vertices.min(axis=0) + self.vertices.max(axis=0))
        self._circle = (c, float(np.max(np.linalg.norm(self.vertices - c, axis=1))))

    def bounding_circle(self) -> tuple[np.ndarray, float]:
        """Centre and radius of a circle holding the obstacle (for spatial gating)."""
        return self._circle

    def contains(self, p: np.ndarray, margin: float = 0.0) -> np.ndarray:
        """Points ``(N, 2)`` inside the polygon or within ``margin`` of it -> ``(N,)`` bool."""
        p = np.atleast_2d(np.asarray(p, dtype=float))
        d = point_segment_distance(p[:, None, :], self._a[None], self._b[None]).min(axis=1)
        return _inside(p, self._a[None], self._b[None]) | (d <= margin)

    def hits(self, a: np.ndarray, b: np.ndarray, margin: float = 0.0) -> np.ndarray:
        """Segments ``[a, b]`` (``(E, 2)`` each) meeting the polygon inflated by ``margin``
        -> ``(E,)`` bool."""
        a = np.atleast_2d(np.asarray(a, dtype=float))
        b = np.atleast_2d(np.asarray(b, dtype=float))
        if a.shape[0] == 0:
            return np.zeros(0, dtype=bool)
        # Exact pre-filter: a segment farther than margin from the bounding circle misses.
        c, rad = self._circle
        maybe = point_segment_distance(c, a, b) <= rad + margin
        out = np.zeros(a.shape[0], dtype=bool)
        if np.any(maybe):
            out[maybe] = _polygon_hits(a[maybe], b[maybe], self._a[None], self._b[None], margin)
        return out

    def __repr__(self) -> str:
        return f"Polygon(vertices={self.vertices.tolist()})"


class HumanRect(Polygon):
    """A pedestrian as a rectangle: ``width`` (0.5 m) across and ``depth`` (0.3 m) along the
    walking direction ``theta`` of its pose ``(x, y, theta)`` (method §8)."""

    def __init__(
        self, pose: Sequence[float], width: float = HUMAN_WIDTH, depth: float = HUMAN_DEPTH
    ):
        pose = np.asarray(pose, dtype=float)
        if pose.shape != (3,) or not np.all(np.isfinite(pose)):
            raise ValueError(f"HumanRect pose must be 3 finite numbers (x, y, theta), got {pose!r}")
        self.pose = pose
        super().__init__(human_rect_vertices(pose[None], width, depth)[0])


class HumanRects(Sequence):
    """The pedestrian rectangles of poses ``(H, 3)``, built in one batch: a sequence of
    :class:`HumanRect` (item ``i`` is the one ``HumanRect(poses[i])`` gives, bit for bit, made
    when first asked for) that holds the arrays the batched tests read (:func:`rect_arrays`):
    bounding-circle centres ``(H, 2)`` and radii ``(H,)``, edge starts and ends ``(H, 4, 2)``.

    A replanning tick builds one per call of ``set_humans``: with 40 people in view,
    ``HumanRect`` one by one (``Polygon``'s checks and circle per person) cost about 5 ms of
    CPU a tick, and every batched test stacked the rectangles' arrays again."""

    def __init__(self, poses: np.ndarray, width: float = HUMAN_WIDTH, depth: float = HUMAN_DEPTH):
        poses = check_poses(poses)
        if not (width > 0.0 and depth > 0.0):
            raise ValueError(f"HumanRects: width and depth must be > 0, got {width}, {depth}")
        self.poses = poses
        va = human_rect_vertices(poses, width, depth)  # counter-clockwise, as Polygon keeps
        vb = np.roll(va, -1, axis=1)
        # Polygon's bounding circle, with the same operations per rectangle
        cen = 0.5 * (va.min(axis=1) + va.max(axis=1))
        rad = np.max(np.linalg.norm(va - cen[:, None, :], axis=2), axis=1)
        self.arrays = (cen, rad, va, vb)
        self._items: dict[int, HumanRect] = {}

    def __len__(self) -> int:
        return self.poses.shape[0]

    def __getitem__(self, i):
        if isinstance(i, slice):
            return [self[j] for j in range(*i.indices(len(self)))]
        n = len(self)
        if not -n <= i < n:
            raise IndexError(f"HumanRects index {i} out of range for {n} rectangles")
        i = int(i) % n
        if i not in self._items:
            cen, rad, va, vb = self.arrays
            h = HumanRect.__new__(HumanRect)  # the arrays are Polygon's own, already built
            h.pose = self.poses[i]
            h.vertices = h._a = va[i]
            h._b = vb[i]
            h._circle = (cen[i], float(rad[i]))
            self._items[i] = h
        return self._items[i]

    def __add__(self, other) -> list:
        return list(self) + list(other)  # as the list of rectangles it stands for

    def __radd__(self, other) -> list:
        return list(other) + list(self)


def check_poses(poses) -> np.ndarray:
    """Pedestrian poses (the argument of the ``set_humans`` methods) as a finite ``(H, 3)``
    float array of ``(x, y, theta)`` rows; an empty input is ``(0, 3)``."""
    poses = np.asarray(poses, dtype=float)
    if poses.size == 0:
        poses = poses.reshape(0, 3)
    if poses.ndim != 2 or poses.shape[1] != 3:
        raise ValueError(f"set_humans: poses must have shape (H, 3), got {poses.shape}")
    if not np.all(np.isfinite(poses)):
        raise ValueError(f"set_humans: poses must be finite, got {poses!r}")
    return poses


def human_rect_vertices(
    poses: np.ndarray, width: float = HUMAN_WIDTH, depth: float = HUMAN_DEPTH
) -> np.ndarray:
    """Counter-clockwise corners ``(H, 4, 2)`` of pedestrian rectangles at ``poses (H, 3)``."""
    poses = np.asarray(poses, dtype=float)
    c, s = np.cos(poses[:, 2]), np.sin(poses[:, 2])
    ln = np.stack([c, s], axis=-1)  # walking direction
    lt = np.stack([-s, c], axis=-1)  # to the left
    hd, hw = 0.5 * depth, 0.5 * width
    corners = np.array([[-hd, -hw], [hd, -hw], [hd, hw], [-hd, hw]])
    return (
        poses[:, None, :2]
        + corners[None, :, 0:1] * ln[:, None, :]
        + corners[None, :, 1:2] * lt[:, None, :]
    )


def points_in_collision(points: np.ndarray, obstacles, robot_radius: float) -> np.ndarray:
    """``(N, 2)`` points -> ``(N,)`` bool: inside any obstacle inflated by ``robot_radius``."""
    points = np.atleast_2d(np.asarray(points, dtype=float))
    out = np.zeros(points.shape[0], dtype=bool)
    for ob in obstacles:
        out |= ob.contains(points, robot_radius)
    return out


def segments_in_collision(
    a: np.ndarray, b: np.ndarray, obstacles, robot_radius: float
) -> np.ndarray:
    """Segments ``[a, b]`` (``(E, 2)`` each) -> ``(E,)`` bool: touching any inflated obstacle."""
    a = np.atleast_2d(np.asarray(a, dtype=float))
    b = np.atleast_2d(np.asarray(b, dtype=float))
    out = np.zeros(a.shape[0], dtype=bool)
    for ob in obstacles:
        out |= ob.hits(a, b, robot_radius)
    return out


def human_pair_hits(
    a: np.ndarray, b: np.ndarray, which: np.ndarray, humans: Sequence[HumanRect], margin: float
) -> np.ndarray:
    """Segment-pedestrian pairs in one batch: ``(k,)`` bool, whether segment ``[a[i], b[i]]``
    (``(k, 2)`` each) meets the rectangle ``humans[which[i]]`` inflated by ``margin``.

    The same flags, bit for bit, as ``humans[which[i]].hits(a[i], b[i], margin)`` and so as
    :func:`segments_in_collision`: the same elementwise operations (bounding-circle pre-filter,
    edge crossings, end point distances, even-odd containment) on per-pair vertex arrays
    ``(k, 4, 2)``. A pair is a hit without the full test when the segment passes within
    ``margin + in-radius`` of the rectangle's centre, less 1e-7 m: it then comes within
    ``margin`` of the rectangle with the in-radius (0.15 m for a pedestrian) to spare, far beyond
    rounding. Of the pairs in the band between the in-radius and the bounding circle, those
    that clearly miss or clearly meet the rectangle in its own frame are decided there
    (:func:`_box_pair_filter`, by the same 1e-7 m); the full test runs on the rest, the segments
    that pass by a corner. Callers choose the pairs (e.g. by overlapping bounding boxes): every
    segment against every rectangle is ``which = np.repeat(np.arange(H), E)`` with tiled
    segments.
    """
    a = np.asarray(a, dtype=float).reshape(-1, 2)
    b = np.asarray(b, dtype=float).reshape(-1, 2)
    which = np.asarray(which, dtype=np.int64)
    if which.size == 0:
        return np.zeros(0, dtype=bool)
    cen, rad, va, vb = rect_arrays(humans)
    # in-radius about the centre (a rectangle holds the disc of that radius about its centre)
    inr = point_segment_distance(cen[:, None, :], va, vb).min(axis=1)
    d0 = point_segment_distance(take_rows(cen, which), a, b)
    sure = d0 <= margin + inr[which] - 1e-7
    maybe = (d0 <= rad[which] + margin) & ~sure  # Polygon.hits's own exact pre-filter
    out = sure
    if np.any(maybe):
        idx = np.flatnonzero(maybe)
        decided, hit = _box_pair_filter(
            take_rows(a, idx), take_rows(b, idx), which[idx], va, margin
        )
        out[idx[hit]] = True
        rest = idx[~decided]
        if rest.size:
            w = which[rest]
            out[rest] = _polygon_hits(
                take_rows(a, rest), take_rows(b, rest), take_rows(va, w), take_rows(vb, w), margin
            )
    return out


#: Distance (m) by which :func:`_box_pair_filter` keeps clear of a rectangle's inflated
#: boundary: far beyond the rounding of either test (about 1e-15 m on a plaza's coordinates).
_BOX_TOL = 1e-7


def _segments_meet_boxes(mx, my, hx, hy, X, Y) -> np.ndarray:
    """Whether segments of midpoint ``(mx, my)`` and half-extent ``(hx, hy)`` meet the closed
    boxes ``[-X, X] x [-Y, Y]`` (all ``(k,)``): the separating-axis test, whose axes in the
    plane are the box's two and the segment's normal (exact for a convex box and a segment)."""
    ahx, ahy = np.abs(hx), np.abs(hy)
    return (
        (np.abs(mx) <= X + ahx)
        & (np.abs(my) <= Y + ahy)
        & (np.abs(mx * hy - my * hx) <= X * ahy + Y * ahx)
    )


def _box_pair_filter(
    a: np.ndarray, b: np.ndarray, which: np.ndarray, va: np.ndarray, margin: float
) -> tuple[np.ndarray, np.ndarray]:
    """The pairs of :func:`human_pair_hits` that its bounding-circle band leaves open, decided
    where the answer is sure: ``(decided, hit)``, ``(k,)`` bool each (``hit`` only where
    decided). ``va (H, 4, 2)``: the polygons' vertices; only rectangles are decided.

    In a rectangle's own frame (half-sides ``X``, ``Y``) the rectangle inflated by ``margin``
    lies inside the box of half-sides ``X + margin``, ``Y + margin``, and holds the two boxes
    of half-sides ``(X + margin, Y)`` and ``(X, Y + margin)``. A segment that misses the outer
    box grown by ``_BOX_TOL`` passes farther than ``margin + _BOX_TOL`` from the rectangle; one
    that meets an inner box shrunk by ``_BOX_TOL`` comes within ``margin - _BOX_TOL``. Either
    way the exact test (:func:`_polygon_hits`) gives the same flag, as its rounding is far
    below ``_BOX_TOL``; only the segments that pass by a corner, within the gap between the
    boxes, are left to it."""
    k = which.shape[0]
    if va.shape[1] != 4:  # not quadrilaterals: every pair is left to the full test
        return np.zeros(k, dtype=bool), np.zeros(k, dtype=bool)
    o = va[:, 0]
    u = va[:, 1] - o
    w = va[:, 3] - o
    lu = np.sqrt(_dot2(u, u))
    lw = np.sqrt(_dot2(w, w))
    lu_ok = np.where(lu > 0.0, lu, 1.0)
    lw_ok = np.where(lw > 0.0, lw, 1.0)
    # a rectangle: perpendicular sides from vertex 0, and its far vertex where they close it
    scale = lu + lw
    rect = (
        (lu > 0.0)
        & (lw > 0.0)
        & (np.abs(_dot2(u, w)) <= 1e-12 * lu_ok * lw_ok)
        & np.all(np.abs(va[:, 2] - (o + u + w)) <= 1e-12 * scale[:, None], axis=1)
    )
    c = o + 0.5 * (u + w)
    eu = u / lu_ok[:, None]
    ew = w / lw_ok[:, None]
    X, Y = 0.5 * lu, 0.5 * lw
    # the segments in their rectangle's frame: midpoint and half-extent
    cw, euw, eww = take_rows(c, which), take_rows(eu, which), take_rows(ew, which)
    m = 0.5 * (a + b) - cw
    h = 0.5 * (b - a)
    mx, my = _dot2(m, euw), _dot2(m, eww)
    hx, hy = _dot2(h, euw), _dot2(h, eww)
    Xw, Yw = X[which], Y[which]
    t = _BOX_TOL
    far = ~_segments_meet_boxes(mx, my, hx, hy, Xw + margin + t, Yw + margin + t)
    inner_x = (Xw + margin - t, np.maximum(Yw - t, 0.0))
    inner_y = (np.maximum(Xw - t, 0.0), Yw + margin - t)
    near = _segments_meet_boxes(mx, my, hx, hy, *inner_x) | _segments_meet_boxes(
        mx, my, hx, hy, *inner_y
    )
    rect_w = rect[which]
    return rect_w & (far | near), rect_w & near


def rect_arrays(humans: Sequence[Polygon]):
    """Bounding-circle centres ``(H, 2)`` and radii ``(H,)``, edge starts and ends ``(H, V, 2)``
    of polygons with the same number of vertices (pedestrian rectangles)."""
    if isinstance(humans, HumanRects):
        return humans.arrays  # built with the rectangles, once per set_humans
    cen = np.array([h._circle[0] for h in humans])
    rad = np.array([h._circle[1] for h in humans])
    return cen, rad, np.stack([h._a for h in humans]), np.stack([h._b for h in humans])


def humans_hit(a: np.ndarray, b: np.ndarray, humans: Sequence[HumanRect], margin: float):
    """``segments_in_collision(a, b, humans, margin)`` for pedestrian rectangles, bit for bit,
    without a loop over the people: every (segment, pedestrian) pair in one batch of
    :func:`human_pair_hits`. ``a, b (E, 2)`` -> ``(E,)`` bool."""
    a = np.asarray(a, dtype=float).reshape(-1, 2)
    b = np.asarray(b, dtype=float).reshape(-1, 2)
    e, h = a.shape[0], len(humans)
    if e == 0 or h == 0:
        return np.zeros(e, dtype=bool)
    which = np.repeat(np.arange(h), e)
    hit = human_pair_hits(np.tile(a, (h, 1)), np.tile(b, (h, 1)), which, humans, margin)
    return hit.reshape(h, e).any(axis=0)


def circle_boxes_meet_segment_boxes(
    a: np.ndarray, b: np.ndarray, centres: np.ndarray, radii: np.ndarray
) -> np.ndarray:
    """``(C, E)`` bool: whether the bounding box of circle ``j`` (``centres (C, 2)``, ``radii
    (C,)``) overlaps that of segment ``[a[i], b[i]]`` (``(E, 2)`` each), for all pairs at once
    (no loop over the circles). A necessary condition for the segment to come within the
    radius of the centre: the cheap first pass of the batched pedestrian and gate tests."""
    lo, hi = np.minimum(a, b)[None], np.maximum(a, b)[None]
    c_lo = (centres - radii[:, None])[:, None, :]
    c_hi = (centres + radii[:, None])[:, None, :]
    return np.all((lo <= c_hi) & (hi >= c_lo), axis=2)


def humans_hit_boxed(a: np.ndarray, b: np.ndarray, humans, robot_radius: float) -> np.ndarray:
    """``humans_hit(a, b, humans, robot_radius)`` (``(E,)`` bool, the same flags: the same
    exact pair test, :func:`~planner.obstacles.human_pair_hits`) for a batch of segments
    spread over the scene: only the (segment, pedestrian) pairs whose bounding boxes overlap
    (the segment's, and the inflated bounding circle's) are tested."""
    e = a.shape[0]
    out = np.zeros(e, dtype=bool)
    if e == 0 or not humans:
        return out
    cen, rad, _, _ = rect_arrays(humans)
    # pedestrian-major, as the pairs are tested
    w, i = np.nonzero(circle_boxes_meet_segment_boxes(a, b, cen, rad + robot_radius))
    if i.size:
        hit = human_pair_hits(a[i], b[i], w, humans, robot_radius)
        out[i[hit]] = True
    return out


def humans_contain(points: np.ndarray, humans: Sequence[HumanRect], margin: float):
    """``points_in_collision(points, humans, margin)`` for pedestrian rectangles, bit for bit
    (``Polygon.contains``'s operations on every (point, pedestrian) pair at once, those farther
    than ``margin`` from the bounding circle skipped). ``points (N, 2)`` -> ``(N,)`` bool."""
    p = np.asarray(points, dtype=float).reshape(-1, 2)
    out = np.zeros(p.shape[0], dtype=bool)
    if p.shape[0] == 0 or len(humans) == 0:
        return out
    cen, rad, va, vb = rect_arrays(humans)
    d2 = np.sum((p[:, None, :] - cen[None]) ** 2, axis=2)
    i, j = np.nonzero(d2 <= ((rad + margin) * (1 + 1e-9) + 1e-12) ** 2)  # a superset
    if i.size:
        q = p[i]
        d = point_segment_distance(q[:, None, :], va[j], vb[j]).min(axis=1)
        hit = _inside(q, va[j], vb[j]) | (d <= margin)
        out[i[hit]] = True
    return out
