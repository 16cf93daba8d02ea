"""RRTX replanning with danger-aware edge costs (method §7, §8).

``from planner import Navigator, RRTX, Euclidean2D, SpaceTime, Disc, Polygon, HumanRect,
DangerCost``: :class:`Navigator` is the robot's per-tick interface (perception in, velocity
command out), RRTX the planner behind it.
The simulation (``planner.sim``) and the command line (``planner.app``) build on these.
"""

from planner.costs import CostModel, DangerCost, LengthCost, RadialDangerCost
from planner.navigator import Navigator, NavigatorProtocol
from planner.obstacles import Disc, HumanRect, Polygon
from planner.rrtx import RRTX
from planner.spaces import Euclidean2D, SpaceTime

__all__ = [
    "RRTX",
    "Navigator",
    "NavigatorProtocol",
    "Euclidean2D",
    "SpaceTime",
    "Disc",
    "Polygon",
    "HumanRect",
    "DangerCost",
    "LengthCost",
    "RadialDangerCost",
    "CostModel",
]
