"""RRTX (Otte & Frazzoli 2016) in the plane and in space-time: ``from planner.rrtx import RRTX``.

``algorithm`` holds the planner (Algorithms 1-14 under the paper's names), ``storage`` its graph
(growable node and edge arrays, neighbour sets), ``humans`` the pedestrians' blocking and danger
re-costing, ``rebuild`` the Dijkstra rebuild and the bulk cull, and ``invariants`` the checks of
the planner's state that the tests run (``check_invariants``).
"""

from planner.rrtx.algorithm import RRTX

__all__ = ["RRTX"]
