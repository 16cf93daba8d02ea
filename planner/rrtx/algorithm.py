"""RRTX (Otte & Frazzoli, IJRR 35(7), 2016) in the plane and in space-time (SPEC §8).

The module reads like the paper: ``extend`` (Alg 2), ``cull_neighbors`` (Alg 3),
``rewire_neighbors`` (Alg 4), ``reduce_inconsistency`` (Alg 5), ``find_parent`` (Alg 6),
``update_obstacles`` (Alg 8), ``propagate_descendants`` (Alg 9), ``verify_orphan`` (Alg 10),
``remove_obstacle`` (Alg 11), ``add_new_obstacle`` (Alg 12), ``verify_queue`` (Alg 13),
``update_lmc`` (Alg 14); Alg 1 (the main loop) is ``grow`` plus ``move_robot``.

Graph state lives in growable NumPy arrays: per node ``g``, ``lmc``, parent, parent edge,
queue flags; per directed edge ``(v -> u)`` (child side ``v``, parent side ``u``) its length
``d``, its PDI, its blocked flags, its current cost and whether it is an *original* edge of
``v`` (``N0+(v)``) or a *running* one (``Nr+(v)``). The neighbour sets are per-node lists of edge
ids: ``N+(v)`` = the live edges with tail ``v``, ``N-(u)`` = the live edges with head ``u``.
Python runs the queue logic; edge geometry, collision checks and costs are batched.

Choices (see docs/rrtx.md):
- Culling removes an edge from both of its ends, so ``N+`` and ``N-`` always describe one edge
  set (the paper removes ``v`` from ``Nr-(u)`` only, which misses edges ``extend`` put in
  ``N0-(u)``). Culling compares the edge's geometric length with the ball radius, not its current
  cost, so a running edge blocked for a moment by a pedestrian is not lost for good.
- ``extend`` stores every near edge that is a feasible move, blocked ones with cost ``inf`` (the
  paper stores collision-free ones only), so edges come back when a pedestrian walks on.
- A new node's ``g`` is set to its ``lmc`` right after its first ``rewire_neighbors``.
- Changes of edge cost (danger moving with the humans) are propagated as obstacle changes: a
  decreased cost as a removed obstacle (``update_lmc`` of the edge's tail, ``verify_queue``), an
  increased cost of a parent edge as a new obstacle on it (``verify_orphan`` of the child, then
  ``propagate_descendants``); increases of non-tree edges need no work.
- A batch of cost changes touching more than ``rebuild_fraction`` of the live edges (walkers
  whose future regions cover the graph) instead rebuilds the tree by one SciPy Dijkstra from
  the root (``_rebuild_tree``): the state a full drain with epsilon = 0 reaches, at C speed.
"""

from __future__ import annotations

import heapq
import math
from collections.abc import Iterable, Sequence

import numpy as np
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import dijkstra

from planner.costs import LengthCost
from planner.obstacles import (
    Disc,
    HumanRect,
    Polygon,
    _segments_cross,
    point_segment_distance,
    points_in_collision,
    segments_in_collision,
)
from planner.spaces import Euclidean2D, SpaceTime
from planner.spatial import PointIndex

__all__ = ["RRTX", "check_invariants"]

INF = math.inf


class RRTX:
    """RRTX rooted at the goal, with the robot's target node ``v_bot``.

    Args:
      space: ``Euclidean2D`` or ``SpaceTime``.
      start: the robot's start position ``(x, y)`` (in space-time at ``t = t_max``).
      goal: the goal position ``(x, y)`` (the root; in space-time at ``t = 0`` plus waiting copies).
      obstacles: static ``Disc`` / ``Polygon`` obstacles (inflated by ``robot_radius``).
      cost: ``None`` (length) or a cost object (``planner.costs``) giving the PDI of segments.
      epsilon: consistency tolerance of ``reduce_inconsistency`` (0 drains exactly).
      seed: seed of the sampler.
      robot_radius: radius of the robot disc (0.2 m, SPEC §8).
      delta: largest ball radius and steering distance (default: 2 m in 2-D, 4 m in space-time).
      gamma: ball constant of ``r = min(delta, gamma (log n / n)^(1/D))`` (default: OMPL's).
      wait_step: spacing in time of the root copies at the goal (space-time; 2 s as Otte).
      start_bias: probability of sampling the start while it is not in the graph.
      rebuild_fraction: a batch of cost changes touching more than this fraction of the live
        edges rebuilds the tree by one Dijkstra from the root (``_rebuild_tree``) instead of
        propagating the changes node by node (0: always, ``inf``: never).
    """

    def __init__(
        self,
        space: Euclidean2D | SpaceTime,
        start: Sequence[float],
        goal: Sequence[float],
        obstacles: Iterable[Disc | Polygon] = (),
        cost=None,
        epsilon: float = 0.01,
        seed: int | None = 0,
        robot_radius: float = 0.2,
        delta: float | None = None,
        gamma: float | None = None,
        wait_step: float = 2.0,
        start_bias: float = 0.1,
        rebuild_fraction: float = 0.1,
    ):
        self.space = space
        self.D = space.dim
        self.st = bool(space.is_spacetime)
        if not (np.isfinite(epsilon) and epsilon >= 0):
            raise ValueError(f"epsilon must be finite and >= 0, got {epsilon!r}")
        if not (np.isfinite(robot_radius) and robot_radius >= 0):
            raise ValueError(f"robot_radius must be finite and >= 0, got {robot_radius!r}")
        self.epsilon = float(epsilon)
        if not (rebuild_fraction >= 0):  # inf allowed (never rebuild); NaN refused
            raise ValueError(f"rebuild_fraction must be >= 0, got {rebuild_fraction!r}")
        self.rebuild_fraction = float(rebuild_fraction)
        self.n_rebuilds = 0  # tree rebuilds so far (for benchmarks and tests)
        self.robot_radius = float(robot_radius)
        self.delta = float(delta if delta is not None else (4.0 if self.st else 2.0))
        if not self.delta > 0:
            raise ValueError(f"delta must be > 0, got {delta!r}")
        self.gamma = float(gamma if gamma is not None else space.default_gamma())
        self.start_bias = float(start_bias)
        self.rng = np.random.default_rng(seed)
        self.cost = cost if cost is not None else LengthCost()
        self.obstacles: list = list(obstacles)
        for ob in self.obstacles:
            if not isinstance(ob, Disc | Polygon):
                raise ValueError(f"obstacles must be Disc or Polygon, got {ob!r}")
        self.humans: list[HumanRect] = []
        self.human_poses = np.zeros((0, 3))
        self.human_time = None

        q_start = self._check_point("start", start)
        q_goal = self._check_point("goal", goal)
        if self.st:
            self.start_state = np.array([q_start[0], q_start[1], space.t_max])
            root_state = np.array([q_goal[0], q_goal[1], 0.0])
            if np.linalg.norm(q_start - q_goal) > space.v_max * space.t_max:
                raise ValueError(
                    f"goal {tuple(q_goal)} is farther from start {tuple(q_start)} than "
                    f"v_max * t_max = {space.v_max * space.t_max} m"
                )
        else:
            self.start_state = q_start.copy()
            root_state = q_goal.copy()

        # -- node arrays (growable) ---------------------------------------------------------
        self.n = 0
        cap = 1024
        self.X = np.empty((cap, self.D))
        self.g = np.full(cap, INF)
        self.lmc = np.full(cap, INF)
        self.parent = np.full(cap, -1, dtype=np.int64)
        self.pedge = np.full(cap, -1, dtype=np.int64)
        self.inq = np.zeros(cap, dtype=bool)
        self.qver = np.zeros(cap, dtype=np.int64)
        self.orphan = np.zeros(cap, dtype=bool)
        self.max_run = np.zeros(cap)  # longest live running out-edge (skip needless culls)
        self.children: list[set[int]] = []
        self.out_e: list[list[int]] = []
        self._out_arr: list[np.ndarray | None] = []  # cached np.array(out_e[v])
        self._in_arr: list[np.ndarray | None] = []  # cached np.array(in_e[v])
        self.in_e: list[list[int]] = []
        self.node_index = PointIndex(self.D)

        # -- edge arrays (growable) ---------------------------------------------------------
        self.m = 0
        ecap = 4096
        self.e_tail = np.empty(ecap, dtype=np.int64)
        self.e_head = np.empty(ecap, dtype=np.int64)
        self.e_len = np.empty(ecap)  # d(v, u), kept while blocked (0 for waiting at the goal)
        self.e_slen = np.empty(ecap)  # length of the spatial projection
        self.e_wait = np.zeros(ecap, dtype=bool)
        self.e_pdi = np.zeros(ecap)
        self.e_sblock = np.zeros(ecap, dtype=np.int32)  # number of static obstacles hitting it
        self.e_hblock = np.zeros(ecap, dtype=bool)  # hit by a pedestrian rectangle
        self.e_cost = np.empty(ecap)
        self.e_orig = np.zeros(ecap, dtype=bool)  # in N0+(tail) (else Nr+(tail))
        self.e_alive = np.zeros(ecap, dtype=bool)
        self._topo = 0  # bumped whenever the live edge set changes (graph cache key)
        self._dijkstra_graph = None  # (topo, edge ids, CSR arrays) of _rebuild_tree
        self.e_seg = np.empty((ecap, 4))  # canonical spatial segment (a, b), see _segments
        # its bounding box, rows x_lo, y_lo, x_hi, y_hi (contiguous rows: scanned every tick)
        self.e_box = np.empty((4, ecap))
        self.edge_index = PointIndex(2)  # by spatial midpoint
        self.max_slen = 0.0
        self._pdi_nz = np.zeros(0, dtype=np.int64)  # edges with nonzero PDI
        self._hblocked = np.zeros(0, dtype=np.int64)  # edges blocked by pedestrians

        self.Q: list = []
        self.n_queued = 0  # nodes in Q (the heap also holds stale entries)
        self.Vc: set[int] = set()

        # The root, and in space-time its copies at the goal chained by zero-cost waits.
        self.root = self._add_node(root_state)
        self.g[self.root] = self.lmc[self.root] = 0.0
        self.goal_nodes = [self.root]
        if self.st:
            t_last = space.t_max - np.linalg.norm(q_start - q_goal) / space.v_max
            k = 1
            while k * wait_step < t_last:
                c = self._add_node(np.array([q_goal[0], q_goal[1], k * wait_step]))
                prev = self.goal_nodes[-1]
                e = self._add_edges(
                    np.array([c]),
                    np.array([prev]),
                    np.array([0.0]),
                    np.array([True]),
                    wait=True,
                )[0]
                self.g[c] = self.lmc[c] = 0.0
                self._make_parent(c, prev, e)
                self.goal_nodes.append(c)
                k += 1

        self.robot_state = self.start_state.copy()
        self.v_bot = -1  # the robot's target node; -1 until the start is in the graph
        self.robot_stuck = False  # no free feasible move to any connected node
        self.last_recosted = 0  # edges whose PDI the last set_humans recomputed
        self.n_samples = 0

    # ======================================================================================
    # Storage helpers
    # ======================================================================================
    def _check_point(self, name: str, p) -> np.ndarray:
        q = np.asarray(p, dtype=float).reshape(-1)
        if q.shape != (2,) or not np.all(np.isfinite(q)):
            raise ValueError(f"{name} must be two finite numbers (x, y), got {p!r}")
        if not bool(Euclidean2D.in_bounds(self.space, q)):
            raise ValueError(
                f"{name} {tuple(q)} is outside the bounds {self.space.bounds.tolist()}"
            )
        if points_in_collision(q[None], self.obstacles, self.robot_radius)[0]:
            raise ValueError(
                f"{name} {tuple(q)} is inside an obstacle (inflated by robot_radius="
                f"{self.robot_radius})"
            )
        return q

    def _grow_nodes(self) -> None:
        cap = 2 * self.X.shape[0]
        for name in ("g", "lmc"):
            a = np.full(cap, INF)
            a[: self.n] = getattr(self, name)[: self.n]
            setattr(self, name, a)
        for name in ("parent", "pedge"):
            a = np.full(cap, -1, dtype=np.int64)
            a[: self.n] = getattr(self, name)[: self.n]
            setattr(self, name, a)
        for name, dt in (("inq", bool), ("qver", np.int64), ("orphan", bool), ("max_run", float)):
            a = np.zeros(cap, dtype=dt)
            a[: self.n] = getattr(self, name)[: self.n]
            setattr(self, name, a)
        x = np.empty((cap, self.D))
        x[: self.n] = self.X[: self.n]
        self.X = x

    def _add_node(self, x: np.ndarray) -> int:
        if self.n == self.X.shape[0]:
            self._grow_nodes()
        v = self.n
        self.X[v] = x
        self.n += 1
        self.children.append(set())
        self.out_e.append([])
        self._out_arr.append(None)
        self._in_arr.append(None)
        self.in_e.append([])
        self.node_index.add(self.space.embed(x))
        return v

    def _grow_edges(self, need: int) -> None:
        cap = self.e_tail.shape[0]
        while cap < need:
            cap *= 2
        for name in (
            "e_tail",
            "e_head",
            "e_len",
            "e_slen",
            "e_wait",
            "e_pdi",
            "e_sblock",
            "e_hblock",
            "e_cost",
            "e_orig",
            "e_alive",
        ):
            old = getattr(self, name)
            a = np.zeros(cap, dtype=old.dtype)
            a[: self.m] = old[: self.m]
            setattr(self, name, a)
        seg = np.empty((cap, 4))
        seg[: self.m] = self.e_seg[: self.m]
        self.e_seg = seg
        box = np.empty((4, cap))
        box[:, : self.m] = self.e_box[:, : self.m]
        self.e_box = box

    def _segments(self, es: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Spatial segments ``(a, b)``, ``(k, 2)`` each, of edges in canonical order (older
        node -> newer node), so that an edge and its reverse get bit-identical collision and
        PDI results. Stored at insertion (nodes never move): a tick reads tens of thousands."""
        seg = self.e_seg[es]
        return seg[:, :2], seg[:, 2:]

    def _add_edges(
        self, tails, heads, lengths, orig, wait=False, sblock=None, hblock=None, pdi=None
    ):
        """Register directed edges ``tails[i] -> heads[i]``; returns their ids."""
        k = len(tails)
        if self.m + k > self.e_tail.shape[0]:
            self._grow_edges(self.m + k)
        es = np.arange(self.m, self.m + k)
        self.m += k
        self.e_tail[es] = tails
        self.e_head[es] = heads
        self.e_len[es] = lengths
        self.e_wait[es] = wait
        self.e_orig[es] = orig
        self.e_alive[es] = True
        self._topo += 1
        t, h = np.asarray(tails), np.asarray(heads)
        lo, hi = np.minimum(t, h), np.maximum(t, h)
        self.e_seg[es, :2] = self.X[lo, :2]
        self.e_seg[es, 2:] = self.X[hi, :2]
        self.e_box[:2, es] = np.minimum(self.X[lo, :2], self.X[hi, :2]).T
        self.e_box[2:, es] = np.maximum(self.X[lo, :2], self.X[hi, :2]).T
        a, b = self._segments(es)
        self.e_slen[es] = np.linalg.norm(b - a, axis=1)
        if sblock is None:
            sblock = self._static_hits(a, b)
        if hblock is None:
            hblock = segments_in_collision(a, b, self.humans, self.robot_radius)
        if pdi is None:
            pdi = np.zeros(k) if wait else self._pdi_of(a, b)
        self.e_sblock[es] = sblock
        self.e_hblock[es] = hblock
        self.e_pdi[es] = pdi
        self.e_cost[es] = self._cost_values(es)
        if np.any(hblock):
            self._hblocked = np.concatenate([self._hblocked, es[hblock]])
        nz = pdi != 0.0
        if np.any(nz):
            self._pdi_nz = np.concatenate([self._pdi_nz, es[nz]])
        self.edge_index.add(0.5 * (a + b))
        self.max_slen = max(self.max_slen, float(self.e_slen[es].max()))
        out_e, in_e, out_arr, in_arr = self.out_e, self.in_e, self._out_arr, self._in_arr
        for e, t, h in zip(es.tolist(), np.asarray(tails).tolist(), np.asarray(heads).tolist()):
            out_e[t].append(e)
            out_arr[t] = None
            in_e[h].append(e)
            in_arr[h] = None
        run = ~np.asarray(orig, dtype=bool)
        if np.any(run):
            rt = np.asarray(tails)[run]
            np.maximum.at(self.max_run, rt, np.asarray(lengths)[run])
        return es

    def _cost_values(self, es: np.ndarray) -> np.ndarray:
        """Current cost ``d (1 + PDI)`` (SPEC §7), ``inf`` where blocked; the length is kept."""
        blocked = (self.e_sblock[es] > 0) | self.e_hblock[es]
        return np.where(blocked, INF, self.e_len[es] * (1.0 + self.e_pdi[es]))

    def _static_hits(self, a: np.ndarray, b: np.ndarray, obstacles=None) -> np.ndarray:
        """Number of static obstacles each segment touches."""
        out = np.zeros(a.shape[0], dtype=np.int32)
        for ob in self.obstacles if obstacles is None else obstacles:
            out += ob.hits(a, b, self.robot_radius)
        return out

    def _near(self, obstacles: list, x: np.ndarray, reach: float) -> list:
        """The obstacles whose inflated bounding circle comes within ``reach`` of ``x``: the
        only ones a point at ``x`` or a segment from ``x`` no longer than ``reach`` can touch."""
        out = []
        for ob in obstacles:
            c, rad = ob.bounding_circle()
            if (c[0] - x[0]) ** 2 + (c[1] - x[1]) ** 2 <= (rad + self.robot_radius + reach) ** 2:
                out.append(ob)
        return out

    def _pdi_of(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        """PDI of segments, with one cost call for the ones near a gate (others are 0)."""
        out = np.zeros(a.shape[0])
        gates = self.cost.gates()
        if not gates or a.shape[0] == 0:
            return out
        near = np.zeros(a.shape[0], dtype=bool)
        for c, r in gates:
            near |= point_segment_distance(c, a, b) <= r
        if np.any(near):
            out[near] = self.cost.pdi(a[near], b[near])
        return out

    def _union(self, parts: list, size: int) -> np.ndarray:
        """Sorted union of index arrays below ``size`` (a mask: cheaper than ``np.unique``)."""
        mask = np.zeros(size, dtype=bool)
        for a in parts:
            mask[a] = True
        return np.flatnonzero(mask)

    def _out(self, v: int) -> np.ndarray:
        """Live edge ids of ``N+(v)``."""
        es = self._out_arr[v]
        if es is None:
            es = np.asarray(self.out_e[v], dtype=np.int64)
            self._out_arr[v] = es
        # Out-edges die only through culls of v itself, which rewrite the list.
        return es

    def _in(self, v: int) -> np.ndarray:
        """Live edge ids of ``N-(v)`` (dead ids, left by culls at the tail, are dropped here)."""
        es = self._in_arr[v]
        if es is None:
            es = np.asarray(self.in_e[v], dtype=np.int64)
        live = self.e_alive[es]
        if not live.all():
            es = es[live]
            self.in_e[v] = es.tolist()
        self._in_arr[v] = es
        return es

    def _edges_near(self, center: np.ndarray, radius: float) -> np.ndarray:
        """Live edges whose spatial segment may pass within ``radius`` of ``center``."""
        ids = self.edge_index.query_ball(center, radius + 0.5 * self.max_slen + 1e-9)
        return ids[self.e_alive[ids]]

    def _edges_in_boxes(self, circles) -> np.ndarray:
        """``(k, m)`` bool: live edge ``e`` may pass within ``radius`` of ``centre`` for circle
        ``j`` of ``circles`` (``(centre, radius)`` pairs), i.e. their bounding boxes overlap (a
        necessary condition; callers test exactly). Contiguous scans of the edges' boxes: a
        tick's dozen large circles cover most edges, where tree queries return long Python
        lists."""
        m, k = self.m, len(circles)
        out = np.empty((k, m), dtype=bool)
        x_lo, y_lo, x_hi, y_hi = self.e_box[:, :m]
        alive = self.e_alive[:m]
        for j, (c, r) in enumerate(circles):
            o = out[j]
            np.less_equal(x_lo, c[0] + r, out=o)
            o &= x_hi >= c[0] - r
            o &= y_lo <= c[1] + r
            o &= y_hi >= c[1] - r
            o &= alive
        return out

    def _human_hits(self) -> np.ndarray:
        """Sorted live edges that touch a pedestrian rectangle (inflated by the robot radius).

        ``HumanRect.hits`` (``Polygon.hits``) for all (edge, pedestrian) pairs in one batch: the
        same operations elementwise (bounding-circle pre-filter, edge crossings, end point
        distances, even-odd containment) on per-pair vertex arrays, so the flags are the ones
        ``segments_in_collision`` recomputes; only pairs whose boxes overlap are tested, and
        a segment passing within ``robot_radius + in-radius`` of the centre (less 1e-7 m) is
        a hit without the full test (it comes within ``robot_radius`` of the rectangle with
        the in-radius, 0.15 m, to spare, far beyond rounding)."""
        if not self.humans or self.m == 0:
            return np.zeros(0, dtype=np.int64)
        rr = self.robot_radius
        circles = [h.bounding_circle() for h in self.humans]
        inb = self._edges_in_boxes([(c, r + rr) for c, r in circles])
        rows = [np.flatnonzero(row) for row in inb]  # per row: cheaper than 2-D nonzero
        es = np.concatenate(rows)
        hum = np.repeat(np.arange(len(rows)), [r.size for r in rows])
        a, b = self._segments(es)
        cen = np.array([c for c, _ in circles])
        # in-radius about the centre: a segment that close to the centre surely hits
        inr = np.array(
            [point_segment_distance(c, h._a, h._b).min() for (c, _), h in zip(circles, self.humans)]
        )
        rad = np.array([r for _, r in circles])
        d0 = point_segment_distance(cen[hum], a, b)
        sure = d0 <= rr + inr[hum] - 1e-7  # robustly within rr of the rectangle (0.15 m inside)
        maybe = (d0 <= rad[hum] + rr) & ~sure  # Polygon.hits's own exact pre-filter
        hit_sure = es[sure]
        hum, es, a, b = hum[maybe], es[maybe], a[maybe], b[maybe]
        pa = np.stack([h._a for h in self.humans])[hum]  # (P, 4, 2) vertices
        pb = np.stack([h._b for h in self.humans])[hum]  # their successors
        sa, sb = a[:, None, :], b[:, None, :]
        cross = _segments_cross(sa, sb, pa, pb).any(axis=1)
        d = np.minimum(
            np.minimum(point_segment_distance(sa, pa, pb), point_segment_distance(sb, pa, pb)),
            np.minimum(point_segment_distance(pa, sa, sb), point_segment_distance(pb, sa, sb)),
        ).min(axis=1)
        # even-odd containment of the segment's first end point (Polygon._inside)
        py, px = a[:, None, 1], a[:, None, 0]
        straddle = (pa[..., 1] > py) != (pb[..., 1] > py)
        with np.errstate(divide="ignore", invalid="ignore"):
            xint = pa[..., 0] + (py - pa[..., 1]) * (pb[..., 0] - pa[..., 0]) / (
                pb[..., 1] - pa[..., 1]
            )
        inside = (np.count_nonzero(straddle & (px < xint), axis=1) % 2) == 1
        hit = cross | (d <= rr) | inside
        return np.unique(np.concatenate([hit_sure, es[hit]]))

    def _make_parent(self, v: int, u: int, e: int) -> None:
        p = self.parent[v]
        if p >= 0:
            self.children[p].discard(v)
        self.parent[v] = u
        self.pedge[v] = e
        self.children[u].add(v)

    def _detach(self, v: int) -> None:
        p = self.parent[v]
        if p >= 0:
            self.children[p].discard(v)
        self.parent[v] = -1
        self.pedge[v] = -1

    # ======================================================================================
    # The queue (Alg 10, 13) with keys (min(g, lmc), g), lazy deletion by version
    # ======================================================================================
    def key(self, v: int) -> tuple[float, float]:
        g = float(self.g[v])
        return (min(g, float(self.lmc[v])), g)

    def verify_queue(self, v: int) -> None:
        """Alg 13: insert ``v`` into Q, or update its key if it is there."""
        if not self.inq[v]:
            self.inq[v] = True
            self.n_queued += 1
        ver = int(self.qver[v]) + 1
        self.qver[v] = ver
        g = float(self.g[v])
        lmc = float(self.lmc[v])
        heapq.heappush(self.Q, (lmc if lmc < g else g, g, ver, v))
        if len(self.Q) > 4 * self.n_queued + 1024:
            # Lazy deletion leaves stale entries; drop them once they dominate the heap.
            qver, inq = self.qver, self.inq
            self.Q = [q for q in self.Q if inq[q[3]] and q[2] == qver[q[3]]]
            heapq.heapify(self.Q)

    def _remove_from_queue(self, v: int) -> None:
        if self.inq[v]:
            self.inq[v] = False
            self.n_queued -= 1
            self.qver[v] += 1

    def verify_orphan(self, v: int) -> None:
        """Alg 10: take ``v`` out of Q and into the orphan set V_c."""
        self._remove_from_queue(v)
        self.Vc.add(v)
        self.orphan[v] = True

    def _top(self):
        Q = self.Q
        while Q:
            k1, k2, ver, v = Q[0]
            if self.inq[v] and ver == self.qver[v]:
                return (k1, k2), v
            heapq.heappop(Q)
        return None, -1

    def _pop(self) -> int:
        _, v = self._top()
        heapq.heappop(self.Q)
        self.inq[v] = False
        self.n_queued -= 1
        self.qver[v] += 1
        return v

    # ======================================================================================
    # The algorithms
    # ======================================================================================
    def radius(self) -> float:
        """Ball radius ``r = min(delta, gamma (log n / n)^(1/D))``, n counting the new node."""
        n = self.n + 1
        return min(self.delta, self.gamma * (math.log(n) / n) ** (1.0 / self.D))

    def find_parent(self, lmc_cand: np.ndarray) -> int:
        """Alg 6 on the candidates ``d(v, u) + lmc(u)`` of the near set (``inf`` where the
        move is infeasible or blocked): the index of the best, or -1 when none is finite."""
        if lmc_cand.size == 0:
            return -1
        i = int(np.argmin(lmc_cand))
        return i if lmc_cand[i] < INF else -1

    def extend(self, x: np.ndarray, r: float) -> int:
        """Alg 2: add ``x`` with the near set of radius ``r`` if it finds a parent; returns
        the new node's id or -1. All near edges are checked and costed in one batch."""
        near = self.node_index.query_ball(self.space.embed(x), r)
        if near.size == 0:
            return -1
        U = self.X[near]
        fwd = self.space.valid_move(x, U)  # x -> u, the new node's out-edges
        bwd = self.space.valid_move(U, x)  # u -> x, its in-edges
        keep = fwd | bwd
        if not np.any(keep):
            return -1
        near, U, fwd, bwd = near[keep], U[keep], fwd[keep], bwd[keep]
        d = self.space.distance(U, x)  # the embedded metric is symmetric
        a = U[:, :2]
        b = np.broadcast_to(x[:2], a.shape)
        reach = float(np.sqrt(np.max(np.sum((a - x[:2]) ** 2, axis=1))))
        sblock = self._static_hits(a, b, self._near(self.obstacles, x, reach))
        humans = self._near(self.humans, x, reach)
        hblock = segments_in_collision(a, b, humans, self.robot_radius)
        pdi = self._pdi_of(a, b)
        blocked = (sblock > 0) | hblock
        cost = np.where(blocked, INF, d * (1.0 + pdi))
        cand = np.where(fwd, cost + self.lmc[near], INF)
        i = self.find_parent(cand)
        if i < 0:
            return -1
        v = self._add_node(x)
        nf = int(np.count_nonzero(fwd))
        nb = int(np.count_nonzero(bwd))
        # v -> u: N0+(v), N-(u); u -> v: Nr+(u), N0-(v) (Alg 2 lines 6-8).
        tails = np.concatenate([np.full(nf, v), near[bwd]])
        heads = np.concatenate([near[fwd], np.full(nb, v)])
        orig = np.concatenate([np.ones(nf, bool), np.zeros(nb, bool)])
        sel = np.concatenate([np.flatnonzero(fwd), np.flatnonzero(bwd)])
        es = self._add_edges(
            tails, heads, d[sel], orig, sblock=sblock[sel], hblock=hblock[sel], pdi=pdi[sel]
        )
        e_par = int(es[int(np.flatnonzero(np.flatnonzero(fwd) == i)[0])])
        self.lmc[v] = cand[i]
        self._make_parent(v, int(near[i]), e_par)
        return v

    def cull_neighbors(self, v: int, r: float) -> None:
        """Alg 3: drop running out-edges of ``v`` longer than ``r``, except its parent edge.
        The edge leaves both ends' neighbour sets (see the module docstring)."""
        if self.max_run[v] <= r:
            return
        es = self._out(v)
        run = ~self.e_orig[es]
        drop = run & (self.e_len[es] > r) & (es != self.pedge[v])
        if np.any(drop):
            self.e_alive[es[drop]] = False
            self._topo += 1
            es = es[~drop]
            self.out_e[v] = es.tolist()
            self._out_arr[v] = es
        rest = es[~self.e_orig[es]]
        self.max_run[v] = float(self.e_len[rest].max()) if rest.size else 0.0

    def rewire_neighbors(self, v: int) -> None:
        """Alg 4: offer ``v`` as parent to its in-neighbours ``N-(v) \\ {p(v)}``."""
        if not self.g[v] > self.lmc[v] + self.epsilon:
            return
        self.cull_neighbors(v, self.radius())
        es = self._in(v)
        if es.size == 0:
            return
        tails = self.e_tail[es]
        cand = self.e_cost[es] + self.lmc[v]
        better = (self.lmc[tails] > cand) & (tails != self.parent[v])
        if not np.any(better):
            return
        eps = self.epsilon
        for e, u, c in zip(es[better].tolist(), tails[better].tolist(), cand[better].tolist()):
            self.lmc[u] = c
            self._make_parent(u, v, e)
            if self.g[u] > c + eps or self.inq[u]:
                self.verify_queue(u)

    def update_lmc(self, v: int) -> None:
        """Alg 14: ``lmc(v) = min over u in N+(v) \\ V_c, p(u) != v, of d(v, u) + lmc(u)``.
        The root keeps ``lmc = 0`` (it is queued with ``g = inf`` as an orphan's neighbour)."""
        if v == self.root:
            return
        self.cull_neighbors(v, self.radius())
        es = self._out(v)
        if es.size == 0:
            return
        heads = self.e_head[es]
        cand = self.e_cost[es] + self.lmc[heads]
        cand[self.orphan[heads] | (self.parent[heads] == v)] = INF
        i = int(np.argmin(cand))
        # The current parent is a candidate and lmc(v) >= d(v, p) + lmc(p), so this never
        # raises lmc(v); a node without a finite candidate keeps lmc = inf.
        if cand[i] < INF:
            self._make_parent(v, int(heads[i]), int(es[i]))
            self.lmc[v] = cand[i]

    def reduce_inconsistency(self, drain: bool = False) -> None:
        """Alg 5: pop Q while it holds work the robot's node depends on (or until empty when
        ``drain``): a popped node that is more than epsilon inconsistent gets ``update_lmc``
        and ``rewire_neighbors``; then ``g <- lmc``."""
        eps = self.epsilon
        while True:
            k, top = self._top()
            if top < 0:
                return
            b = self.v_bot
            if not drain and b >= 0:
                kb = self.key(b)
                if not (k < kb or self.lmc[b] != self.g[b] or self.g[b] == INF or self.inq[b]):
                    return
            v = self._pop()
            if self.g[v] > self.lmc[v] + eps:
                self.update_lmc(v)
                self.rewire_neighbors(v)
            self.g[v] = self.lmc[v]

    def propagate_descendants(self) -> np.ndarray:
        """Alg 9: orphan the subtrees of V_c, queue their other neighbours (``N+`` and
        parents) with ``g = inf``, set ``g = lmc = inf`` in the subtrees and detach them; V_c is
        then empty. Returns the orphaned nodes."""
        if not self.Vc:
            return np.zeros(0, dtype=np.int64)
        stack = list(self.Vc)
        while stack:
            v = stack.pop()
            for c in self.children[v]:
                if not self.orphan[c]:
                    self.orphan[c] = True
                    self.Vc.add(c)
                    stack.append(c)
        orph = np.fromiter(self.Vc, dtype=np.int64, count=len(self.Vc))
        heads = [self.e_head[self._out(v)] for v in self.Vc]
        heads.append(self.parent[orph][self.parent[orph] >= 0])
        nb = self._union(heads, self.n)
        nb = nb[~self.orphan[nb]]  # each neighbour queued once, however many orphans share it
        self.g[nb] = INF
        for u in nb.tolist():
            self.verify_queue(u)
        for v in self.Vc:
            self._remove_from_queue(v)
            self._detach(v)
            self.children[v].clear()
        self.g[orph] = INF
        self.lmc[orph] = INF
        self.orphan[orph] = False
        self.Vc.clear()
        return orph

    # -- obstacles (Alg 8, 11, 12) ---------------------------------------------------------
    def _hit_edges(self, ob) -> np.ndarray:
        c, rad = ob.bounding_circle()
        es = self._edges_near(c, rad + self.robot_radius)
        if es.size == 0:
            return es
        a, b = self._segments(es)
        return es[ob.hits(a, b, self.robot_radius)]

    def add_new_obstacle(self, ob) -> None:
        """Alg 12: block the edges ``ob`` hits (cost inf, length kept); a child whose parent
        edge is blocked becomes an orphan."""
        self.obstacles.append(ob)
        es = self._hit_edges(ob)
        if es.size == 0:
            return
        self.e_sblock[es] += 1
        self._costs_changed(es, self._cost_values(es))

    def remove_obstacle(self, ob) -> None:
        """Alg 11: edges no longer blocked by any obstacle get their cost back; their tails
        get ``update_lmc`` and are queued when inconsistent."""
        for i, o in enumerate(self.obstacles):
            if o is ob:
                del self.obstacles[i]
                break
        else:
            raise ValueError(f"remove: {ob!r} is not one of the planner's obstacles")
        es = self._hit_edges(ob)
        if es.size == 0:
            return
        self.e_sblock[es] -= 1
        self._costs_changed(es, self._cost_values(es))

    def _costs_changed(self, es: np.ndarray, new: np.ndarray) -> None:
        """Store new costs for edges ``es``: increases of parent edges are handled as Alg 12
        (verify_orphan, then propagate_descendants), decreases as Alg 11 (update_lmc of the
        tail, verify_queue). The caller runs ``reduce_inconsistency``.

        Edges whose cost is bit-identical need no work. A batch that changes more than
        ``rebuild_fraction`` of the live edges (pedestrians whose future regions cover most of
        the graph) rebuilds the tree at once (``_rebuild_tree``): propagating it node by node
        would orphan and reconnect most of the tree in Python anyway."""
        old = self.e_cost[es]
        changed = new != old  # inf == inf: a blocked edge that stays blocked is no change
        if not np.any(changed):
            return
        es, old, new = es[changed], old[changed], new[changed]
        self.e_cost[es] = new
        if es.size > self.rebuild_fraction * np.count_nonzero(self.e_alive[: self.m]):
            self._rebuild_tree()
            return
        # Increases first, with their orphans propagated, so that update_lmc below never
        # sees a stale lmc of a node whose path just got dearer (it could then raise a
        # node's lmc above its children's, which no later step repairs).
        inc = new > old
        if np.any(inc):
            ei = es[inc]
            tails = self.e_tail[ei]
            for v in tails[self.pedge[tails] == ei].tolist():
                self.verify_orphan(v)
            orphaned = self.propagate_descendants()
        else:
            orphaned = np.zeros(0, dtype=np.int64)
        dec = new < old
        if np.any(dec):
            # Nodes orphaned just now need no update_lmc: every out-neighbour of theirs is
            # queued with g = inf and rewires into them when popped (Alg 9, 4).
            mask = np.zeros(self.n, dtype=bool)
            mask[self.e_tail[es[dec]]] = True
            mask[orphaned] = False
            for v in np.flatnonzero(mask).tolist():
                self.update_lmc(v)
                if self.lmc[v] != self.g[v] or self.inq[v]:
                    self.verify_queue(v)

    def _rebuild_tree(self) -> None:
        """The shortest-path tree of the current costs, by one Dijkstra from the root over the
        reversed live edges (SciPy's C implementation): ``g = lmc =`` the shortest-path cost,
        parents the Dijkstra predecessors, Q and V_c empty. This is where RRTX's propagation
        ends after a full drain with epsilon = 0 (every invariant holds, exactly consistent),
        reached in one batch. Then every node's running edges are culled (``_cull_all``):
        dropping non-tree edges keeps the tree a shortest-path tree.

        Edge ``v -> u`` (cost ``c``) is the arc ``u -> v`` of the Dijkstra graph; there is at
        most one live edge per ordered pair (``extend`` pairs a new node with each old node
        once), so the graph has no parallel arcs and the parent edge of ``v`` is found as its
        edge to ``pred(v)``. SciPy keeps explicit zeros of a CSR matrix as arcs (the
        zero-cost waiting edges at the goal); ``inf`` arcs are never relaxed.
        """
        n, m = self.n, self.m
        cache = self._dijkstra_graph
        if cache is None or cache[0] != (self._topo, n):
            # The CSR structure depends on the live edge set only (replanning ticks change
            # costs, not edges): sorted once per topology, then only the costs are gathered.
            # Blocked edges stay in it at weight inf, which Dijkstra never relaxes.
            live = np.flatnonzero(self.e_alive[:m])
            h = self.e_head[live]
            # by Dijkstra row (the head); 16-bit keys take NumPy's radix sort (the topology
            # changes every tick that adds a node, so this sort runs every tick)
            key = h.astype(np.uint16) if n <= 1 << 16 else h
            live = live[np.argsort(key, kind="stable")]
            indptr = np.zeros(n + 1, dtype=np.int32)
            np.cumsum(np.bincount(h, minlength=n), out=indptr[1:])
            t32 = self.e_tail[live].astype(np.int32)
            cache = ((self._topo, n), live, t32, self.e_head[live], indptr)
            self._dijkstra_graph = cache
        _, live, t, h, indptr = cache
        graph = csr_matrix((self.e_cost[live], t, indptr), shape=(n, n), copy=False)
        dist, pred = dijkstra(graph, directed=True, indices=self.root, return_predecessors=True)
        par = pred.astype(np.int64)
        par[par < 0] = -1
        pe = np.full(n, -1, dtype=np.int64)
        # The parent edge of v is its live edge v -> par[v] (one per ordered pair).
        is_pe = par[t] == h
        pe[t[is_pe]] = live[is_pe]
        old = self.parent[:n]
        children = self.children
        chg = np.flatnonzero(par != old)
        for v, o, q in zip(chg.tolist(), old[chg].tolist(), par[chg].tolist()):
            if o >= 0:
                children[o].discard(v)
            if q >= 0:
                children[q].add(v)
        self.parent[:n] = par
        self.pedge[:n] = pe
        self.g[:n] = dist
        self.lmc[:n] = dist
        self.Q = []
        self.inq[:n] = False
        self.qver[:n] += 1
        self.n_queued = 0
        self.orphan[:n] = False
        self.Vc.clear()
        self.n_rebuilds += 1
        if np.any(self.max_run[:n] > self.radius()):  # else no running edge can be culled
            self._cull_all(live[~is_pe])

    def _cull_all(self, cand: np.ndarray) -> None:
        """Alg 3 for every node at once: drop the running edges among ``cand`` (live edges,
        none of them a parent edge) that are longer than the ball radius. A rebuild processes
        every node, as a drain pops each one with its ``update_lmc`` (which culls first)."""
        r = self.radius()
        drop = cand[~self.e_orig[cand] & (self.e_len[cand] > r)]
        if drop.size == 0:
            return
        self.e_alive[drop] = False
        self._topo += 1
        for v in np.unique(self.e_tail[drop]).tolist():
            es = self._out(v)
            es = es[self.e_alive[es]]
            self.out_e[v] = es.tolist()
            self._out_arr[v] = es
            rest = es[~self.e_orig[es]]
            self.max_run[v] = float(self.e_len[rest].max()) if rest.size else 0.0

    def update_obstacles(self, add: Iterable = (), remove: Iterable = ()) -> None:
        """Alg 8: remove vanished obstacles and reduce; add new ones, propagate the orphans,
        queue the robot's node and reduce; re-target the robot if its node is cut off."""
        add, remove = list(add), list(remove)
        for ob in add:
            if not isinstance(ob, Disc | Polygon):
                raise ValueError(f"add: obstacles must be Disc or Polygon, got {ob!r}")
        for ob in remove:
            self.remove_obstacle(ob)
        if remove:
            self.reduce_inconsistency()
        for ob in add:
            self.add_new_obstacle(ob)
        if add:
            self.propagate_descendants()
            if self.v_bot >= 0:
                self.verify_queue(self.v_bot)
            self.reduce_inconsistency()
        self._update_robot_target()

    def set_humans(self, poses: np.ndarray, time: float | None = None) -> None:
        """Pedestrians at ``poses (H, 3)`` (world frame, observed at ``time``): their rectangles
        become the moving obstacles (blocking all future times until the next call, SPEC §8)
        and the danger cost's inputs. Every edge whose cost changes (near the old or new
        rectangles, near the new future regions, or with a nonzero PDI before) is re-costed
        in one batch, and the changes are propagated (module docstring)."""
        poses = np.asarray(poses, dtype=float)
        if poses.size == 0:
            poses = poses.reshape(0, 3)
        if poses.ndim != 2 or poses.shape[1] != 3:
            raise ValueError(f"set_humans: poses must have shape (H, 3), got {poses.shape}")
        if not np.all(np.isfinite(poses)):
            raise ValueError(f"set_humans: poses must be finite, got {poses!r}")
        self.human_poses = poses.copy()
        self.human_time = time
        self.humans = [HumanRect(p) for p in poses]
        self.cost.set_humans(poses)

        # Danger: only edges near a future region (now; the engine gates exactly) or with a
        # nonzero PDI (before). One engine call; it gates by the exact regions, the circles
        # only pre-select. Started first: the pedestrian test below runs while its kernels do.
        pd_old = self._pdi_nz[self.e_alive[self._pdi_nz]]
        pd_new = np.flatnonzero(self._edges_in_boxes(self.cost.gates()).any(axis=0))
        pd_new = pd_new[~self.e_wait[pd_new]]
        if pd_new.size:
            a, b = self._segments(pd_new)
            start = getattr(self.cost, "pdi_start", None)  # optional in the cost interface
            if start is not None:
                pending = start(a, b)
            else:
                values = self.cost.pdi(a, b)
                pending = lambda: values  # noqa: E731
        # Blocking: only edges near a pedestrian (now) or blocked by one (before) can change.
        hb_old = self._hblocked[self.e_alive[self._hblocked]]
        hb_new = self._human_hits()
        wait = np.flatnonzero(self.e_wait[: self.m])
        es = self._union([hb_old, hb_new, pd_old, pd_new, wait], self.m)
        if es.size:
            self.e_hblock[hb_old] = False
            self.e_hblock[hb_new] = True
            self.e_pdi[pd_old] = 0.0
            if pd_new.size:
                self.e_pdi[pd_new] = pending()
            self.last_recosted = int(pd_new.size)
            self._hblocked = hb_new
            self._pdi_nz = pd_new[self.e_pdi[pd_new] != 0.0]
            self._costs_changed(es, self._cost_values(es))
        self.propagate_descendants()
        if self.v_bot >= 0:
            self.verify_queue(self.v_bot)
        self.reduce_inconsistency()
        self._update_robot_target()

    # -- the robot ------------------------------------------------------------------------
    def _robot_edge_ok(self, u: int) -> bool:
        x = self.robot_state
        y = self.X[u]
        if np.array_equal(x, y):
            return True
        if not bool(self.space.valid_move(x, y)):
            return False
        obs = self.obstacles + self.humans
        return not bool(segments_in_collision(x[None, :2], y[None, :2], obs, self.robot_radius)[0])

    def _update_robot_target(self) -> None:
        """A new target when the robot's node is cut off (lmc inf) or its edge is blocked:
        the node minimising ``d(robot, u) (1 + PDI) + lmc(u)`` over feasible free moves, in a
        ball of radius ``max(r, d(robot, v_bot))`` doubled up to the whole space (Otte)."""
        b = self.v_bot
        if b < 0:
            return
        self.robot_stuck = False
        if self.lmc[b] < INF and self._robot_edge_ok(b):
            return
        x = self.robot_state
        rr = max(self.radius(), float(self.space.distance(x, self.X[b])))
        lo, hi = self.space.bounds[:, 0], self.space.bounds[:, 1]
        span = float(np.linalg.norm(hi - lo))
        if self.st:
            span += self.space.c_t * self.space.t_max
        obs = self.obstacles + self.humans
        while True:
            near = self.node_index.query_ball(self.space.embed(x), rr)
            near = near[np.isfinite(self.lmc[near])]
            near = near[self.space.valid_move(x, self.X[near])]
            if near.size:
                U = self.X[near]
                a = np.repeat(x[None, :2], near.size, axis=0)
                free = ~segments_in_collision(a, U[:, :2], obs, self.robot_radius)
                near, U, a = near[free], U[free], a[free]
            if near.size:
                d = self.space.distance(x, U)
                score = d * (1.0 + self._pdi_of(a, U[:, :2])) + self.lmc[near]
                self.v_bot = int(near[int(np.argmin(score))])
                return
            if rr >= span:
                # Nothing reachable: the robot waits (path() is empty) and retries later.
                self.robot_stuck = True
                return
            rr *= 2.0

    def move_robot(self, dt: float) -> None:
        """Advance the robot by ``dt`` seconds along its path (Alg 1's robot update): in
        space-time by time along each edge (the edge's own speed), in the plane at ``v_max``.
        A robot without a path stays where it is (in space-time its clock still runs)."""
        if not (np.isfinite(dt) and dt >= 0):
            raise ValueError(f"dt must be finite and >= 0, got {dt!r}")
        b = self.v_bot
        if b < 0 or not self.lmc[b] < INF or self.robot_stuck:
            if self.st:
                self.robot_state[2] = max(0.0, self.robot_state[2] - dt)
            return
        rem = dt
        while rem > 0:
            b = self.v_bot
            y = self.X[b]
            if self.st:
                span = self.robot_state[2] - y[2]
                step = rem
            else:
                span = float(np.linalg.norm(y - self.robot_state))
                step = rem * self.space.v_max
            if step >= span:
                self.robot_state = y.copy()
                rem -= span if self.st else span / self.space.v_max
                if self.parent[b] < 0:
                    return  # at the root (or a disconnected node): stay
                self.v_bot = int(self.parent[b])
            else:
                s = step / span if span > 0 else 1.0
                self.robot_state = self.space.interpolate(self.robot_state, y, s)
                rem = 0.0

    # ======================================================================================
    # Public loop and inspection
    # ======================================================================================
    def _sample(self) -> tuple[np.ndarray | None, bool]:
        if self.v_bot < 0 and self.rng.random() < self.start_bias:
            return self.start_state.copy(), True
        x = self.space.sample(self.rng, self.robot_state, self.X[self.root])
        return x, False

    def grow(self, n: int) -> int:
        """Alg 1's sampling loop for ``n`` samples; returns the number of nodes added."""
        if n < 0:
            raise ValueError(f"grow: n must be >= 0, got {n!r}")
        added = 0
        for _ in range(int(n)):
            self.n_samples += 1
            r = self.radius()
            x, is_start = self._sample()
            if x is None:
                continue
            j, dj = self.node_index.nearest(self.space.embed(x))
            if dj <= 1e-9:
                continue
            if not is_start and dj > self.delta:
                x = self.space.steer(x, self.X[j], self.delta)
            if not bool(self.space.in_bounds(x)):
                continue
            obs = self._near(self.obstacles, x, 0.0) + self._near(self.humans, x, 0.0)
            if obs and points_in_collision(x[None, :2], obs, self.robot_radius)[0]:
                continue
            v = self.extend(x, r)
            if v < 0:
                continue
            added += 1
            self.rewire_neighbors(v)
            self.g[v] = self.lmc[v]
            if is_start:
                self.v_bot = v
            self.reduce_inconsistency()
        return added

    def reduce(self, drain: bool = False) -> None:
        """Run ``reduce_inconsistency``: lazily by default (until the robot's node is
        consistent and nothing cheaper is queued, as in the paper's main loop, which is what a
        replanning tick needs), or to an empty queue with ``drain=True``."""
        self.reduce_inconsistency(drain=drain)
        self._update_robot_target()

    def path(self) -> np.ndarray:
        """States ``(k, D)`` from the robot along the tree to the root; empty when the robot
        has no path to the goal."""
        b = self.v_bot
        if b < 0 or not self.lmc[b] < INF or self.robot_stuck:
            return np.zeros((0, self.D))
        out = [self.robot_state.copy()]
        v = b
        for _ in range(self.n + 1):
            if not np.array_equal(self.X[v], out[-1]):
                out.append(self.X[v].copy())
            if v == self.root:
                return np.array(out)
            v = int(self.parent[v])
            if v < 0:
                return np.zeros((0, self.D))
        raise RuntimeError("path: parent pointers form a cycle")

    def path_cost(self) -> float:
        """``lmc`` of the robot's node (inf without a path)."""
        return float(self.lmc[self.v_bot]) if self.v_bot >= 0 else INF

    def snapshot(self) -> dict:
        """The graph as arrays: ``states (n, D)``, ``g``, ``lmc``, ``parent`` (-1 for none),
        ``edges (m, 2)`` (child-side, parent-side) of every live edge with ``edge_cost`` (inf
        where blocked), ``edge_length``, ``edge_pdi``, ``root``, ``robot`` (``v_bot``),
        ``robot_state``, ``in_queue``, ``goal_nodes``."""
        n, m = self.n, self.m
        live = np.flatnonzero(self.e_alive[:m])
        return {
            "states": self.X[:n].copy(),
            "g": self.g[:n].copy(),
            "lmc": self.lmc[:n].copy(),
            "parent": self.parent[:n].copy(),
            "edges": np.stack([self.e_tail[live], self.e_head[live]], axis=1),
            "edge_cost": self.e_cost[live].copy(),
            "edge_length": self.e_len[live].copy(),
            "edge_pdi": self.e_pdi[live].copy(),
            "root": self.root,
            "robot": self.v_bot,
            "robot_state": self.robot_state.copy(),
            "in_queue": self.inq[:n].copy(),
            "goal_nodes": np.array(self.goal_nodes),
        }


# ==========================================================================================
# Invariants (docs/rrtx.md; RRTX.md's list), recomputed from the planner's state
# ==========================================================================================
def check_invariants(planner: RRTX, *, drained: bool = False, rtol: float = 1e-9) -> None:
    """Raise ``AssertionError`` naming the first broken invariant.

    Checks, from the arrays and from scratch: parent/children agree, parent chains reach the
    root or a disconnected node, time decreases along parents in space-time (1); parent edges
    are finite, feasible and collision-free (2, 11); ``g >= lmc`` (3); ``lmc(v) >= d(v, p) +
    lmc(p)``, with equality when ``drained`` (4); outside Q ``g - lmc <= eps`` (5); V_c empty and
    parentless non-roots at ``lmc = inf`` (6); stored costs equal costs recomputed from the
    obstacles, pedestrians and cost object (8); each live edge is in both ends' sets, ``N0+``
    edges are never culled (9); queue flags and keys match the heap (10); the robot's path is
    free (11). ``drained`` (with epsilon = 0) also checks ``g == lmc`` everywhere.
    """
    P = planner
    n, m = P.n, P.m
    sp = P.space
    X = P.X[:n]
    par = P.parent[:n]
    g, lmc = P.g[:n], P.lmc[:n]

    # 1. tree structure
    assert par[P.root] == -1, "the root has a parent"
    for v in range(n):
        for c in P.children[v]:
            assert par[c] == v, f"child {c} of {v} has parent {par[c]}"
        p = par[v]
        if p >= 0:
            assert v in P.children[p], f"{v} is missing from children of its parent {p}"
            e = P.pedge[v]
            assert P.e_tail[e] == v and P.e_head[e] == p, f"parent edge of {v} is not {v}->{p}"
            assert P.e_alive[e], f"parent edge of {v} is not live"
            if P.st:
                assert X[p, 2] < X[v, 2], f"time does not decrease from {v} to its parent {p}"
    depth_ok = np.zeros(n, dtype=bool)
    depth_ok[P.root] = True
    for v in range(n):
        u, steps, path = v, 0, []
        while not depth_ok[u] and par[u] >= 0 and steps <= n:
            path.append(u)
            u = par[u]
            steps += 1
        assert steps <= n, f"parent chain from {v} has a cycle"
        assert u == P.root or depth_ok[u] or lmc[u] == INF, (
            f"parent chain from {v} ends at {u} with lmc {lmc[u]}, not the root"
        )
        depth_ok[path] = True

    # 2 and 11. parent edges finite, feasible, collision-free now
    obs = P.obstacles + P.humans
    kids = np.flatnonzero(par >= 0)
    if kids.size:
        pe = P.pedge[kids]
        assert np.all(np.isfinite(P.e_cost[pe])), "a parent edge has infinite cost"
        w = P.e_wait[pe]
        assert np.all(sp.valid_move(X[kids[~w]], X[par[kids[~w]]])), "infeasible parent edge"
        hit = segments_in_collision(X[kids, :2], X[par[kids], :2], obs, P.robot_radius)
        assert not np.any(hit), f"tree edges of {kids[hit][:5]} touch an obstacle"

    # 3, 5. g >= lmc; consistency outside Q
    assert np.all(g >= lmc), f"g < lmc at {np.flatnonzero(~(g >= lmc))[:5]}"
    outq = ~P.inq[:n]
    fin = np.isfinite(g)
    bad = outq & fin & (g - np.where(fin, lmc, 0) > P.epsilon + 1e-12)
    assert not np.any(bad), f"g - lmc > eps outside Q at {np.flatnonzero(bad)[:5]}"
    assert not np.any(outq & ~fin & np.isfinite(lmc)), "g = inf with finite lmc outside Q"

    # 4. lmc vs parent edge
    if kids.size:
        lhs = lmc[kids]
        rhs = P.e_cost[P.pedge[kids]] + lmc[par[kids]]
        assert np.all(lhs >= rhs - rtol * (1 + rhs)), "lmc(v) < d(v, p) + lmc(p)"
        if drained:
            assert np.allclose(lhs, rhs, rtol=rtol, atol=rtol), "lmc(v) != d(v, p) + lmc(p)"
    if drained:
        assert not P.inq[:n].any(), "Q is not empty after a drain"
        both = np.isfinite(g) | np.isfinite(lmc)
        assert np.all(g[both] == lmc[both]), "g != lmc after a drain"

    # 6. orphans
    assert not P.Vc and not P.orphan[:n].any(), "V_c is not empty"
    lone = (par < 0) & (np.arange(n) != P.root)
    assert np.all(lmc[lone] == INF), f"parentless nodes with finite lmc: {np.flatnonzero(lone)[:5]}"

    # 8. stored costs from scratch
    live = np.flatnonzero(P.e_alive[:m])
    t, h = P.e_tail[live], P.e_head[live]
    w = P.e_wait[live]
    d = np.where(w, 0.0, sp.distance(X[t], X[h]))
    assert np.allclose(P.e_len[live], d, rtol=1e-12, atol=1e-12), "stored lengths differ"
    assert np.all(w | sp.valid_move(X[t], X[h])), "an edge is not a feasible move"
    lo, hi = np.minimum(t, h), np.maximum(t, h)
    a, b = X[lo, :2], X[hi, :2]
    blocked = segments_in_collision(a, b, obs, P.robot_radius)
    pdi = np.zeros(live.size)
    nw = ~w
    if np.any(nw):
        pdi[nw] = P.cost.pdi(a[nw], b[nw])
    want = np.where(blocked, INF, d * (1.0 + pdi))
    got = P.e_cost[live]
    same_inf = np.isinf(want) == np.isinf(got)
    assert np.all(same_inf), f"blocked flags differ on edges {live[~same_inf][:5]}"
    f = np.isfinite(want)
    assert np.allclose(got[f], want[f], rtol=rtol, atol=0), "stored costs differ from scratch"

    # 9. neighbour sets
    for v in range(n):
        for e in P.out_e[v]:
            assert P.e_tail[e] == v
    outs = np.zeros(m, dtype=np.int64)
    ins = np.zeros(m, dtype=np.int64)
    for v in range(n):
        oe = np.asarray(P.out_e[v], dtype=np.int64)
        ie = np.asarray(P.in_e[v], dtype=np.int64)
        oe = oe[P.e_alive[oe]]
        ie = ie[P.e_alive[ie]]
        outs[oe] += 1
        ins[ie] += 1
        assert np.all(P.e_head[ie] == v)
    assert np.all(outs[live] == 1) and np.all(ins[live] == 1), "a live edge is not in N+ and N-"
    assert np.all(P.e_alive[:m][P.e_orig[:m]]), "an original (N0+) edge was culled"

    # 10. queue
    latest = {}
    for k1, k2, ver, v in P.Q:
        if P.inq[v] and ver == P.qver[v]:
            latest[v] = (k1, k2)
    inq = set(np.flatnonzero(P.inq[:n]).tolist())
    assert inq == set(latest), "queue flags do not match the heap"
    assert P.n_queued == len(inq), "the queue count is off"
    for v, k in latest.items():
        kv = P.key(v)
        assert k == kv, f"stale key for {v}: {k} vs {kv}"

    # 11. the robot's path is free
    path = P.path()
    if path.shape[0] >= 2:
        hit = segments_in_collision(path[:-1, :2], path[1:, :2], obs, P.robot_radius)
        assert not np.any(hit), "the robot's path touches an obstacle"
