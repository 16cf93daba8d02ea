"""Pedestrians in the RRTX graph: blocking by their rectangles and re-costing by their danger.

A replanning tick gives the planner the sensed pedestrians. Their 0.5 m x 0.3 m rectangles
block every edge they touch (for all future times, until the next observation, method §8), and
the danger cost moves with them. Only a few edges can change: those near the old or new
rectangles and those near the new future regions or with a nonzero PDI before. They are found
by contiguous bounding-box scans and re-costed in one batch (one engine call, started before
the pedestrian test so that the two overlap); :meth:`RRTX.set_humans` then propagates the cost
changes.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from planner.arrays import take_rows
from planner.costs import CostModel, advance, with_times
from planner.obstacles import HumanRect, human_pair_hits, rect_arrays
from planner.rrtx.predicted import moving_pair_hits, swept_circle
from planner.rrtx.storage import Graph, index_union

__all__ = ["human_hit_edges", "predicted_hit_edges", "apply_humans"]


def human_hit_edges(graph: Graph, humans: list[HumanRect], robot_radius: float) -> np.ndarray:
    """Sorted live edges that touch a pedestrian rectangle inflated by ``robot_radius``: the
    (edge, pedestrian) pairs whose bounding boxes overlap, tested by
    :func:`planner.obstacles.human_pair_hits` in one batch (the flags
    ``segments_in_collision`` gives, bit for bit)."""
    if not humans or graph.m == 0:
        return np.zeros(0, dtype=np.int64)
    cen, rad, _, _ = rect_arrays(humans)
    inb = graph.edges_in_boxes(list(zip(cen, (rad + robot_radius).tolist())))
    rows = [np.flatnonzero(row) for row in inb]  # per row: cheaper than 2-D nonzero
    es = np.concatenate(rows)
    which = np.repeat(np.arange(len(rows)), [r.size for r in rows])
    a, b = graph.segments(es)
    # the sorted distinct ids by a mask over the edges (np.unique sorts: several times slower)
    return index_union([es[human_pair_hits(a, b, which, humans, robot_radius)]], graph.m)


def predicted_hit_edges(
    graph: Graph,
    humans: list[HumanRect],
    robot_radius: float,
    velocity: np.ndarray,
    horizon: float,
    t_obs: float,
) -> np.ndarray:
    """Sorted live space-time edges that meet a pedestrian walking on at ``velocity (H, 2)``
    for ``horizon`` seconds from their observation at state time ``t_obs`` (the planner's
    clock of method §8: ``tau = t - t_obs`` seconds after it), by
    :func:`planner.rrtx.predicted.moving_pair_hits`.
    An edge's robot moves from its tail at the tail's time to its head at the head's."""
    if not humans or graph.m == 0:
        return np.zeros(0, dtype=np.int64)
    circles = [swept_circle(h, v, horizon) for h, v in zip(humans, velocity)]
    inb = graph.edges_in_boxes([(c, r + robot_radius) for c, r in circles])
    rows = [np.flatnonzero(row) for row in inb]
    es = np.concatenate(rows)
    which = np.repeat(np.arange(len(rows)), [r.size for r in rows])
    A = take_rows(graph.states, graph.tail[es])
    B = take_rows(graph.states, graph.head[es])
    hit = moving_pair_hits(
        A[:, :2],
        B[:, :2],
        A[:, 2] - t_obs,
        B[:, 2] - t_obs,
        which,
        humans,
        velocity,
        horizon,
        robot_radius,
    )
    return index_union([es[hit]], graph.m)


def apply_humans(
    graph: Graph,
    cost: CostModel,
    humans: list[HumanRect],
    robot_radius: float,
    hit_edges: Callable[[], np.ndarray] | None = None,
    meanwhile: Callable[[], None] | None = None,
) -> tuple[np.ndarray, int]:
    """Store the blocking flags and PDIs the pedestrians ``humans`` give the graph's edges
    (``cost`` has their poses already). Returns the edges whose cost may have changed (sorted;
    their stored costs are still the old ones) and the number of edges whose PDI was computed.

    The waiting edges at the goal are always among the returned edges (a pedestrian standing
    on the goal blocks them). ``hit_edges`` replaces the static blocking test
    (:func:`human_hit_edges`) by another (the constant-velocity one of ``rrtx-cv``);
    ``meanwhile`` runs while the engine's second pass does, before anything is stored."""
    m = graph.m
    # Danger: only edges near a future region (now; the engine gates exactly) or with a
    # nonzero PDI (before). One engine call; it gates by the exact regions, the circles
    # only pre-select. Started first: the pedestrian test below runs while its kernels do.
    pd_old = graph.pdi_edges[graph.alive[graph.pdi_edges]]
    pd_new = np.flatnonzero(graph.edges_in_boxes(cost.gates()).any(axis=0))
    pd_new = pd_new[~graph.waiting[pd_new]]
    if pd_new.size:
        # the ends' times only for a cost that reads them (gathering them costs 0.8 ms a tick)
        times = graph.segment_times(pd_new) if getattr(cost, "uses_time", False) else None
        pending = cost.pdi_start(*with_times(cost, *graph.segments(pd_new), times))
    # Blocking: only edges near a pedestrian (now) or blocked by one (before) can change.
    hb_old = graph.human_edges[graph.alive[graph.human_edges]]
    hb_new = human_hit_edges(graph, humans, robot_radius) if hit_edges is None else hit_edges()
    if pd_new.size:
        # the engine's gate pass ran during the pedestrian test; its second pass runs now
        advance(pending)
    if meanwhile is not None:
        meanwhile()
    wait = np.flatnonzero(graph.waiting[:m])
    es = index_union([hb_old, hb_new, pd_old, pd_new, wait], m)
    if es.size:
        graph.human_hit[hb_old] = False
        graph.human_hit[hb_new] = True
        graph.pdi[pd_old] = 0.0
        if pd_new.size:
            graph.pdi[pd_new] = pending()
        graph.human_edges = hb_new
        graph.pdi_edges = pd_new[graph.pdi[pd_new] != 0.0]
    return es, int(pd_new.size)
