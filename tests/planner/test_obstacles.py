"""Batched collision checks against brute force: dense sampling of each segment, and
matplotlib's point-in-path test as an independent polygon reference."""

import numpy as np
import pytest
from matplotlib.path import Path

from planner import Disc, HumanRect, Polygon
from planner.obstacles import (
    HumanRects,
    _box_pair_filter,
    human_pair_hits,
    humans_contain,
    humans_hit,
    humans_hit_boxed,
    points_in_collision,
    rect_arrays,
    segments_in_collision,
)

R = 0.2
BENCH = [(-0.618, -10.065), (-0.719, -7.755), (-1.306, -7.737), (-1.301, -10.015)]


def _dense_distance_to_polygon(pts, poly):
    """Brute force: 0 inside (matplotlib), else the min distance to edges sampled at 1500 points."""
    v = np.asarray(poly)
    w = np.roll(v, -1, axis=0)
    s = np.linspace(0, 1, 1500)[:, None, None]  # spacing <= 1.6 mm on these edges
    edge_pts = (v[None] + s * (w - v)[None]).reshape(-1, 2)
    d = np.min(np.linalg.norm(pts[:, None, :] - edge_pts[None], axis=-1), axis=1)
    inside = Path(v).contains_points(pts)
    return np.where(inside, 0.0, d)


def test_polygon_contains_matches_matplotlib_and_brute_force():
    rng = np.random.default_rng(0)
    pts = rng.uniform([-2, -11], [0, -7], size=(2000, 2))
    ob = Polygon(BENCH)
    d = _dense_distance_to_polygon(pts, BENCH)
    got = ob.contains(pts, R)
    sure = np.abs(d - R) > 1e-3  # away from the sampled boundary's resolution
    np.testing.assert_array_equal(got[sure], (d <= R)[sure])
    np.testing.assert_array_equal(ob.contains(pts, 0.0), Path(np.array(BENCH)).contains_points(pts))


def test_segment_checks_match_dense_sampling():
    rng = np.random.default_rng(1)
    obstacles = [Polygon(BENCH), Disc((-0.957, -5.126), 0.2), HumanRect((0.5, -6.0, 0.7))]
    a = rng.uniform([-3, -11], [2, -4], size=(1500, 2))
    b = a + rng.normal(0, 1.0, size=a.shape)
    got = segments_in_collision(a, b, obstacles, R)
    s = np.linspace(0, 1, 400)
    pts = (a[:, None, :] + s[None, :, None] * (b - a)[:, None, :]).reshape(-1, 2)
    # Reference: the exact point test on 400 points per segment, with a margin for spacing.
    step = np.linalg.norm(b - a, axis=1) / 399
    hit_lo = points_in_collision(pts, obstacles, R).reshape(-1, 400).any(axis=1)
    hit_hi = (
        np.stack([points_in_collision(pts, obstacles, R + h) for h in (0.01,)])
        .reshape(-1, 400)
        .any(axis=1)
    )
    sure = step < 0.005
    # Dense sampling can only miss hits, so: sampled hit => hit; no hit at R + 1 cm => no hit.
    assert np.all(got[hit_lo])
    assert not np.any(got[sure & ~hit_hi])
    assert hit_lo.sum() > 100 and (~hit_hi).sum() > 100


def test_batched_pedestrian_hits_equal_the_obstacle_test():
    """``human_pair_hits`` (every segment-pedestrian pair in one batch) gives, pair by pair,
    the flags of ``HumanRect.hits`` and so of ``segments_in_collision``, bit for bit; the
    segments pass through, near and beside the rectangles, and inside them."""
    rng = np.random.default_rng(4)
    humans = [HumanRect(p) for p in np.c_[rng.uniform(0, 4, (6, 2)), rng.uniform(-3, 3, 6)]]
    a = rng.uniform(-1, 5, (3000, 2))
    b = a + rng.normal(0, 0.8, a.shape)
    b[:200] = a[:200]  # points
    a[200:300] = np.array([h.pose[:2] for h in humans])[rng.integers(0, 6, 100)]  # from inside
    e, h = a.shape[0], len(humans)
    which = np.repeat(np.arange(h), e)
    got = human_pair_hits(np.tile(a, (h, 1)), np.tile(b, (h, 1)), which, humans, R)
    want = np.concatenate([hum.hits(a, b, R) for hum in humans])
    np.testing.assert_array_equal(got, want)
    np.testing.assert_array_equal(
        got.reshape(h, e).any(axis=0), segments_in_collision(a, b, humans, R)
    )
    assert 200 < want.sum() < want.size - 200
    assert human_pair_hits(a[:0], b[:0], which[:0], humans, R).shape == (0,)


def test_pair_hits_on_the_inflated_boundary_equal_the_obstacle_test_and_a_hand_worked_case():
    """Segments tangent to a rectangle inflated by ``R + delta`` (on its sides and round its
    corners, ``|delta|`` from 1e-9 to 1e-2 m, both signs), along its sides, crossing it, inside
    it and as points: ``human_pair_hits`` (whose box filter decides the clear cases) gives the
    flags of ``HumanRect.hits`` (the full test) pair by pair, and, where ``|delta| >= 1e-6``,
    the hand-worked truth: a hit exactly when ``delta <= 0``. In a random crowd the filter
    leaves the full test a small share of the pairs; a polygon that is no rectangle (a
    quadrilateral or a triangle) is always left to it."""
    rng = np.random.default_rng(21)
    poses = np.c_[rng.uniform(-5, 5, (8, 2)), rng.uniform(-np.pi, np.pi, 8)]
    humans = HumanRects(poses)
    X, Y = 0.15, 0.25  # half depth (along the heading), half width
    deltas = np.concatenate([s * 10.0 ** -np.arange(2, 10) for s in (1.0, -1.0)])
    rows, truth = [], []
    for j, (x, y, th) in enumerate(poses):
        rot = np.array([[np.cos(th), -np.sin(th)], [np.sin(th), np.cos(th)]])
        for d in deltas:
            r = R + d
            # (point on the inflated boundary, tangent there) in the rectangle's frame
            cases = [((X + r, 0.1), (0.0, 1.0)), ((-0.05, -Y - r), (1.0, 0.0))]
            for phi in rng.uniform(0.05, np.pi / 2 - 0.05, 3):
                cases.append(
                    ((X + r * np.cos(phi), Y + r * np.sin(phi)), (-np.sin(phi), np.cos(phi)))
                )
            for p, t in cases:
                p, t = np.asarray(p), np.asarray(t)
                half = rng.uniform(0.01, 0.3)
                ends = np.stack([p - half * t, p + half * t]) @ rot.T + (x, y)
                rows.append((ends[0], ends[1], j))
                truth.append(d <= 0.0)
    a = np.array([r[0] for r in rows])
    b = np.array([r[1] for r in rows])
    which = np.array([r[2] for r in rows])
    got = human_pair_hits(a, b, which, humans, R)
    want = np.array([humans[w].hits(a[i : i + 1], b[i : i + 1], R)[0] for i, w in enumerate(which)])
    np.testing.assert_array_equal(got, want)
    clear = np.abs(np.repeat(np.tile(deltas, 8), 5)) >= 1e-6
    np.testing.assert_array_equal(got[clear], np.asarray(truth)[clear])
    # along the sides, across, inside and points
    c = poses[:, :2]
    e = np.c_[np.cos(poses[:, 2]), np.sin(poses[:, 2])]
    a2 = np.concatenate([c - 2 * e, c, c + 0.01 * e, c + (X + R + 0.05) * e])
    b2 = np.concatenate([c + 2 * e, c + 0.05 * e, c + 0.01 * e, c + (X + R + 0.05) * e])
    w2 = np.tile(np.arange(8), 4)
    got2 = human_pair_hits(a2, b2, w2, humans, R)
    np.testing.assert_array_equal(got2, [True] * 24 + [False] * 8)
    # segments near the people: the filter decides most of the pairs in the band between the
    # in-radius (0.15 m) and the bounding circle, inflated by R, with the full test's flags
    n = 3000
    w3 = rng.integers(0, 8, n)
    a3 = poses[w3, :2] + rng.uniform(-0.8, 0.8, (n, 2))
    b3 = a3 + rng.normal(0, 0.5, a3.shape)
    cen, rad, va, _ = rect_arrays(humans)
    s = np.linspace(0.0, 1.0, 1000)[None, :, None]
    d0 = np.linalg.norm(a3[:, None] + s * (b3 - a3)[:, None] - cen[w3][:, None], axis=2).min(1)
    band = (d0 > R + 0.15 + 1e-3) & (d0 < rad[w3] + R - 1e-3)
    decided, hit = _box_pair_filter(a3, b3, w3, va, R)
    # about three in four of these band pairs are decided (0.73 at this seed); every one left
    # to the full test passes through a corner square of side R (+ 1e-7) of its rectangle,
    # so within sqrt(2) R of a corner
    assert band.sum() > 300 and decided[band].mean() > 0.5
    left = np.flatnonzero(~decided)
    pts = a3[left, None] + s * (b3 - a3)[left, None]  # (k, 1000, 2)
    to_corner = np.linalg.norm(pts[:, :, None] - va[w3[left]][:, None], axis=3).min(axis=(1, 2))
    half_step = 0.5 * np.linalg.norm(b3 - a3, axis=1)[left] / 999  # of the sampled segment
    assert np.all(to_corner <= np.sqrt(2) * (R + 1e-7) + half_step)
    full = np.array([humans[w].hits(a3[i : i + 1], b3[i : i + 1], R)[0] for i, w in enumerate(w3)])
    np.testing.assert_array_equal(hit[decided], full[decided])
    tri = [Polygon([(0, 0), (1, 0), (0.5, 1)])] * 8  # three vertices: the full test alone
    dt, _ = _box_pair_filter(a3[:200], b3[:200], w3[:200], rect_arrays(tri)[2], R)
    assert not dt.any()
    np.testing.assert_array_equal(human_pair_hits(a3, b3, w3, tri, R), tri[0].hits(a3, b3, R))
    quad = [Polygon([(0, 0), (1, 0), (1.2, 0.6), (0, 0.5)])] * 8  # not a rectangle
    dq, _ = _box_pair_filter(a3[:200], b3[:200], w3[:200], rect_arrays(quad)[2], R)
    assert not dq.any()
    np.testing.assert_array_equal(human_pair_hits(a3, b3, w3, quad, R), quad[0].hits(a3, b3, R))


def test_crowd_checks_equal_the_obstacle_tests():
    """``humans_hit`` and ``humans_contain`` (all people in one batch) flag exactly what
    ``segments_in_collision`` and ``points_in_collision`` (one rectangle at a time) flag, in a
    crowd of 60 on an 18 m square, for segments and points spread over it and points on and
    near the rectangles' corners and edges; no people and no segments give empty results."""
    rng = np.random.default_rng(7)
    poses = np.c_[rng.uniform(-9, 9, (60, 2)), rng.uniform(-np.pi, np.pi, 60)]
    humans = [HumanRect(p) for p in poses]
    a = rng.uniform(-9, 9, (4000, 2))
    b = a + rng.normal(0, 1.0, a.shape)
    np.testing.assert_array_equal(
        humans_hit(a, b, humans, R), segments_in_collision(a, b, humans, R)
    )
    corners = np.concatenate([h.vertices for h in humans])
    pts = np.concatenate(
        [a, corners + rng.normal(0, 0.05, corners.shape), corners + rng.normal(0, R, corners.shape)]
    )
    want = points_in_collision(pts, humans, R)
    np.testing.assert_array_equal(humans_contain(pts, humans, R), want)
    assert 100 < want.sum() < want.size - 100
    assert not humans_hit(a, b, [], R).any() and humans_hit(a[:0], b[:0], humans, R).shape == (0,)
    assert not humans_contain(pts, [], R).any()


def test_rectangles_built_in_one_batch_equal_one_by_one():
    """``HumanRects(poses)`` (the rectangles of a tick, built in one batch) holds, bit for bit,
    the vertices, edges and bounding circles of ``HumanRect(pose)`` one by one, and every
    batched test gives the flags ``segments_in_collision`` / ``points_in_collision`` give for
    the one-by-one rectangles, in a crowd of 60 (headings over the whole circle)."""
    rng = np.random.default_rng(11)
    poses = np.c_[rng.uniform(-9, 9, (60, 2)), rng.uniform(-np.pi, np.pi, 60)]
    batch = HumanRects(poses)
    one = [HumanRect(p) for p in poses]
    assert len(batch) == 60 and batch[-1] is batch[59]
    for got, want in zip(batch, one):
        np.testing.assert_array_equal(got.vertices, want.vertices)
        np.testing.assert_array_equal(got._b, want._b)
        np.testing.assert_array_equal(got._circle[0], want._circle[0])
        assert got._circle[1] == want._circle[1]
    a = rng.uniform(-9, 9, (4000, 2))
    b = a + rng.normal(0, 1.0, a.shape)
    seg = segments_in_collision(a, b, one, R)
    np.testing.assert_array_equal(humans_hit(a, b, batch, R), seg)
    np.testing.assert_array_equal(humans_hit_boxed(a, b, batch, R), seg)
    np.testing.assert_array_equal(humans_hit_boxed(a, b, one, R), seg)
    pts = np.concatenate([a, poses[:, :2] + rng.normal(0, 0.3, (60, 2))])
    np.testing.assert_array_equal(humans_contain(pts, batch, R), points_in_collision(pts, one, R))
    assert 100 < seg.sum() < seg.size - 100
    assert [ob.vertices is h.vertices for ob, h in zip([] + batch, batch)] == [True] * 60
    assert len(HumanRects(np.zeros((0, 3)))) == 0
    with pytest.raises(IndexError):
        batch[60]


def test_disc_hits_by_hand():
    d = Disc((0.0, 0.0), 1.0)
    a = np.array([[-2.0, 1.19], [-2.0, 1.21], [0.5, 0.0], [2.0, 2.0]])
    b = np.array([[2.0, 1.19], [2.0, 1.21], [0.6, 0.0], [3.0, 3.0]])
    np.testing.assert_array_equal(d.hits(a, b, R), [True, False, True, False])


def test_segment_inside_polygon_hits():
    sq = Polygon([(0, 0), (4, 0), (4, 4), (0, 4)])
    assert sq.hits(np.array([[1.0, 1.0]]), np.array([[2.0, 2.0]]), 0.0)[0]


def test_human_rect_dimensions():
    """0.5 m across the walking direction, 0.3 m along it (method §8)."""
    h = HumanRect((1.0, 2.0, np.pi / 2))  # walking along +y
    lo, hi = h.vertices.min(axis=0), h.vertices.max(axis=0)
    np.testing.assert_allclose(hi - lo, [0.5, 0.3], atol=1e-12)
    np.testing.assert_allclose((hi + lo) / 2, [1.0, 2.0], atol=1e-12)


@pytest.mark.parametrize(
    "make, match",
    [
        (lambda: Disc((0, 0), -1.0), "radius"),
        (lambda: Disc((0, np.nan), 1.0), "center"),
        (lambda: Polygon([(0, 0), (1, 1)]), "vertices"),
        (lambda: Polygon([(0, 0), (1, 1), (2, 2)]), "area"),
        (lambda: HumanRect((0, 0)), "pose"),
    ],
)
def test_bad_obstacles(make, match):
    with pytest.raises(ValueError, match=match):
        make()
