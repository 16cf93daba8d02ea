"""RRTX replanning with danger-aware edge costs (SPEC §7, §8).

``from planner import RRTX, Euclidean2D, SpaceTime, Disc, Polygon, HumanRect, DangerCost``.
"""

from planner.costs import DangerCost, LengthCost, RadialDangerCost
from planner.obstacles import Disc, HumanRect, Polygon
from planner.rrtx import RRTX, check_invariants
from planner.spaces import Euclidean2D, SpaceTime

__all__ = [
    "RRTX",
    "Euclidean2D",
    "SpaceTime",
    "Disc",
    "Polygon",
    "HumanRect",
    "DangerCost",
    "LengthCost",
    "RadialDangerCost",
    "check_invariants",
]
