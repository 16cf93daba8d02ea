"""Scenes for the simulation of method §10: static obstacles, map bounds and replayed pedestrians.

Two scenes:

- ``sidewalk`` (the default, no dataset needed): a synthetic sidewalk of this project's own making
  with the size and furniture of the BIWI Hotel scene (a bench and three 0.2 m poles on one line
  along the sidewalk), and pedestrian streams generated here, deterministic by seed.
- ``biwi-hotel``: the BIWI Hotel sequence (method §9), obstacles from its ``map.xml`` and
  pedestrians resampled at 0.1 s by the dataset loader of :mod:`hrdanger.datasets`.

Time in a scene is the *scene clock*: seconds since the sequence's first annotated frame (BIWI,
frames at 25 fps) or since the synthetic streams began. Pedestrian states are held on a 0.1 s grid
of that clock (the planner's period).

The static Hotel map of the planner benchmark (``HOTEL_BOUNDS``, ``hotel_obstacles``) is here too:
a hand-written copy of the obstacle coordinates of ``seq_hotel/map.xml`` (world frame, metres),
the bench quadrilateral (its four lines) and three poles of radius 0.2 m, with
``hotel_from_map`` reading the same obstacles from a ``map.xml`` for checking.
"""

from __future__ import annotations

import dataclasses
import math
import os
import xml.etree.ElementTree as ET
from collections.abc import Callable
from pathlib import Path

import numpy as np

from hrdanger.datasets import data_folders, load_biwi, load_recording, resample_track, scene_dir
from planner.constants import ROBOT_RADIUS, TICK
from planner.obstacles import Disc, Polygon
from planner.sim import scenarios

#: BIWI videos run at 25 fps; frame numbers count video frames.
BIWI_FPS = 25.0
#: The scenes of the command line's ``--scene``: the embedded sidewalk and the recorded ones.
RECORDED_SCENES = ("biwi-hotel", "biwi-eth", "ucy-zara01", "ucy-zara02", "ucy-students03")
SCENE_NAMES = ("sidewalk",) + RECORDED_SCENES


@dataclasses.dataclass(frozen=True)
class Crowd:
    """Pedestrian tracks on the 0.1 s grid of the scene clock.

    Track ``i`` covers the ticks ``k0[i] .. k0[i] + length[i] - 1`` (time ``k * dt``); its samples
    are rows ``offset[i] .. offset[i] + length[i] - 1`` of the packed arrays.

    Attributes:
      ids: ``(P,)`` pedestrian ids.
      k0, length, offset: ``(P,)`` ints.
      xy: ``(S, 2)`` positions (m), world frame.
      heading: ``(S,)`` walking direction (rad), from the velocity (method §9).
      velocity: ``(S, 2)`` (m/s).
    """

    ids: np.ndarray
    k0: np.ndarray
    length: np.ndarray
    offset: np.ndarray
    xy: np.ndarray
    heading: np.ndarray
    velocity: np.ndarray
    dt: float = TICK

    @staticmethod
    def from_tracks(
        tracks: list[tuple[int, float, np.ndarray, np.ndarray, np.ndarray]], dt: float = TICK
    ) -> Crowd:
        """Packs ``(ped_id, t_first, xy (T,2), heading (T,), velocity (T,2))`` tracks.

        ``t_first`` is the scene-clock time of the first sample; samples are ``dt`` apart.
        """
        ids, k0, length, xy, heading, vel = [], [], [], [], [], []
        for ped_id, t_first, p, h, v in tracks:
            if len(p) == 0:
                continue
            ids.append(ped_id)
            k0.append(int(round(t_first / dt)))
            length.append(len(p))
            xy.append(np.asarray(p, dtype=float))
            heading.append(np.asarray(h, dtype=float))
            vel.append(np.asarray(v, dtype=float))
        length_a = np.asarray(length, dtype=int)
        offset = np.concatenate([[0], np.cumsum(length_a)[:-1]]).astype(int)
        return Crowd(
            ids=np.asarray(ids, dtype=int),
            k0=np.asarray(k0, dtype=int),
            length=length_a,
            offset=offset,
            xy=np.concatenate(xy) if xy else np.zeros((0, 2)),
            heading=np.concatenate(heading) if heading else np.zeros(0),
            velocity=np.concatenate(vel) if vel else np.zeros((0, 2)),
            dt=dt,
        )

    @property
    def t_first(self) -> float:
        return float(self.k0.min() * self.dt) if self.ids.size else 0.0

    @property
    def t_last(self) -> float:
        return float((self.k0 + self.length - 1).max() * self.dt) if self.ids.size else 0.0

    def tick(self, t: float) -> int:
        """Index of the grid tick nearest to scene time ``t``."""
        return int(round(t / self.dt))

    def state(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Pedestrians present at scene time ``t``.

        Returns:
          ``(index (H,), poses (H, 3), velocity (H, 2))``: ``index`` into :attr:`ids`, poses
          ``(x, y, theta)`` and velocities of the pedestrians whose track covers the tick.
        """
        k = self.tick(t)
        index = np.nonzero((self.k0 <= k) & (k < self.k0 + self.length))[0]
        rows = self.offset[index] + (k - self.k0[index])
        poses = np.concatenate([self.xy[rows], self.heading[rows, None]], axis=1)
        return index, poses, self.velocity[rows]


@dataclasses.dataclass(frozen=True)
class Scene:
    """A map with static obstacles and a crowd.

    Attributes:
      name: ``sidewalk`` or ``biwi-hotel``.
      bounds: ``(x_min, x_max, y_min, y_max)`` of the free space (m).
      polygons: static polygons, each ``(M, 2)`` counter-clockwise.
      circles: ``(C, 3)`` rows ``(x, y, radius)``.
      crowd: the pedestrians.
      start, goal: default robot start and goal ``(2,)``.
      t0: default start time of a run on the scene clock (s).
      time_limit: default run time limit (s).
      world_to_image: maps world points ``(..., 2)`` to pixels, when the scene has a camera.
      reference_image: ``(rows, cols, 3)`` camera frame, when the scene has one.
    """

    name: str
    bounds: tuple[float, float, float, float]
    polygons: tuple[np.ndarray, ...]
    circles: np.ndarray
    crowd: Crowd
    start: np.ndarray
    goal: np.ndarray
    t0: float
    time_limit: float
    world_to_image: Callable[[np.ndarray], np.ndarray] | None = None
    reference_image: np.ndarray | None = None

    def static_clearance(self, points: np.ndarray) -> np.ndarray:
        """Signed distance (m) from points ``(..., 2)`` to the nearest static obstacle.

        Negative inside an obstacle; ``inf`` when the scene has none. The map boundary is not an
        obstacle here (see :meth:`inside_bounds`).
        """
        points = np.asarray(points, dtype=float)
        best = np.full(points.shape[:-1], np.inf)
        for poly in self.polygons:
            best = np.minimum(best, polygon_signed_distance(points, poly))
        for x, y, r in np.asarray(self.circles).reshape(-1, 3):
            best = np.minimum(best, np.hypot(points[..., 0] - x, points[..., 1] - y) - r)
        return best

    def obstacles(self) -> list:
        """The static obstacles as planner objects (``planner.obstacles.Polygon`` / ``Disc``)."""
        out: list = [Polygon(p) for p in self.polygons]
        out += [Disc((x, y), r) for x, y, r in np.asarray(self.circles).reshape(-1, 3)]
        return out

    def inside_bounds(self, points: np.ndarray, margin: float = 0.0) -> np.ndarray:
        points = np.asarray(points, dtype=float)
        x0, x1, y0, y1 = self.bounds
        return (
            (points[..., 0] >= x0 + margin)
            & (points[..., 0] <= x1 - margin)
            & (points[..., 1] >= y0 + margin)
            & (points[..., 1] <= y1 - margin)
        )

    def check_free(
        self, point: np.ndarray, name: str, robot_radius: float = ROBOT_RADIUS
    ) -> np.ndarray:
        """Returns ``point`` as a float array, or raises ``ValueError`` naming ``name``.

        A robot disc of ``robot_radius`` centred there must lie inside the map and clear of the
        static obstacles (method §11).
        """
        p = np.asarray(point, dtype=float).reshape(-1)
        if p.shape != (2,) or not np.all(np.isfinite(p)):
            raise ValueError(f"{name} must be two finite numbers x,y; got {point!r}")
        if not self.inside_bounds(p, margin=robot_radius):
            x0, x1, y0, y1 = self.bounds
            raise ValueError(
                f"{name} ({p[0]:g}, {p[1]:g}) is outside the map of {self.name} "
                f"(x in [{x0:g}, {x1:g}], y in [{y0:g}, {y1:g}], {robot_radius:g} m margin)"
            )
        gap = float(self.static_clearance(p))
        if gap < robot_radius:
            raise ValueError(
                f"{name} ({p[0]:g}, {p[1]:g}) is inside a static obstacle of {self.name} "
                f"(clearance {gap:.2f} m < robot radius {robot_radius:g} m)"
            )
        return p


def polygon_signed_distance(points: np.ndarray, polygon: np.ndarray) -> np.ndarray:
    """Signed distance from points ``(..., 2)`` to a simple polygon ``(M, 2)``; negative inside."""
    points = np.asarray(points, dtype=float)
    a = np.asarray(polygon, dtype=float)
    b = np.roll(a, -1, axis=0)
    p = points[..., None, :]  # (..., 1, 2)
    ab = b - a
    denom = np.maximum(np.sum(ab * ab, axis=-1), 1e-300)
    s = np.clip(np.sum((p - a) * ab, axis=-1) / denom, 0.0, 1.0)
    dist = np.min(np.linalg.norm(p - (a + s[..., None] * ab), axis=-1), axis=-1)
    # Even-odd rule: count edges crossing the horizontal ray to the right of the point.
    py, px = p[..., 1], p[..., 0]
    crosses = (a[:, 1] > py) != (b[:, 1] > py)
    with np.errstate(divide="ignore", invalid="ignore"):
        x_cross = a[:, 0] + (py - a[:, 1]) * ab[:, 0] / (b[:, 1] - a[:, 1])
    inside = np.sum(crosses & (px < x_cross), axis=-1) % 2 == 1
    return np.where(inside, -dist, dist)


# --- The synthetic sidewalk ------------------------------------------------------------------

#: Sidewalk of the embedded scene: 7 m across (x) by 14 m along (y), like BIWI Hotel.
SIDEWALK_BOUNDS = (-3.0, 4.0, -10.0, 4.0)
#: A bench (rectangle) and three poles of radius 0.2 m on the line x = -0.9, like Hotel's.
SIDEWALK_BENCH = np.array([[-1.3, -9.9], [-0.65, -9.9], [-0.65, -7.7], [-1.3, -7.7]])
SIDEWALK_POLES = np.array([[-0.9, -5.1, 0.2], [-0.85, -1.8, 0.2], [-0.85, 1.9, 0.2]])
#: Walking lanes (x ranges) clear of the furniture, and their share of the along-walkers.
SIDEWALK_LANES = ((-0.3, 3.7, 0.8), (-2.7, -1.7, 0.2))
#: Crossing gaps (y ranges) between the furniture for the few people who cross the sidewalk.
SIDEWALK_GAPS = ((-7.2, -5.8), (-4.4, -2.5), (-1.1, 1.2), (2.6, 3.7))


def _walker(
    rng: np.random.Generator, t_spawn: float, along: bool, direction: int, dt: float
) -> tuple[float, np.ndarray, np.ndarray, np.ndarray]:
    """One pedestrian of the synthetic streams: straight walk with a smooth lateral sway.

    Returns ``(t_first, xy, heading, velocity)`` on the ``dt`` grid, from the moment it enters the
    map to the moment it leaves.
    """
    x0, x1, y0, y1 = SIDEWALK_BOUNDS
    speed = float(np.clip(rng.normal(1.3, 0.2), 0.8, 1.8))
    amp = rng.uniform(0.0, 0.25)
    period = rng.uniform(5.0, 10.0)
    phase = rng.uniform(0.0, 2 * np.pi)
    drift = rng.uniform(-0.08, 0.08)  # slow lane change (m/s)
    if along:
        lanes = SIDEWALK_LANES
        lane = lanes[rng.choice(len(lanes), p=[w for *_, w in lanes])]
        c0 = rng.uniform(lane[0], lane[1])
        lo, hi = (y0, y1)
    else:
        gap = SIDEWALK_GAPS[rng.integers(len(SIDEWALK_GAPS))]
        c0 = rng.uniform(gap[0], gap[1])
        drift = 0.0  # crossing people aim through their gap
        lo, hi = (x0, x1)
    length = hi - lo + 1.0
    n = int(math.ceil(length / (speed * dt))) + 1
    k_first = int(math.ceil(t_spawn / dt))
    tau = np.arange(n) * dt
    s = lo - 0.5 + speed * tau if direction > 0 else hi + 0.5 - speed * tau
    w = 2 * np.pi / period
    c = c0 + drift * tau + amp * np.sin(w * tau + phase)
    ds = np.full(n, speed * direction)
    dc = drift + amp * w * np.cos(w * tau + phase)
    if along:
        # Keep the sway and drift inside the lane, clear of the furniture; the velocity follows.
        clipped = np.clip(c, lane[0], lane[1])
        dc = np.where(clipped == c, dc, 0.0)
        c = clipped
    if along:
        xy, vel = np.stack([c, s], 1), np.stack([dc, ds], 1)
    else:
        xy, vel = np.stack([s, c], 1), np.stack([ds, dc], 1)
    heading = np.arctan2(vel[:, 1], vel[:, 0])
    return k_first * dt, xy, heading, vel


def synthetic_crowd(
    seed: int = 0,
    duration: float = 120.0,
    rate_along: float = 0.25,
    rate_across: float = 0.03,
    dt: float = TICK,
) -> Crowd:
    """Pedestrian streams of the embedded sidewalk, deterministic by ``seed``.

    Poisson arrivals: ``rate_along`` people per second in each direction along the sidewalk
    (BIWI Hotel has about 0.54 people/s in all, about 5 in view at a time) and ``rate_across``
    per second crossing it through the gaps between the furniture. Each walks straight at a
    normal speed (1.3 +- 0.2 m/s, clipped to [0.8, 1.8]) with a smooth sinusoidal sway and a slow
    lane drift; headings come from the velocity as in method §9.
    """
    rng = np.random.default_rng(seed)
    tracks = []
    ped_id = 0
    streams = ((True, rate_along, 1), (True, rate_along, -1), (False, rate_across, 0))
    for along, rate, stream_direction in streams:
        if rate <= 0:
            continue
        t = rng.exponential(1.0 / rate)
        while t < duration:
            # Crossing people come from either side.
            direction = stream_direction or int(rng.choice([-1, 1]))
            t_first, xy, heading, vel = _walker(rng, t, along, direction, dt)
            keep = (xy[:, 0] >= SIDEWALK_BOUNDS[0] - 0.5) & (xy[:, 0] <= SIDEWALK_BOUNDS[1] + 0.5)
            keep &= (xy[:, 1] >= SIDEWALK_BOUNDS[2] - 0.5) & (xy[:, 1] <= SIDEWALK_BOUNDS[3] + 0.5)
            idx = np.nonzero(keep)[0]
            if idx.size:
                sl = slice(idx[0], idx[-1] + 1)
                tracks.append((ped_id, t_first + idx[0] * dt, xy[sl], heading[sl], vel[sl]))
            ped_id += 1
            t += rng.exponential(1.0 / rate)
    return Crowd.from_tracks(tracks, dt=dt)


def sidewalk(seed: int = 0, duration: float = 120.0) -> Scene:
    """The embedded default scene: the synthetic sidewalk and its streams (see module doc).

    The default run starts at ``t0 = 20 s``, when the streams have filled the sidewalk, and goes
    diagonally along it through a gap in the line of poles (about 13 m, a 20 s time limit).
    """
    return Scene(
        name="sidewalk",
        bounds=SIDEWALK_BOUNDS,
        polygons=(SIDEWALK_BENCH,),
        circles=SIDEWALK_POLES,
        crowd=synthetic_crowd(seed=seed, duration=duration),
        start=np.array([3.0, -9.0]),
        goal=np.array([-2.3, 3.0]),
        t0=20.0,
        time_limit=20.0,
    )


# --- BIWI Hotel --------------------------------------------------------------------------------


def resolve_data_dir(data_dir: str | os.PathLike | None) -> Path:
    """The data folder (``data_dir``, else ``$HRDANGER_DATA``), checked to hold BIWI Hotel.

    The folder holds ``biwi/`` (with ``ucy/`` and ``eth-ucy/``), or ``seq_hotel/`` directly
    (:mod:`hrdanger.datasets.folders`). ``ValueError`` naming the missing file otherwise.
    """
    try:
        root = data_folders(data_dir).root
        scene_dir("biwi-hotel", data_dir)
    except FileNotFoundError as e:
        raise ValueError(
            f"{e}" if "does not exist" in str(e) else f"data_dir lacks BIWI Hotel: {e}"
        ) from None
    return root


def biwi_hotel(data_dir: str | os.PathLike | None = None) -> Scene:
    """The BIWI Hotel replay of method §10, from the dataset folder (or ``$HRDANGER_DATA``).

    Bounds are the extent of all annotated positions, rounded out to 0.1 m (about 7.7 m x 14.6 m).
    The scene clock counts from the first annotated frame at 25 fps, so ``--t0`` picks a moment in
    the video. The default run crosses the sidewalk at ``t0 = 378 s``, the busiest moment on its
    line.
    """
    path = resolve_data_dir(data_dir)
    seq = load_biwi("hotel", data_dir=path)
    tracks = list(seq.tracks.values())
    if not tracks:
        raise ValueError(f"data_dir {str(path)!r}: seq_hotel holds no tracks")
    packed = []
    for tr in tracks:
        res = resample_track(tr, dt=TICK)
        # Track and resampled times are on the sequence clock (seconds since the first annotated
        # frame), which is the scene clock.
        packed.append(
            (
                int(tr.ped_id),
                float(res.t[0]),
                np.asarray(res.xy),
                np.asarray(res.heading),
                np.asarray(res.velocity),
            )
        )
    crowd = Crowd.from_tracks(packed)
    xy = np.concatenate([np.asarray(tr.xy, dtype=float) for tr in tracks])
    lo, hi = np.floor(xy.min(axis=0) * 10) / 10, np.ceil(xy.max(axis=0) * 10) / 10
    polygons = tuple(np.asarray(p, dtype=float) for p in seq.polygons)
    circles = np.asarray(seq.circles, dtype=float).reshape(-1, 3)
    try:
        image = np.asarray(seq.reference_image())
    except Exception:  # the camera frame is optional; overlays are skipped without it
        image = None
    return Scene(
        name="biwi-hotel",
        bounds=(float(lo[0]), float(hi[0]), float(lo[1]), float(hi[1])),
        polygons=polygons,
        circles=circles,
        crowd=crowd,
        start=np.array([3.8, -3.5]),
        goal=np.array([-2.8, -3.0]),
        t0=378.0,
        time_limit=20.0,
        world_to_image=seq.world_to_image,
        reference_image=image,
    )


def load_scene(scene: str, data_dir: str | os.PathLike | None = None, seed: int = 0) -> Scene:
    """A scene by name (:data:`SCENE_NAMES`); ``ValueError`` on an unknown name or a data
    folder without the scene's files (naming the missing file)."""
    if scene == "sidewalk":
        return sidewalk(seed=seed)
    if scene in RECORDED_SCENES:
        try:
            return recorded_scene(scene, data_dir)
        except FileNotFoundError as e:
            raise ValueError(f"data_dir holds no {scene}: {e}") from None
    raise ValueError(f"scene must be one of {', '.join(SCENE_NAMES)}; got {scene!r}")


# --- The static Hotel map (a hand copy of seq_hotel/map.xml) ------------------------------------

HOTEL_BOUNDS = ((-3.3, 4.4), (-10.3, 4.3))
HOTEL_BENCH = ((-0.618, -10.065), (-0.719, -7.755), (-1.306, -7.737), (-1.301, -10.015))
HOTEL_POLES = (((-0.957, -5.126), 0.2), ((-0.819, -1.760), 0.2), ((-0.857, 1.917), 0.2))


def hotel_obstacles() -> list:
    """The bench polygon and the three pole discs (not yet inflated by the robot radius)."""
    return [Polygon(HOTEL_BENCH)] + [Disc(c, r) for c, r in HOTEL_POLES]


def hotel_from_map(path: str | os.PathLike | None = None) -> list:
    """Obstacles read from ``map.xml``: each ``<Lines>`` loop as a polygon, each circle a disc.

    ``path`` defaults to the ``map.xml`` of BIWI Hotel in ``$HRDANGER_DATA``."""
    if path is None:
        if not os.environ.get("HRDANGER_DATA"):
            raise ValueError("path is needed when HRDANGER_DATA is not set; got None")
        path = scene_dir("biwi-hotel") / "map.xml"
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


# --- The benchmark's recorded scenes -------------------------------------------------------------

#: Walls from map.xml lines are drawn as polygons this thick (m), on the side away from the people.
WALL_THICKNESS = 0.1
#: zara02's tracks sit in zara01's world frame shifted by this much (m): the occupied 0.5 m cells
#: of the two scenes' tracks overlap best (Jaccard 0.77) at this shift; the two share one camera
#: (the same H.txt and static.txt), so zara01's image outline is placed in zara02's frame by it.
ZARA02_SHIFT = (0.0, -15.75)


def _crowd_of(tracks) -> Crowd:
    packed = []
    for tr in tracks:
        res = resample_track(tr, dt=TICK)
        packed.append(
            (
                int(tr.ped_id),
                float(res.t[0]),
                np.asarray(res.xy),
                np.asarray(res.heading),
                np.asarray(res.velocity),
            )
        )
    return Crowd.from_tracks(packed)


def wall_polygon(a, b, away_from, thickness: float = WALL_THICKNESS) -> np.ndarray:
    """The segment ``[a, b]`` as a ``thickness`` m thick rectangle on the side away from the
    point ``away_from`` (the people's side stays where the line is)."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    d = b - a
    n = np.array([-d[1], d[0]]) / max(float(np.hypot(*d)), 1e-12)
    if np.dot(np.asarray(away_from, float) - a, n) > 0:
        n = -n
    return np.array([a, b, b + thickness * n, a + thickness * n])


def static_outline(path: Path) -> np.ndarray:
    """The pixel outline ``(M, 2)`` of ``static.txt`` (UCY: the buildings, ``(col, row)``)."""
    file = Path(path) / "static.txt"
    try:
        out = np.loadtxt(file, ndmin=2)
    except (OSError, ValueError) as e:
        raise ValueError(f"{file}: not a two-column pixel outline ({e})") from None
    if out.shape[1] != 2 or len(out) < 3 or not np.all(np.isfinite(out)):
        raise ValueError(f"{file}: not a two-column pixel outline; got shape {out.shape}")
    if np.allclose(out[0], out[-1]):
        out = out[:-1]
    return out


def _scene_obstacles(name: str, rec) -> tuple[tuple[np.ndarray, ...], np.ndarray]:
    """Static obstacles of a recorded scene (``docs/simulation.md``, scenes table)."""
    circles = np.zeros((0, 3))
    centre = np.concatenate([np.asarray(t.xy, float) for t in rec.tracks.values()]).mean(axis=0)
    if name == "biwi-hotel":
        return (
            tuple(np.asarray(p, float) for p in rec.polygons),
            np.asarray(rec.circles, float).reshape(-1, 3),
        )
    if name == "biwi-eth":
        # the building front (with its door) and the walkway's two edges: no recorded person
        # crosses any of the four lines
        walls = tuple(wall_polygon(a, b, centre) for a, b in np.asarray(rec.lines, float))
        return walls, circles
    if name == "ucy-zara01":
        # the shop front (static.txt through H) and the map.xml chains inside the recording's
        # box (the parked car; the other chain lies outside it, in zara02's frame)
        shop = rec.image_to_world(static_outline(rec.path))
        (x0, x1), (y0, y1) = rec.bounds
        chains = [np.asarray(c, float) for c in list(rec.polylines) + list(rec.polygons)]
        inside = [
            c for c in chains
            if len(c) >= 3
            and np.all((c[:, 0] >= x0 - 1) & (c[:, 0] <= x1 + 1))
            and np.all((c[:, 1] >= y0 - 1) & (c[:, 1] <= y1 + 1))
        ]  # fmt: skip
        return (shop, *inside), circles
    if name == "ucy-zara02":
        shop = rec.image_to_world(static_outline(rec.path)) + np.asarray(ZARA02_SHIFT)
        return (shop,), circles
    return (), circles  # ucy-students03: an open plaza, no map


def recorded_scene(name: str, data_dir: str | os.PathLike | None = None) -> Scene:
    """One of the benchmark's recorded scenes (``biwi-hotel``, ``biwi-eth``, ``ucy-zara01``,
    ``ucy-zara02``, ``ucy-students03``) from the data folder: the people resampled at 0.1 s, the
    bounds the box of every annotated position rounded out to 0.1 m, the static obstacles of
    ``docs/simulation.md``, and as default run pair 0 of seed 0 of the scenario rule
    (:mod:`planner.sim.scenarios`) with a 20 s time limit. The camera frame and the
    homography come along where the homography maps the tracks onto it."""
    if name == "biwi-hotel":
        return biwi_hotel(data_dir)
    rec = load_recording(name, data_dir)
    tracks = list(rec.tracks.values())
    if not tracks:
        raise ValueError(f"data_dir: {name} holds no tracks")
    xy = np.concatenate([np.asarray(tr.xy, dtype=float) for tr in tracks])
    lo, hi = np.floor(xy.min(axis=0) * 10) / 10, np.ceil(xy.max(axis=0) * 10) / 10
    polygons, circles = _scene_obstacles(name, rec)
    image, to_image = None, None
    if rec.homography_fits:
        to_image = rec.world_to_image
        try:
            image = np.asarray(rec.reference_image())
        except Exception:  # the camera frame is optional; overlays are skipped without it
            image = None
    scene = Scene(
        name=name,
        bounds=(float(lo[0]), float(hi[0]), float(lo[1]), float(hi[1])),
        polygons=tuple(np.asarray(p, float) for p in polygons),
        circles=circles,
        crowd=_crowd_of(tracks),
        start=np.zeros(2),
        goal=np.zeros(2),
        t0=0.0,
        time_limit=20.0,
        world_to_image=to_image,
        reference_image=image,
    )
    first = scenarios.draw_scenarios(scene, 1, seeds=(0,), time_limit=scene.time_limit)[0]
    return dataclasses.replace(
        scene, start=np.asarray(first.start), goal=np.asarray(first.goal), t0=first.t0
    )
