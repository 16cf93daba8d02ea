"""The static Hotel sidewalk of BIWI (SPEC §10): bounds and obstacles.

A hand-written copy of the obstacle coordinates of ``seq_hotel/map.xml`` (world frame, metres):
the bench quadrilateral (its four lines) and three poles of radius 0.2 m. ``hotel_from_map``
reads the same obstacles from a ``map.xml`` (e.g. under ``HRDANGER_DATA``) for checking.
"""

from __future__ import annotations

import os
import pathlib
import xml.etree.ElementTree as ET

from planner.obstacles import Disc, Polygon

__all__ = ["HOTEL_BOUNDS", "HOTEL_BENCH", "HOTEL_POLES", "hotel_obstacles", "hotel_from_map"]

HOTEL_BOUNDS = ((-3.3, 4.4), (-10.3, 4.3))
HOTEL_BENCH = ((-0.618, -10.065), (-0.719, -7.755), (-1.306, -7.737), (-1.301, -10.015))
HOTEL_POLES = (((-0.957, -5.126), 0.2), ((-0.819, -1.760), 0.2), ((-0.857, 1.917), 0.2))


def hotel_obstacles() -> list:
    """The bench polygon and the three pole discs (not yet inflated by the robot radius)."""
    return [Polygon(HOTEL_BENCH)] + [Disc(c, r) for c, r in HOTEL_POLES]


def hotel_from_map(path: str | os.PathLike | None = None) -> list:
    """Obstacles read from ``map.xml``: each ``<Lines>`` loop as a polygon, each circle a disc.

    ``path`` defaults to ``$HRDANGER_DATA/seq_hotel/map.xml``."""
    if path is None:
        root = os.environ.get("HRDANGER_DATA")
        if not root:
            raise ValueError("hotel_from_map: no path given and HRDANGER_DATA is not set")
        path = pathlib.Path(root) / "seq_hotel" / "map.xml"
    tree = ET.parse(path)
    out = []
    for lines in tree.iter():
        if lines.tag.endswith("Lines"):
            pts = [
                (float(ln.get("x1")), float(ln.get("y1")))
                for ln in lines
                if ln.tag.endswith("Line")
            ]
            if len(pts) >= 3:
                out.append(Polygon(pts))
        elif lines.tag.endswith("Circle"):
            out.append(
                Disc((float(lines.get("x")), float(lines.get("y"))), float(lines.get("radius")))
            )
    return out
