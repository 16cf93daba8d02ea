"""RRTX (Otte & Frazzoli, IJRR 35(7), 2016) in the plane and in space-time (method §8).

The module reads like the paper: ``extend`` (Alg 2), ``cull_neighbors`` (Alg 3),
``rewire_neighbors`` (Alg 4), ``reduce_inconsistency`` (Alg 5), ``find_parent`` (Alg 6),
``update_obstacles`` (Alg 8), ``propagate_descendants`` (Alg 9), ``verify_orphan`` (Alg 10),
``remove_obstacle`` (Alg 11), ``add_new_obstacle`` (Alg 12), ``verify_queue`` (Alg 13),
``update_lmc`` (Alg 14); Alg 1 (the main loop) is ``grow`` plus ``move_robot``.

The graph (nodes, edges, neighbour sets) is a :class:`~planner.rrtx.storage.Graph` the planner
keeps private and exports through :meth:`RRTX.snapshot`. Python runs the queue logic; edge
geometry, collision checks and costs are batched, the pedestrians' blocking and re-costing in
:mod:`planner.rrtx.humans`, the Dijkstra rebuild in :mod:`planner.rrtx.rebuild`.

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
- ``grow`` inserts its samples in batches (``_draw_batch``, ``_insert_batch``): one nearest
  query, one near-set query, one collision test and one engine call for all of a batch's
  edges, parents and the insertion order from a small Dijkstra over the batch, one repair of
  the tree (a rebuild, or propagation once the graph has many edges per new node); every node
  of a batch gets the radius at the batch's final size. The graph is the one inserting the
  same states one by one in that order with that radius builds (tested).
- Space-time is a receding horizon (method §8): states carry the time on the planner's clock;
  the root is the goal at the end of time (a state no move reaches but a zero-cost wait at the
  goal), with copies of the goal every ``wait_step`` seconds waiting into it; :meth:`recede`
  retires the nodes in the robot's past (their storage is reused) and adds goal copies as the
  window moves on, so the graph stays bounded however long the robot runs. :meth:`set_goal`
  re-roots the graph at a new goal, keeping every node and edge.
"""

from __future__ import annotations

import heapq
import math
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass

import numpy as np
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import dijkstra
from scipy.spatial import cKDTree

from planner.arrays import take_rows
from planner.constants import RETIRE_MARGIN, ROBOT_RADIUS
from planner.costs import CostModel, LengthCost, advance, gated_pdi, gated_pdi_start
from planner.obstacles import (
    Disc,
    HumanRect,
    HumanRects,
    Polygon,
    check_poses,
    humans_contain,
    humans_hit,
    humans_hit_boxed,
    points_in_collision,
    segments_in_collision,
)
from planner.rrtx.humans import apply_humans, predicted_hit_edges
from planner.rrtx.predicted import moving_pair_hits
from planner.rrtx.rebuild import ShortestPathTree, cull_all
from planner.rrtx.storage import Graph, index_union
from planner.spaces import Euclidean2D, SpaceTime

__all__ = ["RRTX"]

INF = math.inf
#: Default largest ball radius and steering distance ``delta`` (m): in the plane, in space-time.
DELTA_PLANE = 2.0
DELTA_SPACETIME = 4.0
#: Spacing in time of the root copies at the goal (s), as Otte's code.
WAIT_STEP = 2.0
#: Fewer samples than this go one at a time (a batch's fixed costs would not pay).
MIN_BATCH = 16
#: Default most samples per batch of ``grow``.
GROW_BATCH = 512
#: A batch of k new nodes rebuilds the tree while the graph has at most this many live edges
#: per new node: the rebuild is a C Dijkstra over every edge, propagation Python work per new
#: node (docs/rrtx.md, "Batch growth", for the measurements behind the value).
GROWTH_REBUILD = 250.0


@dataclass(frozen=True)
class _Candidates:
    """A batch's states ``X (k, D)`` (embedded ``E``) and candidate edges, as
    :meth:`RRTX._batch_candidates` leaves them: the pairs ``(rows[i], old[i])`` (new
    state, graph node; the fallback pairs last) then ``(bi[j], bj[j])`` (two new states),
    ``P`` their new states, ``fwd``/``bwd`` which directions are feasible, ``d`` the lengths,
    ``a``/``b`` the canonical segments (``times`` their ends' times, or ``None``), the started
    engine call ``pdi_done`` and the blocking tests ``sblock``/``hblock``."""

    X: np.ndarray
    E: np.ndarray
    rows: np.ndarray
    old: np.ndarray
    bi: np.ndarray
    bj: np.ndarray
    P: np.ndarray
    fwd: np.ndarray
    bwd: np.ndarray
    d: np.ndarray
    a: np.ndarray
    b: np.ndarray
    times: tuple | None
    pdi_done: Callable[[], np.ndarray]
    sblock: np.ndarray
    hblock: np.ndarray


@dataclass(frozen=True)
class GrowthBatch:
    """A batch of ``k`` samples :meth:`RRTX.grow_start` prepared: whether the start joined it
    (and the start state then), and its candidate edges (``None``: no usable sample)."""

    k: int
    start: bool
    start_state: np.ndarray
    candidates: _Candidates | None


def _static_hits(a: np.ndarray, b: np.ndarray, obstacles, robot_radius: float) -> np.ndarray:
    """``(E,)`` int32: the number of ``obstacles`` each segment ``[a, b]`` touches.

    Only the segments whose bounding box meets the square around an obstacle's bounding circle
    ``(c, rho)`` of half-side ``rho + robot_radius`` are tested exactly: a segment that touches
    the inflated obstacle has a point within that distance of ``c``, so its box meets the
    square (the square gets 1e-6 m more, against rounding). A batch's segments are mostly far
    from every obstacle, and the exact tests are elementwise, so the subset gets the bits the
    whole batch would."""
    out = np.zeros(a.shape[0], dtype=np.int32)
    if not obstacles or a.shape[0] == 0:
        return out
    x_lo, y_lo = np.minimum(a, b).T
    x_hi, y_hi = np.maximum(a, b).T
    for ob in obstacles:
        c, rho = ob.bounding_circle()
        h = rho + robot_radius + 1e-6
        maybe = (x_lo <= c[0] + h) & (x_hi >= c[0] - h) & (y_lo <= c[1] + h) & (y_hi >= c[1] - h)
        idx = np.flatnonzero(maybe)
        if idx.size:
            out[idx] += ob.hits(a[idx], b[idx], robot_radius)
    return out


def _near(obstacles: list, x: np.ndarray, reach: float, robot_radius: float) -> list:
    """The obstacles whose inflated bounding circle comes within ``reach`` of ``x``: the
    only ones a point at ``x`` or a segment from ``x`` no longer than ``reach`` can touch."""
    out = []
    for ob in obstacles:
        c, rad = ob.bounding_circle()
        if (c[0] - x[0]) ** 2 + (c[1] - x[1]) ** 2 <= (rad + robot_radius + reach) ** 2:
            out.append(ob)
    return out


class RRTX:
    """RRTX rooted at the goal, with the robot's target node ``v_bot``.

    Args:
      space: ``Euclidean2D`` or ``SpaceTime``.
      start: the robot's start position ``(x, y)`` (in space-time at time ``t_start``).
      goal: the goal position ``(x, y)`` (the root; in space-time the goal at the end of time,
        with copies at the goal every ``wait_step`` seconds of the window waiting into it).
      obstacles: static ``Disc`` / ``Polygon`` obstacles (inflated by ``robot_radius``).
      cost: ``None`` (length) or a :class:`~planner.costs.CostModel` giving the PDI of segments.
      epsilon: consistency tolerance of ``reduce_inconsistency`` (0 drains exactly).
      seed: seed of the sampler.
      robot_radius: radius of the robot disc (0.2 m, method §8).
      delta: largest ball radius and steering distance (default: 2 m in 2-D, 4 m in space-time).
      gamma: ball constant of ``r = min(delta, gamma (log n / n)^(1/D))`` (default: OMPL's).
      wait_step: spacing in time of the root copies at the goal (space-time; 2 s as Otte).
      start_bias: probability of sampling the start while it is not in the graph.
      rebuild_fraction: a batch of cost changes touching more than this fraction of the live
        edges rebuilds the tree by one Dijkstra from the root (``_rebuild_tree``) instead of
        propagating the changes node by node (0: always, ``inf``: never).
      t_start: the robot's time at the start (space-time; the planner's clock, s).
      retire_margin: :meth:`recede` retires the nodes more than this far in the robot's past (s).
      predict_humans: ``None`` (method §8: a pedestrian's rectangle blocks all future times
        until the next observation), or a horizon in seconds (space-time only, the ``rrtx-cv``
        baseline): each pedestrian walks on at the velocity given to :meth:`set_humans` and
        blocks an edge only where the robot would meet it at the same time, during that horizon
        (:mod:`planner.rrtx.predicted`).
      grow_batch: the most samples :meth:`grow` inserts together (``1``: one at a time, as
        the paper's Alg 1; docs/rrtx.md, "Batch growth").
      growth_rebuild: a batch of ``k`` new nodes is settled by one Dijkstra rebuild when the
        graph has at most ``growth_rebuild * k`` live edges, else by RRTX's propagation
        (``0``: always propagate, ``inf``: always rebuild).
      informed: informed sampling (Gammell et al. 2014; 2-D only, off by default): once the
        robot's node has a path of cost ``c_best`` (:meth:`path_cost`), samples are drawn
        uniformly from the ellipse with foci at that node and the goal and transverse diameter
        ``c_best``, within the bounds (:meth:`Euclidean2D.informed_many`). Valid for costs
        with ``cost >= length`` (every PDI >= 0: the length and the danger costs);
        docs/rrtx.md, "Informed sampling".
      informed_uniform: the share of samples still drawn uniformly over the bounds while
        informed sampling is on (``[0, 1]``): RRTX replans, and when obstacles or costs change
        the better path may leave the ellipse of the old one.

    Public state besides the settings above: ``robot_state`` (the robot's state ``(D,)``),
    ``v_bot`` (its target node, -1 until the start is in the graph), ``n`` (the number of
    live nodes), ``goal`` (the goal position) and the counters ``n_rebuilds`` (tree rebuilds
    for cost changes), ``n_growth_rebuilds`` (tree rebuilds after a batch of new nodes),
    ``n_retired`` (nodes retired into the past), ``last_recosted`` (edges whose PDI the last
    ``set_humans`` computed) and ``n_samples``. The graph itself is read through
    :meth:`snapshot`.
    """

    def __init__(
        self,
        space: Euclidean2D | SpaceTime,
        start: Sequence[float],
        goal: Sequence[float],
        obstacles: Iterable[Disc | Polygon] = (),
        cost: CostModel | None = None,
        epsilon: float = 0.01,
        seed: int | None = 0,
        robot_radius: float = ROBOT_RADIUS,
        delta: float | None = None,
        gamma: float | None = None,
        wait_step: float = WAIT_STEP,
        start_bias: float = 0.1,
        rebuild_fraction: float = 0.1,
        t_start: float = 0.0,
        retire_margin: float = RETIRE_MARGIN,
        predict_humans: float | None = None,
        grow_batch: int = GROW_BATCH,
        growth_rebuild: float = GROWTH_REBUILD,
        informed: bool = False,
        informed_uniform: float = 0.1,
    ):
        self.space = space
        self._dim = space.dim
        self._st = bool(space.is_spacetime)
        if not (np.isfinite(epsilon) and epsilon >= 0):
            raise ValueError(f"epsilon must be finite and >= 0, got {epsilon!r}")
        if not (np.isfinite(robot_radius) and robot_radius >= 0):
            raise ValueError(f"robot_radius must be finite and >= 0, got {robot_radius!r}")
        self.epsilon = float(epsilon)
        if not (rebuild_fraction >= 0):  # inf allowed (never rebuild); NaN refused
            raise ValueError(f"rebuild_fraction must be >= 0, got {rebuild_fraction!r}")
        self.rebuild_fraction = float(rebuild_fraction)
        self.n_rebuilds = 0  # tree rebuilds so far for cost changes (benchmarks and tests)
        self.n_growth_rebuilds = 0  # tree rebuilds that repaired a batch of new nodes
        self.robot_radius = float(robot_radius)
        default_delta = DELTA_SPACETIME if self._st else DELTA_PLANE
        self.delta = float(delta if delta is not None else default_delta)
        if not self.delta > 0:
            raise ValueError(f"delta must be > 0, got {delta!r}")
        self.gamma = float(gamma if gamma is not None else space.default_gamma())
        self.start_bias = float(start_bias)
        self._rng = np.random.default_rng(seed)
        self.cost: CostModel = cost if cost is not None else LengthCost()
        self._obstacles: list = list(obstacles)
        for ob in self._obstacles:
            if not isinstance(ob, Disc | Polygon):
                raise ValueError(f"obstacles must be Disc or Polygon, got {ob!r}")
        self._humans: list[HumanRect] = []
        if predict_humans is not None:
            if not self._st:
                raise ValueError("predict_humans needs a SpaceTime space; got a planar one")
            if not (np.isfinite(predict_humans) and predict_humans > 0):
                raise ValueError(f"predict_humans must be > 0 seconds; got {predict_humans!r}")
        self.predict_humans = None if predict_humans is None else float(predict_humans)
        if not (isinstance(grow_batch, int | np.integer) and grow_batch >= 1):
            raise ValueError(f"grow_batch must be an integer >= 1, got {grow_batch!r}")
        self.grow_batch = int(grow_batch)
        if not (growth_rebuild >= 0):  # inf allowed (always rebuild); NaN refused
            raise ValueError(f"growth_rebuild must be >= 0, got {growth_rebuild!r}")
        self.growth_rebuild = float(growth_rebuild)
        if not isinstance(informed, bool | np.bool_):
            raise ValueError(f"informed must be True or False, got {informed!r}")
        if informed and self._st:
            raise ValueError(
                "informed=True needs a planar (Euclidean2D) space: in space-time the samples "
                "are already bounded by the robot's and the goal's reachable cones"
            )
        if not (np.isfinite(informed_uniform) and 0.0 <= informed_uniform <= 1.0):
            raise ValueError(f"informed_uniform must be in [0, 1], got {informed_uniform!r}")
        self.informed = bool(informed)
        self.informed_uniform = float(informed_uniform)
        self._human_velocity = np.zeros((0, 2))
        self._human_t = 0.0  # the state time of the last observation (predicted mode)

        if not (np.isfinite(t_start)):
            raise ValueError(f"t_start must be finite, got {t_start!r}")
        if not (np.isfinite(retire_margin) and retire_margin >= 0):
            raise ValueError(f"retire_margin must be finite and >= 0, got {retire_margin!r}")
        self.retire_margin = float(retire_margin)
        if not (np.isfinite(wait_step) and wait_step > 0):
            raise ValueError(f"wait_step must be > 0, got {wait_step!r}")
        self.wait_step = float(wait_step)
        self.n_retired = 0

        q_start = self._check_point("start", start)
        q_goal = self._check_point("goal", goal)
        if self._st:
            self._start_state = np.array([q_start[0], q_start[1], float(t_start)])
            self._check_reachable("goal", q_start, q_goal)
            # the goal at the end of time: reached only by a zero-cost wait at the goal
            root_state = np.array([q_goal[0], q_goal[1], INF])
        else:
            self._start_state = q_start.copy()
            root_state = q_goal.copy()
        self.goal = q_goal.copy()

        self._graph = Graph(self._dim)
        self._tree = ShortestPathTree()
        # The queue Q (Alg 10, 13): a heap of (key, version, node), see verify_queue.
        self._Q: list = []
        self._n_queued = 0  # nodes in Q (the heap also holds stale entries)
        self._Vc: set[int] = set()  # the orphans V_c

        # The root; in space-time it is not indexed (no move reaches the end of time).
        G = self._graph
        self._root = G.add_node(root_state, None if self._st else space.embed(root_state))
        G.g[self._root] = G.lmc[self._root] = 0.0
        self._goal_nodes = [self._root]
        self._next_copy = 0.0  # space-time: the time of the next goal copy to add

        self.robot_state = self._start_state.copy()
        self.v_bot = -1  # the robot's target node; -1 until the start is in the graph
        self.last_recosted = 0  # edges whose PDI the last set_humans recomputed
        self.n_samples = 0
        if self._st:
            self._first_copies()

    @property
    def n(self) -> int:
        """The number of live nodes in the graph."""
        return self._graph.n_live

    # ======================================================================================
    # Helpers
    # ======================================================================================
    def _check_reachable(self, name: str, q_from: np.ndarray, q_goal: np.ndarray) -> None:
        """Space-time: the goal must be reachable within the window at ``v_max``."""
        sp = self.space
        if np.linalg.norm(q_from - q_goal) > sp.v_max * sp.horizon:
            raise ValueError(
                f"{name} {tuple(q_goal.tolist())} is farther from the robot at "
                f"{tuple(q_from.tolist())} than v_max * horizon = {sp.v_max * sp.horizon} m"
            )

    def _check_point(self, name: str, p) -> np.ndarray:
        q = np.asarray(p, dtype=float).reshape(-1)
        if q.shape != (2,) or not np.all(np.isfinite(q)):
            raise ValueError(f"{name} must be two finite numbers (x, y), got {p!r}")
        if not bool(Euclidean2D.in_bounds(self.space, q)):
            raise ValueError(
                f"{name} {tuple(q.tolist())} is outside the bounds {self.space.bounds.tolist()}"
            )
        if points_in_collision(q[None], self._obstacles, self.robot_radius)[0]:
            raise ValueError(
                f"{name} {tuple(q.tolist())} is inside an obstacle (inflated by robot_radius="
                f"{self.robot_radius})"
            )
        return q

    # ======================================================================================
    # The queue (Alg 10, 13) with keys (min(g, lmc), g), lazy deletion by version
    # ======================================================================================
    def key(self, v: int) -> tuple[float, float]:
        """The queue key ``(min(g, lmc), g)`` of ``v``, compared lexicographically."""
        G = self._graph
        g = float(G.g[v])
        return (min(g, float(G.lmc[v])), g)

    def verify_queue(self, v: int) -> None:
        """Alg 13: insert ``v`` into Q, or update its key if it is there."""
        G = self._graph
        if not G.in_queue[v]:
            G.in_queue[v] = True
            self._n_queued += 1
        ver = int(G.queue_version[v]) + 1
        G.queue_version[v] = ver
        g = float(G.g[v])
        lmc = float(G.lmc[v])
        heapq.heappush(self._Q, (lmc if lmc < g else g, g, ver, v))
        if len(self._Q) > 4 * self._n_queued + 1024:
            # Lazy deletion leaves stale entries; drop them once they dominate the heap.
            qver, inq = G.queue_version, G.in_queue
            self._Q = [q for q in self._Q if inq[q[3]] and q[2] == qver[q[3]]]
            heapq.heapify(self._Q)

    def _remove_from_queue(self, v: int) -> None:
        G = self._graph
        if G.in_queue[v]:
            G.in_queue[v] = False
            self._n_queued -= 1
            G.queue_version[v] += 1

    def verify_orphan(self, v: int) -> None:
        """Alg 10: take ``v`` out of Q and into the orphan set V_c."""
        self._remove_from_queue(v)
        self._Vc.add(v)
        self._graph.orphan[v] = True

    def _top(self):
        Q = self._Q
        G = self._graph
        while Q:
            k1, k2, ver, v = Q[0]
            if G.in_queue[v] and ver == G.queue_version[v]:
                return (k1, k2), v
            heapq.heappop(Q)
        return None, -1

    def _pop(self) -> int:
        _, v = self._top()
        heapq.heappop(self._Q)
        G = self._graph
        G.in_queue[v] = False
        self._n_queued -= 1
        G.queue_version[v] += 1
        return v

    def _clear_queue(self) -> None:
        """Q and V_c emptied (every heap entry goes stale)."""
        G, n = self._graph, self._graph.n
        self._Q = []
        G.in_queue[:n] = False
        G.queue_version[:n] += 1
        self._n_queued = 0
        G.orphan[:n] = False
        self._Vc.clear()

    # ======================================================================================
    # The algorithms
    # ======================================================================================
    def radius(self) -> float:
        """Ball radius ``r = min(delta, gamma (log n / n)^(1/D))``, n counting the new node."""
        n = self._graph.n_live + 1
        return min(self.delta, self.gamma * (math.log(n) / n) ** (1.0 / self._dim))

    def find_parent(self, lmc_cand: np.ndarray) -> int:
        """Alg 6 on the candidates ``d(v, u) + lmc(u)`` of the near set (``inf`` where the
        move is infeasible or blocked): the index of the best, or -1 when none is finite."""
        if lmc_cand.size == 0:
            return -1
        i = int(np.argmin(lmc_cand))
        return i if lmc_cand[i] < INF else -1

    def extend(self, x: np.ndarray, r: float, nearest: int = -1) -> int:
        """Alg 2: add ``x`` with the near set of radius ``r`` if it finds a parent; returns
        the new node's id or -1. All near edges are checked and costed in one batch. An empty
        near set falls back to the ``nearest`` node (Otte's code, and RRT*'s ``x_nearest``):
        a sample steered to ``delta`` from its nearest node lies outside a ball that has
        shrunk below ``delta``."""
        G = self._graph
        near = G.node_index.query_ball(self.space.embed(x), r)
        if near.size == 0:
            if nearest < 0:
                return -1
            near = np.array([nearest], dtype=np.int64)
        U = G.states[near]
        fwd = self.space.valid_move(x, U)  # x -> u, the new node's out-edges
        if not np.any(fwd & (G.lmc[near] < INF)):
            return -1  # no parent can be found: skip the edges' collision tests and costs
        bwd = self.space.valid_move(U, x)  # u -> x, its in-edges
        keep = fwd | bwd
        near, U, fwd, bwd = near[keep], U[keep], fwd[keep], bwd[keep]
        d = self.space.distance(U, x)  # the embedded metric is symmetric
        # one segment per near node, in the canonical order of its edges (both directions
        # of a pair in the plane share it)
        a, b = G.orient(U, x)
        reach = float(np.sqrt(np.max(np.sum((U[:, :2] - x[:2]) ** 2, axis=1))))
        rr = self.robot_radius
        sblock = _static_hits(a, b, _near(self._obstacles, x, reach, rr), rr)
        if self.predict_humans is None:
            hblock = humans_hit(a, b, self._humans, rr)
        else:
            # each pair is one feasible move, from the earlier state on (time increases)
            earlier = U[:, 2] <= x[2]
            src = np.where(earlier[:, None], U, x[None])
            dst = np.where(earlier[:, None], x[None], U)
            hblock = self._predicted_hits(src, dst)
        pdi = gated_pdi(self.cost, a, b, G.orient_times(U, x))
        blocked = (sblock > 0) | hblock
        cost = np.where(blocked, INF, d * (1.0 + pdi))
        cand = np.where(fwd, cost + G.lmc[near], INF)
        i = self.find_parent(cand)
        if i < 0:
            return -1
        v = G.add_node(x, self.space.embed(x))
        nf = int(np.count_nonzero(fwd))
        nb = int(np.count_nonzero(bwd))
        # v -> u: N0+(v), N-(u); u -> v: Nr+(u), N0-(v) (Alg 2 lines 6-8).
        tails = np.concatenate([np.full(nf, v), near[bwd]])
        heads = np.concatenate([near[fwd], np.full(nb, v)])
        orig = np.concatenate([np.ones(nf, bool), np.zeros(nb, bool)])
        sel = np.concatenate([np.flatnonzero(fwd), np.flatnonzero(bwd)])
        es = G.add_edges(
            tails,
            heads,
            d[sel],
            orig,
            static_hits=sblock[sel],
            human_hit=hblock[sel],
            pdi=pdi[sel],
        )
        e_par = int(es[int(np.flatnonzero(np.flatnonzero(fwd) == i)[0])])
        G.lmc[v] = cand[i]
        G.make_parent(v, int(near[i]), e_par)
        return v

    def cull_neighbors(self, v: int, r: float) -> None:
        """Alg 3: drop running out-edges of ``v`` longer than ``r``, except its parent edge.
        The edge leaves both ends' neighbour sets (see the module docstring)."""
        G = self._graph
        if G.max_running[v] <= r:
            return
        es = G.n_plus(v)
        drop = ~G.original[es] & (G.length[es] > r) & (es != G.parent_edge[v])
        if np.any(drop):
            G.cull(v, es[~drop], es[drop])
        else:
            G.update_max_running(v, es)

    def rewire_neighbors(self, v: int) -> None:
        """Alg 4: offer ``v`` as parent to its in-neighbours ``N-(v) \\ {p(v)}``."""
        G = self._graph
        if not G.g[v] > G.lmc[v] + self.epsilon:
            return
        self.cull_neighbors(v, self.radius())
        es = G.n_minus(v)
        if es.size == 0:
            return
        lmc = G.lmc
        tails = G.tail[es]
        cand = G.cost[es] + lmc[v]
        better = (lmc[tails] > cand) & (tails != G.parent[v])
        if not np.any(better):
            return
        eps = self.epsilon
        g, inq, make_parent = G.g, G.in_queue, G.make_parent
        for e, u, c in zip(es[better].tolist(), tails[better].tolist(), cand[better].tolist()):
            lmc[u] = c
            make_parent(u, v, e)
            if g[u] > c + eps or inq[u]:
                self.verify_queue(u)

    def update_lmc(self, v: int) -> None:
        """Alg 14: ``lmc(v) = min over u in N+(v) \\ V_c, p(u) != v, of d(v, u) + lmc(u)``.
        The root keeps ``lmc = 0`` (it is queued with ``g = inf`` as an orphan's neighbour)."""
        if v == self._root:
            return
        self.cull_neighbors(v, self.radius())
        G = self._graph
        es = G.n_plus(v)
        if es.size == 0:
            return
        heads = G.head[es]
        cand = G.cost[es] + G.lmc[heads]
        cand[G.orphan[heads] | (G.parent[heads] == v)] = INF
        i = int(np.argmin(cand))
        # The current parent is a candidate and lmc(v) >= d(v, p) + lmc(p), so this never
        # raises lmc(v); a node without a finite candidate keeps lmc = inf.
        if cand[i] < INF:
            G.make_parent(v, int(heads[i]), int(es[i]))
            G.lmc[v] = cand[i]

    def reduce_inconsistency(self, drain: bool = False) -> None:
        """Alg 5: pop Q while it holds work the robot's node depends on (or until empty when
        ``drain``): a popped node that is more than epsilon inconsistent gets ``update_lmc``
        and ``rewire_neighbors``; then ``g <- lmc``."""
        eps = self.epsilon
        G = self._graph
        while True:
            k, top = self._top()
            if top < 0:
                return
            b = self.v_bot
            if not drain and b >= 0:
                kb = self.key(b)
                if not (k < kb or G.lmc[b] != G.g[b] or G.g[b] == INF or G.in_queue[b]):
                    return
            v = self._pop()
            if G.g[v] > G.lmc[v] + eps:
                self.update_lmc(v)
                self.rewire_neighbors(v)
            G.g[v] = G.lmc[v]

    def propagate_descendants(self) -> np.ndarray:
        """Alg 9: orphan the subtrees of V_c, queue their other neighbours (``N+`` and
        parents) with ``g = inf``, set ``g = lmc = inf`` in the subtrees and detach them; V_c is
        then empty. Returns the orphaned nodes."""
        Vc = self._Vc
        if not Vc:
            return np.zeros(0, dtype=np.int64)
        G = self._graph
        stack = list(Vc)
        while stack:
            v = stack.pop()
            for c in G.children[v]:
                if not G.orphan[c]:
                    G.orphan[c] = True
                    Vc.add(c)
                    stack.append(c)
        orph = np.fromiter(Vc, dtype=np.int64, count=len(Vc))
        heads = [G.head[G.n_plus(v)] for v in Vc]
        heads.append(G.parent[orph][G.parent[orph] >= 0])
        nb = index_union(heads, G.n)
        nb = nb[~G.orphan[nb]]  # each neighbour queued once, however many orphans share it
        G.g[nb] = INF
        for u in nb.tolist():
            self.verify_queue(u)
        for v in Vc:
            self._remove_from_queue(v)
            G.detach(v)
            G.children[v].clear()
        G.g[orph] = INF
        G.lmc[orph] = INF
        G.orphan[orph] = False
        Vc.clear()
        return orph

    # -- obstacles (Alg 8, 11, 12) ---------------------------------------------------------
    def _hit_edges(self, ob) -> np.ndarray:
        G = self._graph
        c, rad = ob.bounding_circle()
        es = G.edges_near(c, rad + self.robot_radius)
        if es.size == 0:
            return es
        a, b = G.segments(es)
        return es[ob.hits(a, b, self.robot_radius)]

    def add_new_obstacle(self, ob) -> None:
        """Alg 12: block the edges ``ob`` hits (cost inf, length kept); a child whose parent
        edge is blocked becomes an orphan."""
        self._obstacles.append(ob)
        es = self._hit_edges(ob)
        if es.size == 0:
            return
        G = self._graph
        G.static_hits[es] += 1
        self._costs_changed(es, G.cost_values(es))

    def remove_obstacle(self, ob) -> None:
        """Alg 11: edges no longer blocked by any obstacle get their cost back; their tails
        get ``update_lmc`` and are queued when inconsistent."""
        for i, o in enumerate(self._obstacles):
            if o is ob:
                del self._obstacles[i]
                break
        else:
            raise ValueError(f"remove: {ob!r} is not one of the planner's obstacles")
        es = self._hit_edges(ob)
        if es.size == 0:
            return
        G = self._graph
        G.static_hits[es] -= 1
        self._costs_changed(es, G.cost_values(es))

    def _costs_changed(self, es: np.ndarray, new: np.ndarray) -> None:
        """Store new costs for edges ``es``: increases of parent edges are handled as Alg 12
        (verify_orphan, then propagate_descendants), decreases as Alg 11 (update_lmc of the
        tail, verify_queue). The caller runs ``reduce_inconsistency``.

        Edges whose cost is bit-identical need no work. A batch that changes more than
        ``rebuild_fraction`` of the live edges (pedestrians whose future regions cover most of
        the graph) rebuilds the tree at once (``_rebuild_tree``): propagating it node by node
        would orphan and reconnect most of the tree in Python anyway."""
        G = self._graph
        old = G.cost[es]
        changed = new != old  # inf == inf: a blocked edge that stays blocked is no change
        if not np.any(changed):
            return
        es, old, new = es[changed], old[changed], new[changed]
        G.cost[es] = new
        if es.size > self.rebuild_fraction * np.count_nonzero(G.alive[: G.m]):
            self._rebuild_tree()
            return
        # Increases first, with their orphans propagated, so that update_lmc below never
        # sees a stale lmc of a node whose path just got dearer (it could then raise a
        # node's lmc above its children's, which no later step repairs).
        inc = new > old
        if np.any(inc):
            ei = es[inc]
            tails = G.tail[ei]
            for v in tails[G.parent_edge[tails] == ei].tolist():
                self.verify_orphan(v)
            orphaned = self.propagate_descendants()
        else:
            orphaned = np.zeros(0, dtype=np.int64)
        dec = new < old
        if np.any(dec):
            # Nodes orphaned just now need no update_lmc: every out-neighbour of theirs is
            # queued with g = inf and rewires into them when popped (Alg 9, 4).
            mask = np.zeros(G.n, dtype=bool)
            mask[G.tail[es[dec]]] = True
            mask[orphaned] = False
            for v in np.flatnonzero(mask).tolist():
                self.update_lmc(v)
                if G.lmc[v] != G.g[v] or G.in_queue[v]:
                    self.verify_queue(v)

    def _rebuild_tree(self, growth: bool = False) -> None:
        """The shortest-path tree of the current costs (:mod:`planner.rrtx.rebuild`):
        ``g = lmc =`` the shortest-path cost, parents the Dijkstra predecessors, Q and V_c
        empty. This is where RRTX's propagation ends after a full drain with epsilon = 0
        (every invariant holds, exactly consistent), reached in one batch. Then every node's
        running edges are culled: dropping non-tree edges keeps it a shortest-path tree."""
        G = self._graph
        non_tree = self._tree.rebuild(G, self._root)
        self._clear_queue()
        if growth:
            self.n_growth_rebuilds += 1
        else:
            self.n_rebuilds += 1
        r = self.radius()
        if np.any(G.max_running[: G.n] > r):  # else no running edge can be culled
            cull_all(G, non_tree, r)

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

    def set_humans(
        self,
        poses: np.ndarray,
        time: float | None = None,
        velocities: np.ndarray | None = None,
        meanwhile: Callable[[], None] | None = None,
    ) -> None:
        """Pedestrians at ``poses (H, 3)`` (world frame, observed at ``time``): their rectangles
        become the moving obstacles (blocking all future times until the next call, method §8;
        with ``predict_humans``, walking on at ``velocities (H, 2)`` for that horizon from the
        robot's current time, zero velocity when not given) and the danger cost's inputs.
        Every edge whose cost changes (near the old or new
        rectangles, near the new future regions, or with a nonzero PDI before) is re-costed
        in one batch (:func:`planner.rrtx.humans.apply_humans`), and the changes are
        propagated (module docstring). ``meanwhile`` runs while the engine re-costs, after
        the blocking test and before the costs change (a navigator prepares its tick's
        growth there, :meth:`grow_start`)."""
        poses = check_poses(poses)
        if velocities is None:
            velocities = np.zeros((poses.shape[0], 2))
        velocities = np.asarray(velocities, dtype=float).reshape(-1, 2)
        if velocities.shape != (poses.shape[0], 2) or not np.all(np.isfinite(velocities)):
            raise ValueError(
                f"set_humans: velocities must be finite ({poses.shape[0]}, 2); got {velocities!r}"
            )
        self._humans = HumanRects(poses)  # one batch, its arrays shared by every test
        self._human_velocity = velocities
        if self._st:
            self._human_t = float(self.robot_state[2])
        if getattr(self.cost, "uses_time", False):
            # a time-dependent cost measures time from the observation: the given time, else
            # the robot's (the pedestrians are sensed now)
            t_obs = time if time is not None else (self._human_t if self._st else 0.0)
            self.cost.set_humans(poses, time=float(t_obs))
        else:
            self.cost.set_humans(poses)
        G = self._graph
        hits = None
        if self.predict_humans is not None:

            def hits():
                return predicted_hit_edges(
                    G,
                    self._humans,
                    self.robot_radius,
                    self._human_velocity,
                    self.predict_humans,
                    self._human_t,
                )

        es, recosted = apply_humans(
            G, self.cost, self._humans, self.robot_radius, hits, meanwhile=meanwhile
        )
        if es.size:
            self.last_recosted = recosted
            self._costs_changed(es, G.cost_values(es))
        self.propagate_descendants()
        if self.v_bot >= 0:
            self.verify_queue(self.v_bot)
        self.reduce_inconsistency()
        self._update_robot_target()

    # -- the robot ------------------------------------------------------------------------
    def _robot_edge_ok(self, u: int) -> bool:
        x = self.robot_state
        y = self._graph.states[u]
        if self._st and u == self._root:
            # the end of time: reached by waiting at the goal, from the goal only
            return bool(np.allclose(x[:2], y[:2], rtol=0.0, atol=1e-9))
        if np.array_equal(x, y):
            return True
        if not bool(self.space.valid_move(x, y)):
            return False
        if self.predict_humans is None:
            if humans_hit(x[None, :2], y[None, :2], self._humans, self.robot_radius)[0]:
                return False
        elif self._predicted_hits(x[None], y[None])[0]:
            return False
        return not bool(
            segments_in_collision(x[None, :2], y[None, :2], self._obstacles, self.robot_radius)[0]
        )

    def segments_free(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        """``(k,)`` bool: the spatial segments ``[a[i], b[i]]`` (``(k, 2)`` each) miss every
        static obstacle and every pedestrian's current rectangle (inflated by the robot
        radius), at any time: the spatial tests of an edge, without its timing."""
        a = np.asarray(a, dtype=float).reshape(-1, 2)
        b = np.asarray(b, dtype=float).reshape(-1, 2)
        rr = self.robot_radius
        hit = _static_hits(a, b, self._obstacles, rr) > 0
        return ~(hit | humans_hit(a, b, self._humans, rr))

    def move_costs(self, A: np.ndarray, B: np.ndarray) -> np.ndarray:
        """``(k,)`` costs of the straight moves ``A[i] -> B[i]`` (states ``(k, D)`` each) under
        the planner's current obstacles, pedestrians and cost: ``d(a, b) (1 + PDI)`` as an
        edge of the graph would cost (the same collision tests and engine call as
        :meth:`extend`), ``inf`` where the move is infeasible (in space-time: backwards in time
        or faster than ``v_max``) or blocked. A move that does not change the state costs 0.
        One batch for all ``k`` moves (one engine call). For moves that are not edges of the
        graph, e.g. a plan executed with other timing (:class:`~planner.navigator.Navigator`'s
        ``retime``)."""
        A = np.asarray(A, dtype=float).reshape(-1, self._dim)
        B = np.asarray(B, dtype=float).reshape(-1, self._dim)
        if A.shape != B.shape:
            raise ValueError(f"move_costs: A and B must have one shape; got {A.shape}, {B.shape}")
        out = np.full(A.shape[0], INF)
        same = np.all(A == B, axis=1)
        out[same] = 0.0
        ok = np.flatnonzero(~same & self.space.valid_move(A, B))
        if ok.size == 0:
            return out
        G = self._graph
        U, X = A[ok], B[ok]
        a, b = G.orient(U, X)
        pdi_done = gated_pdi_start(self.cost, a, b, G.orient_times(U, X))  # runs meanwhile
        rr = self.robot_radius
        blocked = _static_hits(a, b, self._obstacles, rr) > 0
        if self.predict_humans is None:
            blocked |= humans_hit(a, b, self._humans, rr)
        else:  # in space-time a feasible move runs from U (earlier) to X
            blocked |= self._predicted_hits(U, X)
        pdi = pdi_done()
        out[ok] = np.where(blocked, INF, self.space.distance(U, X) * (1.0 + pdi))
        return out

    def _predicted_hits(self, A: np.ndarray, B: np.ndarray) -> np.ndarray:
        """``(k,)`` bool: the moves from states ``A`` to ``B`` (``(k, 3)`` each, ``A`` the
        earlier) that meet a pedestrian walking on at their velocity (``predict_humans`` mode;
        ``tau = t - t_obs`` seconds after the observation on the planner's clock)."""
        k, h = A.shape[0], len(self._humans)
        if h == 0 or k == 0:
            return np.zeros(k, dtype=bool)
        which = np.repeat(np.arange(h), k)
        hit = moving_pair_hits(
            np.tile(A[:, :2], (h, 1)),
            np.tile(B[:, :2], (h, 1)),
            np.tile(A[:, 2] - self._human_t, h),
            np.tile(B[:, 2] - self._human_t, h),
            which,
            self._humans,
            self._human_velocity,
            self.predict_humans,
            self.robot_radius,
        )
        return hit.reshape(h, k).any(axis=0)

    def _update_robot_target(self, search: bool = False) -> None:
        """A new target when the robot's node is cut off (lmc inf) or its edge is blocked
        (or always, with ``search``):
        the node minimising ``d(robot, u) (1 + PDI) + lmc(u)`` over feasible free moves, in a
        ball of radius ``max(r, d(robot, v_bot))`` doubled up to the whole space (Otte).
        A robot without a target (the start not in the graph yet, or nothing reachable
        before) searches the same way. When nothing is reachable the robot has no target
        (``v_bot = -1``, :meth:`path` empty, it waits) and its state becomes the start sample
        that ``grow`` tries to insert."""
        b = self.v_bot
        G = self._graph
        if not search and b >= 0 and G.lmc[b] < INF and self._robot_edge_ok(b):
            return
        x = self.robot_state
        rr = self.radius()
        if b >= 0:
            rr = max(rr, float(self.space.distance(x, G.states[b])))
        lo, hi = self.space.bounds[:, 0], self.space.bounds[:, 1]
        span = float(np.linalg.norm(hi - lo))
        if self._st:
            span += self.space.c_t * self.space.horizon
        predicted = self.predict_humans is not None
        while True:
            near = G.node_index.query_ball(self.space.embed(x), rr)
            near = near[np.isfinite(G.lmc[near])]
            near = near[self.space.valid_move(x, G.states[near])]
            if near.size:
                U = G.states[near]
                a = np.repeat(x[None, :2], near.size, axis=0)
                free = ~segments_in_collision(a, U[:, :2], self._obstacles, self.robot_radius)
                if predicted:
                    free &= ~self._predicted_hits(np.repeat(x[None], near.size, axis=0), U)
                else:
                    free &= ~humans_hit(a, U[:, :2], self._humans, self.robot_radius)
                near, U, a = near[free], U[free], a[free]
            if near.size:
                d = self.space.distance(x, U)
                times = G.orient_times(np.broadcast_to(x, U.shape), U)
                score = d * (1.0 + gated_pdi(self.cost, a, U[:, :2], times)) + G.lmc[near]
                self.v_bot = int(near[int(np.argmin(score))])
                return
            if rr >= span:
                # Nothing reachable: the robot waits (path() is empty) and retries later.
                self.v_bot = -1
                self._start_state = self.robot_state.copy()
                return
            rr *= 2.0

    def place_robot(
        self, xy: Sequence[float], t: float | None = None, *, retarget: bool = False
    ) -> None:
        """The robot measured at ``xy`` (in space-time at state time ``t``), off its path: a
        robot that did not follow the plan (it executed an older one, or slipped). Its target
        is kept when the move to it is still feasible and free, else the best reachable node
        is searched as for an orphaned target (:meth:`_update_robot_target`). ``retarget``
        searches in any case: a robot that ran ahead of its plan in time (executed faster)
        can have passed its old target, which a slack in time keeps feasible behind it."""
        q = np.asarray(xy, dtype=float).reshape(-1)
        if q.shape != (2,) or not np.all(np.isfinite(q)):
            raise ValueError(f"xy must be two finite numbers (x, y), got {xy!r}")
        if self._st:
            if t is None or not np.isfinite(t):
                raise ValueError(f"t must be a finite state time in space-time, got {t!r}")
            self.robot_state = np.array([q[0], q[1], float(t)])
        else:
            self.robot_state = q.copy()
        if self.v_bot < 0:
            self._start_state = self.robot_state.copy()  # the start sample is where it is now
        self._update_robot_target(search=retarget)

    def move_robot(self, dt: float) -> None:
        """Advance the robot by ``dt`` seconds along its path (Alg 1's robot update): in
        space-time by time along each edge (the edge's own speed), in the plane at ``v_max``.
        A robot without a path stays where it is (in space-time its clock still runs), and
        one at the goal waits there."""
        if not (np.isfinite(dt) and dt >= 0):
            raise ValueError(f"dt must be finite and >= 0, got {dt!r}")
        G = self._graph
        b = self.v_bot
        if b < 0 or not G.lmc[b] < INF:
            if self._st:
                self.robot_state[2] += dt
                if self.v_bot < 0:
                    self._start_state = self.robot_state.copy()
            return
        rem = dt
        while rem > 0:
            b = self.v_bot
            if self._st and b == self._root:
                self.robot_state[2] += rem  # waiting at the goal
                return
            y = G.states[b]
            if self._st:
                span = y[2] - self.robot_state[2]
                step = rem
            else:
                span = float(np.linalg.norm(y - self.robot_state))
                step = rem * self.space.v_max
            if step >= span:
                self.robot_state = y.copy()
                rem -= span if self._st else span / self.space.v_max
                if G.parent[b] < 0:
                    if self._st:
                        self.robot_state[2] += rem  # at a disconnected node: stay
                    return  # (in the plane: at the root, or a disconnected node)
                self.v_bot = int(G.parent[b])
            else:
                s = step / span if span > 0 else 1.0
                self.robot_state = self.space.interpolate(self.robot_state, y, s)
                rem = 0.0

    # ======================================================================================
    # The receding horizon in space-time (method §8)
    # ======================================================================================
    def _window_end(self) -> float:
        """The latest time of a goal copy: no path can arrive later."""
        return (
            float(self._graph.states[self._goal_nodes[-1], 2])
            if len(self._goal_nodes) > 1
            else -INF
        )

    def _first_copies(self) -> None:
        """Goal copies every ``wait_step`` (on the planner's clock) from the earliest time
        the robot can arrive to the end of the window."""
        sp = self.space
        t0 = float(self.robot_state[2])
        earliest = t0 + np.linalg.norm(self.robot_state[:2] - self.goal) / sp.v_max
        self._next_copy = math.ceil(earliest / self.wait_step) * self.wait_step
        self._add_goal_copies(t0 + sp.horizon)

    def _add_goal_copies(self, t_end: float) -> int:
        """Goal copies up to ``t_end``, each waiting into the root for free while the goal is
        clear, with the in-edges of its near set (as ``extend`` would give it) and offered as
        parent to them (Alg 4). Returns the number added."""
        added = 0
        while self._next_copy <= t_end + 1e-9:
            self._add_goal_copy(self._next_copy)
            self._next_copy += self.wait_step
            added += 1
        return added

    def _add_goal_copy(self, t: float) -> int:
        G = self._graph
        sp = self.space
        rr = self.robot_radius
        x = np.array([self.goal[0], self.goal[1], t])
        q = x[None, :2]  # the wait is the zero-length segment at the goal
        near = G.node_index.query_ball(sp.embed(x), self.radius())
        c = G.add_node(x, sp.embed(x))
        if self.predict_humans is None:
            person = humans_hit(q, q, self._humans, rr)
        else:  # waiting at the goal from t on, while the prediction lasts
            person = self._predicted_hits(x[None], G.states[self._root][None])
        free = ~((_static_hits(q, q, self._obstacles, rr) > 0) | person)
        e = G.add_edges(
            np.array([c]),
            np.array([self._root]),
            np.array([0.0]),
            np.array([True]),
            static_hits=_static_hits(q, q, self._obstacles, rr),
            human_hit=~free if self._humans else np.array([False]),
            pdi=np.zeros(1),
            waiting=True,
        )[0]
        if free[0]:
            G.make_parent(c, self._root, e)
            G.lmc[c] = 0.0
        self._goal_nodes.append(c)
        # the in-edges u -> c of the near set (running edges of u, Alg 2 lines 7-8)
        near = near[~np.isin(near, self._goal_nodes)]  # a copy waits into the root only
        if near.size:
            U = G.states[near]
            into = sp.valid_move(U, x)
            near, U = near[into], U[into]
        if near.size:
            d = sp.distance(U, x)
            a, b = G.orient(U, x)
            reach = float(np.sqrt(np.max(np.sum((a - x[:2]) ** 2, axis=1))))
            sblock = _static_hits(a, b, _near(self._obstacles, x, reach, rr), rr)
            if self.predict_humans is None:
                hblock = humans_hit(a, b, self._humans, rr)
            else:  # u (earlier) -> the copy
                hblock = self._predicted_hits(U, np.broadcast_to(x, U.shape))
            pdi = gated_pdi(self.cost, a, b, G.orient_times(U, x))
            G.add_edges(
                near,
                np.full(near.size, c),
                d,
                np.zeros(near.size, bool),
                static_hits=sblock,
                human_hit=hblock,
                pdi=pdi,
            )
        G.g[c] = INF
        self.rewire_neighbors(c)
        G.g[c] = G.lmc[c]
        return c

    def _connect_root(self, v: int) -> None:
        """The plane: edges both ways between the new root ``v`` and its near set (its
        out-edges original, the in-edges running edges of their tails, as ``extend``)."""
        G = self._graph
        x = G.states[v]
        near = G.node_index.query_ball(self.space.embed(x), self.radius())
        near = near[near != v]
        if near.size == 0:
            return
        U = G.states[near]
        d = self.space.distance(U, x)
        a, b = G.orient(U, x)
        rr = self.robot_radius
        sblock = _static_hits(a, b, self._obstacles, rr)
        hblock = humans_hit(a, b, self._humans, rr)
        pdi = gated_pdi(self.cost, a, b)
        k = near.size
        G.add_edges(
            np.concatenate([np.full(k, v), near]),
            np.concatenate([near, np.full(k, v)]),
            np.concatenate([d, d]),
            np.concatenate([np.ones(k, bool), np.zeros(k, bool)]),
            static_hits=np.concatenate([sblock, sblock]),
            human_hit=np.concatenate([hblock, hblock]),
            pdi=np.concatenate([pdi, pdi]),
        )

    def recede(self) -> int:
        """Move the space-time window on to the robot's time (method §8, receding horizon):
        retire every node more than ``retire_margin`` seconds in the robot's past, with its
        edges (their storage is reused), and add the goal copies that came into the window.
        Nothing changes for the nodes that stay: an edge leads forward in time, so no live
        node has its parent, or any out-neighbour, in the past, and every ``lmc`` and ``g``
        keeps its value (the invariants and the Dijkstra oracle hold as before). Returns the
        number of nodes retired (0 in the plane)."""
        if not self._st:
            return 0
        G = self._graph
        assert not self._Vc, "recede between operations only (V_c must be empty)"
        t = float(self.robot_state[2])
        n = G.n
        old = np.flatnonzero(G.node_alive[:n] & (G.states[:n, 2] < t - self.retire_margin))
        if old.size:
            for v in old[G.in_queue[old]].tolist():
                self._remove_from_queue(v)
            G.remove_nodes(old)
            gone = set(old.tolist())
            self._goal_nodes = [v for v in self._goal_nodes if v not in gone]
            self.n_retired += int(old.size)
        G.recycle()
        self._add_goal_copies(t + self.space.horizon)
        return int(old.size)

    def set_goal(self, goal: Sequence[float]) -> None:
        """Re-root the graph at a new goal (``(x, y)``): the nodes and edges stay (their
        geometry, blocking and danger do not depend on the goal); the old goal's copies leave,
        the root moves to the new goal with copies over the window (space-time), and one
        Dijkstra from the root gives every node its cost to the new goal (the state a full
        drain with epsilon = 0 reaches). A goal outside the bounds, in an obstacle or out of
        reach within the window is refused with a ``ValueError``, the planner unchanged."""
        q = self._check_point("goal", goal)
        if self._st:
            self._check_reachable("goal", self.robot_state[:2], q)
        G = self._graph
        self._clear_queue()
        if self._st:
            copies = np.asarray(self._goal_nodes[1:], dtype=np.int64)
            G.remove_nodes(copies, detach_children=True)
            G.recycle()
            self._goal_nodes = [self._root]
            self.goal = q.copy()
            G.states[self._root, :2] = q
            self._first_copies()
            if self.v_bot >= 0 and not G.node_alive[self.v_bot]:
                self.v_bot = -1
        else:
            # the root is a sample at the old goal: a new root node at the new goal
            self.goal = q.copy()
            root = G.add_node(q, self.space.embed(q))
            self._connect_root(root)
            self._root = root
            self._goal_nodes = [root]
        self._rebuild_tree()
        self._update_robot_target()

    # ======================================================================================
    # Public loop and inspection
    # ======================================================================================
    def _informed_set(self) -> tuple[np.ndarray, float] | None:
        """The focus ``(2,)`` and ``c_best`` of informed sampling (the robot's node and its
        cost-to-goal ``lmc``; the other focus is the goal), or ``None`` while sampling is
        uniform: informed sampling off, or no path yet (``c_best`` infinite)."""
        if not self.informed or self.v_bot < 0:
            return None
        c_best = float(self._graph.lmc[self.v_bot])
        if not np.isfinite(c_best):
            return None
        return self._graph.states[self.v_bot].copy(), c_best

    def _sample(self) -> tuple[np.ndarray | None, bool]:
        if self.v_bot < 0 and self._rng.random() < self.start_bias:
            return self._start_state.copy(), True
        inf_set = self._informed_set()
        if inf_set is not None and self._rng.random() >= self.informed_uniform:
            focus, c_best = inf_set
            return self.space.informed_many(self._rng, 1, focus, self.goal, c_best)[0], False
        if self._st:
            # the latest arrival at the goal bounds the samples' times (Otte's rule)
            end = np.array([self.goal[0], self.goal[1], self._window_end()])
        else:
            end = self._graph.states[self._root]
        x = self.space.sample(self._rng, self.robot_state, end)
        return x, False

    def _sample_many(self, k: int) -> tuple[np.ndarray, np.ndarray]:
        """``k`` samples at once (``(k, D)``) and which are usable (``(k,)`` bool: in
        space-time a state must be reachable from the robot and reach the goal in time)."""
        if self._st:
            end = np.array([self.goal[0], self.goal[1], self._window_end()])
        else:
            end = self._graph.states[self._root]
        inf_set = self._informed_set()
        if inf_set is None:  # (no draw spent here: the same stream as without the option)
            return self.space.sample_many(self._rng, k, self.robot_state, end)
        focus, c_best = inf_set
        informed = self._rng.random(k) >= self.informed_uniform
        X = np.empty((k, self._dim))
        n_inf = int(informed.sum())
        X[~informed] = self.space.sample_many(self._rng, k - n_inf, self.robot_state, end)[0]
        X[informed] = self.space.informed_many(self._rng, n_inf, focus, self.goal, c_best)
        return X, np.ones(k, dtype=bool)

    def _in_window_many(self, X: np.ndarray) -> np.ndarray:
        """:meth:`_in_window` of the states ``X (k, D)`` -> ``(k,)`` bool."""
        ok = np.asarray(self.space.in_bounds(X), dtype=bool)
        if self._st:
            ok &= (X[:, 2] > self.robot_state[2]) & (X[:, 2] <= self._window_end())
        return ok

    def _in_window(self, x: np.ndarray) -> bool:
        """A state the robot can still use: in space-time, between its time and the last
        goal copy's (a steered sample may leave that window)."""
        if not bool(self.space.in_bounds(x)):
            return False
        return not self._st or (self.robot_state[2] < x[2] <= self._window_end())

    def grow(self, n: int, batch: int | None = None, min_batch: int = MIN_BATCH) -> int:
        """Alg 1's sampling loop for ``n`` samples; returns the number of nodes added.

        ``batch`` (default ``grow_batch``) is the most samples inserted together
        (:meth:`_grow_batch`: one spatial query, one collision test and one engine call for all
        their edges, one repair of the tree); a batch never outgrows the graph it joins (at
        most ``max(MIN_BATCH, n)`` samples for ``n`` live nodes), and fewer than ``min_batch``
        (default ``MIN_BATCH``) samples, or ``batch = 1``, go one at a time as in the paper
        (:meth:`_grow_one`). A replanning tick's few samples pass ``min_batch=2``: one engine
        call for all of them instead of one per sample (docs/rrtx.md, choice 17)."""
        if n < 0:
            raise ValueError(f"grow: n must be >= 0, got {n!r}")
        batch = self.grow_batch if batch is None else int(batch)
        if batch < 1:
            raise ValueError(f"grow: batch must be >= 1, got {batch!r}")
        if min_batch < 1:
            raise ValueError(f"grow: min_batch must be >= 1, got {min_batch!r}")
        G = self._graph
        added = 0
        left = int(n)
        while left > 0:
            k = min(left, batch, max(MIN_BATCH, G.n_live))
            if k < min_batch:
                k = left if batch >= min_batch else min(left, batch)
                for _ in range(k):
                    added += self._grow_one()
            else:
                added += self._grow_batch(k)
            left -= k
        self._recycle_dead()
        return added

    def _recycle_dead(self) -> None:
        """Make the ids of edges culled meanwhile reusable once many are dead: in batches,
        since recycling rewrites the N- list of every head of a dead edge (Python work per
        node)."""
        G = self._graph
        if G.n_dead() > max(4096, G.m // 8):
            G.recycle()

    def grow_start(self, n: int, min_batch: int = MIN_BATCH) -> GrowthBatch | None:
        """The part of ``grow(n, min_batch=min_batch)`` that needs no tree, when ``grow`` would
        insert the ``n`` samples as one batch, when the robot has a target (else ``None``):
        they are drawn, steered and filtered, and their candidate edges found, tested against
        obstacles and pedestrians, and their engine call started (a two-pass call advanced:
        its second pass runs while the tree is repaired). :meth:`grow_finish` inserts them.

        Between the two, the planner may re-cost and repair its tree (:meth:`set_humans`
        prepares a tick's growth this way while the engine re-costs the graph) but must not
        add or remove nodes, obstacles or pedestrians, or move the robot. The samples, edges
        and tree are those ``grow`` would make after the repair, from the same random draws,
        unless the repair leaves the robot without a target (:meth:`grow_finish`). With
        informed sampling on and a solution (whose cost the repair changes) it prepares
        nothing."""
        if self.v_bot < 0 or self._informed_set() is not None:
            # the start may join the batch, or the samples follow the solution's cost: both
            # are drawn from the repaired tree
            return None
        if n < min_batch or n > min(self.grow_batch, max(MIN_BATCH, self._graph.n_live)):
            return None
        batch = self._prepare_batch(int(n))
        if batch.candidates is not None:
            # a two-pass engine call's second pass now: it runs while the tree is repaired
            # (its gate pass is queued behind the re-cost, which this waits for)
            advance(batch.candidates.pdi_done)
        return batch

    def grow_finish(self, batch: GrowthBatch) -> int:
        """Insert the batch :meth:`grow_start` prepared, on the tree as it is now (as ``grow``
        would, recycling the ids of culled edges when many are dead); returns the number of
        nodes added. A robot that lost its target in between has the start drawn after the
        batch, and tried alone."""
        added = self._finish_batch(batch) + self._late_start(batch.k)
        self._recycle_dead()
        return added

    def _grow_one(self) -> int:
        """One pass of Alg 1's sampling loop: sample, steer, extend, rewire, reduce; returns
        1 when a node was added."""
        G = self._graph
        self.n_samples += 1
        r = self.radius()
        x, is_start = self._sample()
        if x is None:
            return 0
        j, dj = G.node_index.nearest(self.space.embed(x))
        if j < 0 or dj <= 1e-9:
            return 0
        if not is_start and dj > self.delta:
            x = self.space.steer(x, G.states[j], self.delta)
            if not self._in_window(x):
                return 0
        if not self._point_free(x[None])[0]:
            return 0
        # (an unsteered start sample far from every node waits for the graph to come
        # near: an edge longer than delta would carry the robot far on one segment)
        v = self.extend(x, r, nearest=-1 if is_start and dj > self.delta else j)
        if v < 0:
            return 0
        self.rewire_neighbors(v)
        G.g[v] = G.lmc[v]
        if is_start:
            self.v_bot = v
        self.reduce_inconsistency()
        return 1

    def _point_free(self, X: np.ndarray) -> np.ndarray:
        """``(k,)`` bool: states ``X (k, D)`` outside the inflated obstacles and the
        pedestrians (in ``predict_humans`` mode: outside them at the state's time)."""
        rr = self.robot_radius
        free = ~points_in_collision(X[:, :2], self._obstacles, rr)
        if self.predict_humans is None:
            free &= ~humans_contain(X[:, :2], self._humans, rr)
        else:
            free &= ~self._predicted_hits(X, X)
        return free

    def _grow_batch(self, k: int) -> int:
        """``k`` samples of Alg 1 at once: drawn together, steered towards their nearest node
        of the graph as it was before the batch, kept when inside the window and free
        (:meth:`_draw_batch`), then inserted by :meth:`_insert_batch`. While the start is not
        in the graph each sample is the start with probability ``start_bias``; when any is,
        the start joins the batch (unsteered), and is tried once more alone after it when it
        found no parent (:meth:`_grow_one_start`). Returns the number of nodes added."""
        return self._finish_batch(self._prepare_batch(k))

    def _prepare_batch(self, k: int) -> GrowthBatch:
        """What :meth:`_grow_batch` does before it needs the tree: draw, steer and filter the
        ``k`` samples, and start their candidate edges' tests and costs
        (:meth:`_batch_candidates`)."""
        self.n_samples += k
        # (the draws for the start only while it is not in the graph: the same random stream)
        start = self.v_bot < 0 and bool(np.any(self._rng.random(k) < self.start_bias))
        X, near = self._draw_batch(k)
        G = self._graph
        if start:
            # the start joins the batch unsteered (one copy: further start draws of the batch
            # would be the same state), with no fallback when it is far from every node (an
            # edge longer than delta would carry the robot far on one segment)
            x = self._start_state
            j, dj = G.node_index.nearest(self.space.embed(x))
            if j >= 0 and dj > 1e-9 and self._point_free(x[None])[0]:
                X = np.concatenate([x[None], X])
                near = np.concatenate([[j if dj <= self.delta else -1], near])
            else:
                start = False
        cand = self._batch_candidates(X, near) if X.shape[0] else None
        return GrowthBatch(k, start, self._start_state.copy(), cand)

    def _finish_batch(self, batch: GrowthBatch) -> int:
        """The rest of :meth:`_grow_batch`: insert the prepared batch; returns the number of
        nodes added."""
        G = self._graph
        if batch.candidates is None:
            ids = np.zeros(0, dtype=np.int64)
        else:
            ids = self._insert_candidates(batch.candidates)
        if batch.start:
            hit = np.flatnonzero(np.all(G.states[ids] == batch.start_state, axis=1))
            if hit.size:
                self.v_bot = int(ids[hit[0]])
            else:  # a second try, with the batch's nodes now in the graph
                ids = np.concatenate([ids, [0] * self._grow_one_start()])
        return int(ids.size)

    def _late_start(self, k: int) -> int:
        """For a batch of ``k`` samples prepared while the robot had a target (no start
        draws) that lost it since: the start is drawn as the batch would have drawn it, and
        tried alone (:meth:`_grow_one_start`). Returns the number of nodes added."""
        if self.v_bot >= 0 or not np.any(self._rng.random(k) < self.start_bias):
            return 0
        return self._grow_one_start()

    def _draw_batch(self, k: int) -> tuple[np.ndarray, np.ndarray]:
        """``k`` samples drawn, steered towards their nearest node (one query for all) and
        filtered: the usable states ``(k', D)`` and the nodes they were steered towards
        ``(k',)`` (their fallback parents)."""
        G = self._graph
        sp = self.space
        X, ok = self._sample_many(k)
        X = X[ok]
        none = (np.zeros((0, self._dim)), np.zeros(0, dtype=np.int64))
        if X.shape[0] == 0:
            return none
        near, dn = G.node_index.nearest_many(sp.embed(X))
        keep = (near >= 0) & (dn > 1e-9)
        X, near, dn = X[keep], near[keep], dn[keep]
        far = dn > self.delta
        if np.any(far):  # saturate to delta towards the nearest node (Alg 1)
            eu = sp.embed(G.states[near[far]])
            ex = sp.embed(X[far])
            X[far] = sp.unembed(eu + (ex - eu) * (self.delta / dn[far])[:, None])
        keep = self._in_window_many(X)
        keep[keep] = self._point_free(X[keep])
        X, near = X[keep], near[keep]
        # two samples steered onto one state (or drawn twice): the later is dropped
        _, first = np.unique(X, axis=0, return_index=True)
        if first.size < X.shape[0]:
            first.sort()
            X, near = X[first], near[first]
        return X, near

    def _grow_one_start(self) -> int:
        """Try the start sample alone (as :meth:`_grow_one` does when it draws the start)."""
        G = self._graph
        x = self._start_state.copy()
        j, dj = G.node_index.nearest(self.space.embed(x))
        if j < 0 or dj <= 1e-9 or not self._point_free(x[None])[0]:
            return 0
        v = self.extend(x, self.radius(), nearest=-1 if dj > self.delta else j)
        if v < 0:
            return 0
        self.rewire_neighbors(v)
        G.g[v] = G.lmc[v]
        self.v_bot = v
        self.reduce_inconsistency()
        return 1

    def batch_radius(self, k: int) -> float:
        """The ball radius of a batch of ``k`` samples: ``r`` at the graph's size once all of
        them are in, the radius the batch's last node would get one sample at a time (the
        smallest of the batch; see docs/rrtx.md, "Batch growth")."""
        n = self._graph.n_live + k
        return min(self.delta, self.gamma * (math.log(n) / n) ** (1.0 / self._dim))

    def _insert_batch(
        self, X: np.ndarray, nearest: np.ndarray, r: float | None = None
    ) -> np.ndarray:
        """Insert the states ``X (k, D)`` together (Alg 2 for all of them, then one repair of
        the tree); ``nearest (k,)`` is each state's fallback node when its near set is empty
        (the node it was steered towards; -1: none). Returns the ids of the added nodes
        ``(k',)`` in their insertion order.

        What it builds is what inserting the same states one by one in that order, each with
        the ball radius ``r`` (default :meth:`batch_radius`), would build: the r-disc edges of
        every new node to the graph and to the other new nodes (each feasible direction of a
        pair, blocked ones at cost ``inf``; the later node's edge original, ``N0+``, the
        earlier one's running, ``Nr+``), the fallback edges to ``nearest`` for nodes with an
        empty near set, and after a drain the same shortest-path tree. The order is by cost to
        goal through the graph's current ``lmc`` (a small Dijkstra over the new nodes from a
        virtual source joined to them by their best edge into the graph), so every node's
        parent comes before it; nodes without a finite path are not added (one by one they
        would find no parent). The repair: a Dijkstra rebuild (:meth:`_rebuild_tree`) when
        the graph has at most ``growth_rebuild`` live edges per new node, else RRTX's own
        propagation (``rewire_neighbors`` of each new node in order, then
        ``reduce_inconsistency``)."""
        c = self._batch_candidates(X, nearest, r)
        return np.zeros(0, dtype=np.int64) if c is None else self._insert_candidates(c)

    def _batch_candidates(
        self, X: np.ndarray, nearest: np.ndarray, r: float | None = None
    ) -> _Candidates | None:
        """The part of :meth:`_insert_batch` that needs no tree (no ``lmc``): the near sets,
        the candidate edges, their collision tests and their engine call (started, not waited
        for); ``None`` for no states."""
        G = self._graph
        sp = self.space
        X = np.asarray(X, dtype=float).reshape(-1, self._dim)
        nearest = np.asarray(nearest, dtype=np.int64).reshape(-1)
        k = X.shape[0]
        if nearest.shape != (k,):
            raise ValueError(f"_insert_batch: nearest must have shape ({k},); got {nearest.shape}")
        if k == 0:
            return None
        if r is None:
            r = self.batch_radius(k)
        E = sp.embed(X)
        # near sets: batch -> graph (one query) and batch -> batch (one tree of the batch)
        rows, old = G.node_index.pairs_within(E, r)
        bb = cKDTree(E).query_pairs(r, output_type="ndarray")
        bi, bj = (bb[:, 0], bb[:, 1]) if bb.size else (np.zeros(0, np.int64),) * 2
        lonely = np.ones(k, dtype=bool)
        lonely[rows] = False
        lonely[bi] = False
        lonely[bj] = False
        fb = np.flatnonzero(lonely & (nearest >= 0))  # Otte's fallback: the nearest node
        rows = np.concatenate([rows, fb])
        old = np.concatenate([old, nearest[fb]])
        # candidate pairs as (new node i, other state); graph pairs first, then batch pairs
        P = np.concatenate([rows, bi])
        U = np.concatenate([take_rows(G.states, old), take_rows(X, bj)])
        Xi = take_rows(X, P)
        fwd = sp.valid_move(Xi, U)  # i -> other
        bwd = sp.valid_move(U, Xi)  # other -> i
        d = sp.distance(U, Xi)
        # one segment per pair in the canonical order, tested and costed in one batch
        a, b = G.orient(U, Xi)
        # the engine call first (times for a timed cost): the collision tests run meanwhile
        times = G.orient_times(U, Xi)
        pdi_done = gated_pdi_start(self.cost, a, b, times)
        rr = self.robot_radius
        sblock = _static_hits(a, b, self._obstacles, rr)
        if self.predict_humans is None:
            hblock = humans_hit_boxed(a, b, self._humans, rr)
        else:
            earlier = U[:, 2] <= Xi[:, 2]
            src = np.where(earlier[:, None], U, Xi)
            dst = np.where(earlier[:, None], Xi, U)
            hblock = self._predicted_hits(src, dst)
        return _Candidates(
            X, E, rows, old, bi, bj, P, fwd, bwd, d, a, b, times, pdi_done, sblock, hblock
        )

    def _insert_candidates(self, c: _Candidates) -> np.ndarray:
        """The rest of :meth:`_insert_batch`, on the tree as it is now: the batch's costs,
        its order, its nodes and edges, their parents and one repair of the tree."""
        G = self._graph
        X, E, rows, old, bi, bj, P = c.X, c.E, c.rows, c.old, c.bi, c.bj, c.P
        fwd, bwd, d, a, b, times = c.fwd, c.bwd, c.d, c.a, c.b, c.times
        sblock, hblock = c.sblock, c.hblock
        k = X.shape[0]
        pdi = c.pdi_done()
        cost = np.where((sblock > 0) | hblock, INF, d * (1.0 + pdi))
        ng = rows.size
        # the order: Dijkstra over the new nodes from a virtual source (index k) whose arc
        # into i weighs i's best edge into the graph, cost(i -> u) + lmc(u)
        via = np.where(fwd[:ng], cost[:ng] + G.lmc[old], INF)
        best = np.full(k, INF)
        np.minimum.at(best, rows, via)
        cb = cost[ng:]
        arcs_t = [np.full(k, k), bi[bwd[ng:]], bj[fwd[ng:]]]  # arc head-side -> tail-side
        arcs_h = [np.arange(k), bj[bwd[ng:]], bi[fwd[ng:]]]
        arcs_w = [best, cb[bwd[ng:]], cb[fwd[ng:]]]
        at, ah, aw = (np.concatenate(z) for z in (arcs_t, arcs_h, arcs_w))
        fin = np.isfinite(aw)
        csr = csr_matrix((aw[fin], (at[fin], ah[fin])), shape=(k + 1, k + 1))
        dist, pred = dijkstra(csr, directed=True, indices=k, return_predecessors=True)
        dist = dist[:k]
        ok = np.isfinite(dist)
        if not np.any(ok):
            return np.zeros(0, dtype=np.int64)
        order = np.flatnonzero(ok)[np.argsort(dist[ok], kind="stable")]
        rank = np.full(k, -1, dtype=np.int64)
        rank[order] = np.arange(order.size)
        ids = G.add_nodes(take_rows(X, order), take_rows(E, order))
        vid = np.full(k, -1, dtype=np.int64)
        vid[order] = ids
        # the edges of the added nodes: graph pairs, then batch pairs between added nodes
        keep_g = ok[rows]
        keep_b = ok[bi] & ok[bj]
        sel = np.concatenate([np.flatnonzero(keep_g), ng + np.flatnonzero(keep_b)])
        pi = vid[P[sel]]  # the new node's id
        po = np.concatenate([old[keep_g], vid[bj[keep_b]]])  # the other node's id
        # is the new node the later one of the pair? (graph nodes are all earlier)
        later = np.concatenate(
            [np.ones(int(keep_g.sum()), bool), rank[bi[keep_b]] > rank[bj[keep_b]]]
        )
        f, w = fwd[sel], bwd[sel]
        tails = np.concatenate([pi[f], po[w]])
        heads = np.concatenate([po[f], pi[w]])
        orig = np.concatenate([later[f], ~later[w]])
        es_sel = np.concatenate([sel[f], sel[w]])
        es = G.add_edges(
            tails,
            heads,
            d[es_sel],
            orig,
            static_hits=sblock[es_sel],
            human_hit=hblock[es_sel],
            pdi=pdi[es_sel],
            # canonical: both directions share one
            segments=(take_rows(a, es_sel), take_rows(b, es_sel)),
            times=None if times is None else (times[0][es_sel], times[1][es_sel]),
        )
        # parents: the Dijkstra predecessor, or the best graph node for the source's arcs
        lmc_new = dist[order]
        pred_new = pred[order]
        par = np.where(pred_new >= 0, pred_new, -1)
        from_graph = par == k
        par_id = np.where(from_graph, -1, vid[np.minimum(par, k - 1)])
        if np.any(from_graph):
            # the graph node attaining best[i] (first in id order among ties): of the pairs
            # whose offer is the minimum, the least node per new node (no sort of all pairs)
            att = np.flatnonzero((via == best[rows]) & np.isfinite(via))
            pick = np.full(k, np.iinfo(np.int64).max, dtype=np.int64)
            np.minimum.at(pick, rows[att], old[att])
            par_id[from_graph] = pick[order[from_graph]]
        # the parent edge of each new node: its edge new -> parent among those just added
        key_e = tails * (G.n + 1) + heads
        srt = np.argsort(key_e)
        want = ids * (G.n + 1) + par_id
        pos = srt[np.searchsorted(key_e[srt], want)]
        assert np.array_equal(key_e[pos], want), "a new node's parent edge was not added"
        pe = es[pos]
        G.lmc[ids] = lmc_new
        G.adopt(ids, par_id, pe)
        # one repair of the tree
        if G.n_live_edges() <= self.growth_rebuild * ids.size:
            self._rebuild_tree(growth=True)
        else:
            self._rewire_batch(ids, es)
            self.reduce_inconsistency()
        return ids

    def _rewire_batch(self, ids: np.ndarray, es: np.ndarray) -> None:
        """Alg 4 for all the new nodes ``ids`` of a batch at once (``es``: the batch's edges):
        their running out-edges longer than the ball radius are culled (Alg 3, the parent
        edges spared), and every graph node ``u`` with an in-edge ``u -> v`` into a new node
        (``v`` not its child's parent, i.e. ``u != p(v)``) takes the best offer
        ``cost(u, v) + lmc(v)`` below its ``lmc`` (ties: the earliest new node), and is
        queued when inconsistent; then ``g = lmc`` for the new nodes. This is what
        ``rewire_neighbors`` of each new node in turn does: a new node's ``lmc`` is already
        the minimum over the graph's ``lmc`` and the other new nodes (``_insert_batch``'s
        Dijkstra), so no offer improves a new node, and what a graph node gains through
        another graph node is the queue's work (``reduce_inconsistency``)."""
        G = self._graph
        new = np.zeros(G.n, dtype=bool)
        new[ids] = True
        r = self.radius()
        t, h = G.tail[es], G.head[es]
        drop = es[new[t] & ~G.original[es] & (G.length[es] > r) & (G.parent_edge[t] != es)]
        if drop.size:
            cull_all(G, drop, r)
        inn = G.alive[es] & new[h] & ~new[t] & (G.parent[h] != t)
        e_in, u, v = es[inn], t[inn], h[inn]
        cand = G.cost[e_in] + G.lmc[v]
        better = G.lmc[u] > cand
        if np.any(better):
            rank = np.zeros(G.n, dtype=np.int64)
            rank[ids] = np.arange(ids.size)
            e_in, u, v, cand = e_in[better], u[better], v[better], cand[better]
            o = np.lexsort((rank[v], cand, u))
            e_in, u, v, cand = e_in[o], u[o], v[o], cand[o]
            first = np.r_[True, u[1:] != u[:-1]]
            e_in, u, v, cand = e_in[first], u[first], v[first], cand[first]
            G.lmc[u] = cand
            eps = self.epsilon
            g, inq, make_parent = G.g, G.in_queue, G.make_parent
            for uu, vv, ee, cc in zip(u.tolist(), v.tolist(), e_in.tolist(), cand.tolist()):
                make_parent(uu, vv, ee)
                if g[uu] > cc + eps or inq[uu]:
                    self.verify_queue(uu)
        G.g[ids] = G.lmc[ids]

    def reduce(self, drain: bool = False) -> None:
        """Run ``reduce_inconsistency``: lazily by default (until the robot's node is
        consistent and nothing cheaper is queued, as in the paper's main loop, which is what a
        replanning tick needs), or to an empty queue with ``drain=True``."""
        self.reduce_inconsistency(drain=drain)
        self._update_robot_target()

    def path(self) -> np.ndarray:
        """States ``(k, D)`` from the robot along the tree to the root; empty when the robot
        has no path to the goal."""
        G = self._graph
        b = self.v_bot
        if b < 0 or not G.lmc[b] < INF:
            return np.zeros((0, self._dim))
        out = [self.robot_state.copy()]
        v = b
        for _ in range(G.n + 1):
            if v == self._root and self._st:
                return np.array(out)  # the end of time: the plan ends arriving at the goal
            if not np.array_equal(G.states[v], out[-1]):
                out.append(G.states[v].copy())
            if v == self._root:
                return np.array(out)
            v = int(G.parent[v])
            if v < 0:
                return np.zeros((0, self._dim))
        raise RuntimeError("path: parent pointers form a cycle")

    def path_cost(self) -> float:
        """``lmc`` of the robot's node (inf without a path)."""
        return float(self._graph.lmc[self.v_bot]) if self.v_bot >= 0 else INF

    def snapshot(self) -> dict:
        """The graph as arrays (copies; OMPL's ``PlannerData``): ``states (n, D)``, ``g``,
        ``lmc``, ``parent`` (-1 for none), ``edges (m, 2)`` (child-side, parent-side) of every
        live edge with ``edge_cost`` (inf where blocked), ``edge_length``, ``edge_pdi``,
        ``root``, ``robot`` (``v_bot``), ``robot_state``, ``in_queue``, ``goal_nodes`` (the
        root and its copies) and ``node_alive`` (ids of retired nodes are free: NaN states,
        ``lmc = inf``, no parent; in space-time the root's time is ``inf``)."""
        G = self._graph
        n = G.n
        live = G.live_edges()
        return {
            "node_alive": G.node_alive[:n].copy(),
            "states": G.states[:n].copy(),
            "g": G.g[:n].copy(),
            "lmc": G.lmc[:n].copy(),
            "parent": G.parent[:n].copy(),
            "edges": np.stack([G.tail[live], G.head[live]], axis=1),
            "edge_cost": G.cost[live].copy(),
            "edge_length": G.length[live].copy(),
            "edge_pdi": G.pdi[live].copy(),
            "root": self._root,
            "robot": self.v_bot,
            "robot_state": self.robot_state.copy(),
            "in_queue": G.in_queue[:n].copy(),
            "goal_nodes": np.array(self._goal_nodes),
        }
