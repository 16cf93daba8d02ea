"""The rerun viewer of a simulation (method §10, §12 ``--rerun off|save|spawn|serve``).

:class:`RerunViewer` is a simulation observer (:class:`planner.sim.simulation.Observer`). It logs on
the ``sim_time`` timeline (seconds from the start of the run):

- ``world/static/*``: the bench polygons and the poles (static, logged once), start and goal;
- ``world/pedestrians``: the 0.5 m x 0.3 m rectangles of every pedestrian present (sensed ones
  drawn brighter), ``world/regions``: the future regions ``hd.future_region`` of the sensed ones;
- ``world/danger``: the danger field of the sensed pedestrians on a grid (the union
  ``1 - prod(1 - DI_h)`` of method §5, of the run's model, SM for the length-only baseline), an RGBA
  image placed over the map;
- ``world/graph/tree``: the RRTX tree (every node to its parent), ``world/graph/edges``: all graph
  edges every ``graph_every`` ticks;
- ``world/path`` the current plan, ``world/robot`` the robot disc, ``world/trajectory`` its trace;
- ``plots/clearance/{center,surface}`` and ``plots/tick_ms`` as time series.

The default blueprint opens the map on top (world y across and world x down, as in the BIWI camera
frame, the whole scene in view), the two plots below it, and the time cursor following the end.
"""

from __future__ import annotations

import math
import sys
import time
from pathlib import Path
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

import hrdanger as hd
from hrdanger.danger import DEFAULT_EPS
from planner.constants import ROBOT_RADIUS
from planner.obstacles import human_rect_vertices

RERUN_MODES = ("off", "save", "spawn", "serve")
APP_ID = "hrnav"

_BLUE = (70, 130, 230)
_ORANGE = (240, 140, 40)


def closed_rectangles(poses: np.ndarray) -> np.ndarray:
    """Pedestrian rectangles as closed strips ``(H, 5, 2)`` (rerun draws no rotated boxes)."""
    if len(poses) == 0:
        return np.zeros((0, 5, 2))
    v = human_rect_vertices(np.asarray(poses, dtype=float).reshape(-1, 3))
    return np.concatenate([v, v[:, :1]], axis=1)


def circle_strip(x: float, y: float, r: float, n: int = 32) -> np.ndarray:
    a = np.linspace(0.0, 2 * np.pi, n + 1)
    return np.stack([x + r * np.cos(a), y + r * np.sin(a)], axis=1)


class DangerField:
    """Danger index of several humans on a grid: ``1 - prod_h (1 - DI_h(q))`` (method §5).

    Args:
      model: an ``hrdanger`` model.
      bounds: ``(x_min, x_max, y_min, y_max)``.
      cell: grid spacing (m).
      eps: vicinity radius of the danger index.

    Humans are padded to a power of two (masked), so a run compiles a few shapes only.
    """

    def __init__(self, model, bounds, cell: float = 0.1, eps: float = DEFAULT_EPS):
        x0, x1, y0, y1 = bounds
        self.cell = float(cell)
        self.origin = np.array([x0, y0])
        xs = x0 + cell * (np.arange(int(math.ceil((x1 - x0) / cell))) + 0.5)
        ys = y0 + cell * (np.arange(int(math.ceil((y1 - y0) / cell))) + 0.5)
        gx, gy = np.meshgrid(xs, ys)  # (rows = y, cols = x)
        self.grid = np.stack([gx, gy], axis=-1)
        self.model = model

        def field(model, grid, poses, mask):
            q = hd.to_human_frame(grid[None], poses[:, None, None, :])
            di = hd.danger_index(model, q, eps=eps)
            di = jnp.where(mask[:, None, None], di, 0.0)
            return 1.0 - jnp.prod(1.0 - di, axis=0)

        self._field = jax.jit(field)
        self._grid = jnp.asarray(self.grid)

    def __call__(self, poses: np.ndarray) -> np.ndarray:
        """``(rows, cols)`` danger of humans at ``poses (H, 3)``; rows go along +y."""
        poses = np.asarray(poses, dtype=float).reshape(-1, 3)
        h = len(poses)
        if h == 0:
            return np.zeros(self.grid.shape[:2])
        hb = max(4, 1 << (h - 1).bit_length())
        padded = np.zeros((hb, 3))
        padded[:h] = poses
        mask = np.arange(hb) < h
        return np.asarray(self._field(self.model, self._grid, jnp.asarray(padded), mask))


def danger_rgba(field: np.ndarray) -> np.ndarray:
    """Colour (magma) with opacity rising with the danger, so the map shows through; uint8."""
    from matplotlib import colormaps

    f = np.clip(np.asarray(field, dtype=float), 0.0, 1.0)
    rgba = colormaps["magma"](0.25 + 0.75 * f)
    rgba[..., 3] = np.clip(1.6 * f, 0.0, 0.85)
    return (255 * rgba).astype(np.uint8)


def blueprint(scene=None):
    """The default layout: the map, and clearance and tick time plots beside it."""
    import rerun.blueprint as rrb

    bounds = None
    if scene is not None:
        x0, x1, y0, y1 = scene.bounds
        # The view shows world y across and world x down (see RerunViewer.start).
        bounds = rrb.VisualBounds2D(x_range=[y0 - 0.3, y1 + 0.3], y_range=[x0 - 0.3, x1 + 0.3])
    return rrb.Blueprint(
        rrb.Vertical(
            rrb.Spatial2DView(
                # Rooted above "world" so that world's own transform (the axis swap) applies.
                origin="/",
                contents="/world/**",
                name="Sidewalk (world y across, x down)",
                visual_bounds=bounds,
            ),
            rrb.Horizontal(
                rrb.TimeSeriesView(origin="plots/clearance", name="Clearance to pedestrians (m)"),
                rrb.TimeSeriesView(origin="plots/tick_ms", name="Planning time per tick (ms)"),
            ),
            row_shares=[2, 1],
        ),
        rrb.TimePanel(timeline="sim_time", play_state="following"),
        collapse_panels=True,
    )


class RerunViewer:
    """Streams a simulation to rerun (live) or to an ``.rrd`` file.

    Args:
      mode: ``"save"`` (to ``path``), ``"spawn"`` (a local viewer) or ``"serve"`` (a gRPC server
        and a web viewer; the URLs are printed).
      path: the ``.rrd`` file for ``save``.
      heatmap_cell: danger grid spacing (m); 0 disables the heat map.
      graph_every: log all graph edges every this many ticks (the tree is logged every tick).
      web_port: port of the web viewer for ``serve``.
    """

    def __init__(
        self,
        mode: str = "save",
        path: str | Path | None = None,
        heatmap_cell: float = 0.1,
        graph_every: int = 10,
        web_port: int = 9090,
    ):
        if mode not in RERUN_MODES[1:]:
            raise ValueError(f"mode must be one of {', '.join(RERUN_MODES[1:])}; got {mode!r}")
        if mode == "save" and path is None:
            raise ValueError("path must be a file for mode 'save'; got None")
        self.mode, self.path = mode, None if path is None else Path(path)
        self.heatmap_cell = heatmap_cell
        self.graph_every = max(1, int(graph_every))
        self.web_port = int(web_port)
        self.rec = None
        self._trace: list[np.ndarray] = []
        self._field: DangerField | None = None
        self._regions = None

    # -- Observer ------------------------------------------------------------------------------
    def start(self, scene, config, planner, model) -> None:
        import rerun as rr

        rec = rr.RecordingStream(APP_ID, recording_id=f"{scene.name}-{config.cost}-{config.seed}")
        rec.set_log_time_enabled(False)  # a saved run is deterministic
        bp = blueprint(scene)
        if self.mode == "save":
            self.path.parent.mkdir(parents=True, exist_ok=True)
            rec.save(self.path, default_blueprint=bp)
        elif self.mode == "spawn":
            rec.spawn(default_blueprint=bp)
        else:
            url = rec.serve_grpc(default_blueprint=bp)
            rr.serve_web_viewer(web_port=self.web_port, open_browser=False, connect_to=url)
            print(
                f"rerun: serving {url}; web viewer at http://localhost:{self.web_port} "
                f"(or `rerun --connect {url}`)",
                flush=True,
            )
        self.rec = rec
        draw_model = model if model is not None else hd.StochasticModel()
        if self.heatmap_cell > 0:
            self._field = DangerField(draw_model, scene.bounds, cell=self.heatmap_cell)
        self._regions = jax.jit(lambda p: hd.future_region(draw_model, p))

        # Swap the axes: world y runs across the view and world x down it, as in the BIWI
        # camera frame; the 14 m long sidewalk then fills a wide screen.
        swap = [[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]]
        rec.log("world", rr.Transform3D(mat3x3=swap), static=True)
        x0, x1, y0, y1 = scene.bounds
        border = np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1], [x0, y0]])
        rec.log(
            "world/static/bounds", rr.LineStrips2D([border], colors=[(120, 120, 120)]), static=True
        )
        strips = [np.concatenate([p, p[:1]]) for p in scene.polygons]
        strips += [circle_strip(*c) for c in np.asarray(scene.circles).reshape(-1, 3)]
        if strips:
            rec.log(
                "world/static/obstacles",
                rr.LineStrips2D(strips, colors=[(200, 200, 200)], radii=0.03),
                static=True,
            )
        rec.log(
            "world/static/start",
            rr.Points2D([config.start], radii=0.15, colors=[(250, 210, 40)], labels=["start"]),
            static=True,
        )
        rec.log(
            "world/static/goal",
            rr.Points2D([config.goal], radii=0.15, colors=[(60, 200, 90)], labels=["goal"]),
            static=True,
        )
        rec.log("plots/clearance/center", rr.SeriesLines(names="centre to centre"), static=True)
        rec.log("plots/clearance/surface", rr.SeriesLines(names="surface to surface"), static=True)
        rec.log("plots/tick_ms", rr.SeriesLines(names="tick (ms)"), static=True)

    def tick(self, state, planner) -> None:
        import rerun as rr

        rec = self.rec
        rec.set_time("sim_time", duration=float(state.t))
        poses, sensed = state.ped_pose, state.sensed
        colors = np.where(sensed[:, None], _ORANGE, (150, 150, 150)).astype(np.uint8)
        rec.log(
            "world/pedestrians",
            rr.LineStrips2D(
                closed_rectangles(poses).astype(np.float32),
                colors=colors,
                radii=0.03,
                labels=[str(i) for i in state.ped_ids],
                show_labels=False,
            ),
        )
        sensed_poses = poses[sensed]
        if len(sensed_poses):
            h = len(sensed_poses)
            hb = max(4, 1 << (h - 1).bit_length())
            padded = np.zeros((hb, 3))
            padded[:h] = sensed_poses
            reg = np.asarray(self._regions(padded))[:h]
            reg = np.concatenate([reg, reg[:, :1]], axis=1).astype(np.float32)
            rec.log("world/regions", rr.LineStrips2D(reg, colors=[(240, 90, 60, 150)], radii=0.01))
        else:
            rec.log("world/regions", rr.Clear(recursive=False))
        if self._field is not None:
            f = self._field(sensed_poses)
            rec.log(
                "world/danger",
                rr.Transform3D(
                    translation=[*self._field.origin, 0.0],
                    scale=[self._field.cell, self._field.cell, 1.0],
                ),
            )
            rec.log("world/danger", rr.Image(danger_rgba(f), draw_order=-10.0))
        if hasattr(planner, "snapshot"):  # a graph planner: its tree and edges
            self._log_graph(rec, planner.snapshot(), state.k)
        if len(state.plan):
            rec.log(
                "world/path",
                rr.LineStrips2D([state.plan[:, :2]], colors=[(230, 40, 60)], radii=0.04),
            )
        else:
            rec.log("world/path", rr.Clear(recursive=False))
        self._trace.append(state.robot)
        rec.log(
            "world/robot", rr.Points2D([state.robot], radii=ROBOT_RADIUS, colors=[(230, 40, 60)])
        )
        if len(self._trace) > 1:
            rec.log(
                "world/trajectory",
                rr.LineStrips2D([np.asarray(self._trace)], colors=[(250, 210, 40)], radii=0.02),
            )
        if math.isfinite(state.clearance_center):
            rec.log("plots/clearance/center", rr.Scalars(state.clearance_center))
            rec.log("plots/clearance/surface", rr.Scalars(state.clearance_surface))
        rec.log("plots/tick_ms", rr.Scalars(state.tick_ms))

    def _log_graph(self, rec, snap: dict, k: int) -> None:
        import rerun as rr

        states = np.asarray(snap["states"], dtype=float)
        parent = np.asarray(snap["parent"])
        has = parent >= 0
        tree = np.stack([states[has, :2], states[parent[has], :2]], axis=1).astype(np.float32)
        rec.log(
            "world/graph/tree", rr.LineStrips2D(tree, colors=[(110, 130, 190, 90)], radii=0.005)
        )
        if k % self.graph_every == 0:
            edges = np.asarray(snap["edges"])
            seg = np.stack([states[edges[:, 0], :2], states[edges[:, 1], :2]], axis=1)
            rec.log(
                "world/graph/edges",
                rr.LineStrips2D(seg.astype(np.float32), colors=[(80, 95, 130, 25)], radii=0.003),
            )

    def end(self, result: Any) -> None:
        if self.rec is not None:
            self.rec.flush(timeout_sec=30.0)
            if self.mode == "save":
                self.rec.disconnect()


def save_screenshot(rrd: str | Path, png: str | Path, t: float | None = None, port: int = 9877):
    """A headless viewer's screenshot of a saved run at ``sim_time = t`` (default: the end).

    Needs a Vulkan driver (a software one works: Debian ``mesa-vulkan-drivers`` and
    ``libvulkan1``). The viewer is started with the ``rerun`` executable beside this Python.
    """
    import rerun.experimental as rx

    exe = Path(sys.executable).parent / "rerun"
    client = rx.ViewerClient.spawn(
        headless=True, port=port, executable_path=str(exe) if exe.exists() else None
    )
    try:
        client.open(str(Path(rrd).resolve()))
        state = client.get_state()
        end = state.recordings[0].timelines[0].end / 1e9 if state.recordings else 0.0
        client.set_time("sim_time", duration=end if t is None else t, play_state="paused")
        time.sleep(2.0)  # let the software rasteriser paint the chunks it fetched
        client.save_screenshot(str(Path(png).resolve()))
    finally:
        client.quit()
    return Path(png)
