"""The physical settings of the robot, the pedestrians and the replanning loop, each defined once.

Every module of the planner, the simulation and the command line imports these names instead of
restating the numbers. The danger engine's own defaults (vicinity radius, discretisation step,
sample cap, future-region horizon) are the engine's named constants (``hrdanger``), not here.
"""

from __future__ import annotations

__all__ = [
    "ROBOT_RADIUS",
    "GOAL_TOLERANCE",
    "HUMAN_WIDTH",
    "HUMAN_DEPTH",
    "TICK",
    "V_MAX",
    "SENSOR_RADIUS",
    "HORIZON",
    "T_MAX",
    "RETIRE_MARGIN",
]

#: Radius of the robot disc (m), method §8: obstacles are inflated by it.
ROBOT_RADIUS = 0.2
#: Distance to the goal under which a run has arrived (m), method §10.
GOAL_TOLERANCE = 0.2
#: Pedestrian rectangle (m): across the walking direction (shoulder width), method §8.
HUMAN_WIDTH = 0.5
#: Pedestrian rectangle (m): along the walking direction, method §8.
HUMAN_DEPTH = 0.3
#: Replanning period, simulation tick and pedestrian grid (s), method §10.
TICK = 0.1
#: The robot's speed limit (m/s), method §10.
V_MAX = 2.0
#: The robot senses pedestrians whose centre is within this distance (m), method §10.
SENSOR_RADIUS = 4.0
#: The space-time window the graph covers ahead of the robot (s), method §8 **choice**.
HORIZON = 30.0
#: The former name of :data:`HORIZON` (when space-time's clock counted down from it).
T_MAX = HORIZON
#: Nodes further than this in the robot's past are retired (s), method §8 **choice**.
RETIRE_MARGIN = 0.5
