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
    "T_MAX",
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
#: The robot's initial time to go in space-time (s), method §8 **choice** (longer than any run).
T_MAX = 30.0
