"""The rerun recording of a run: entities, timeline and values read back from the .rrd file."""

import ctypes.util
import glob
import shutil
import sys
from pathlib import Path

import numpy as np
import pytest

import hrdanger as hd
from planner.sim import scenes, viewer
from planner.sim import simulation as sim

ENTITIES = {
    "/world/static/obstacles",
    "/world/static/start",
    "/world/static/goal",
    "/world/pedestrians",
    "/world/regions",
    "/world/danger",
    "/world/graph/tree",
    "/world/graph/edges",
    "/world/path",
    "/world/robot",
    "/world/trajectory",
    "/plots/clearance/center",
    "/plots/clearance/surface",
    "/plots/tick_ms",
}


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    """A 3 s run of the stand-in planner on the sidewalk, passing pedestrians, saved to rrd."""
    scene = scenes.sidewalk(seed=0)
    cfg = sim.RunConfig(start=(3.0, -9.0), goal=(3.0, 3.0), cost="length", time_limit=3.0)
    cfg = cfg.resolve(scene)
    path = tmp_path_factory.mktemp("rrd") / "recording.rrd"
    view = viewer.RerunViewer("save", path, heatmap_cell=0.2)
    planner = sim.StraightLineNavigator(cfg.goal)
    result = sim.simulate(scene, cfg, planner=planner, observer=view)
    return result, path


def scalar_series(path, entity):
    from rerun.chunk import RrdReader

    times, values = [], []
    for chunk in RrdReader(path).store().stream().to_chunks():
        if chunk.entity_path != entity or chunk.is_static:
            continue
        batch = chunk.to_record_batch()
        if "Scalars:scalars" not in batch.schema.names:
            continue
        times += [t.total_seconds() for t in batch.column("sim_time").to_pylist()]
        values += [v[0] for v in batch.column("Scalars:scalars").to_pylist()]
    order = np.argsort(times)
    return np.asarray(times)[order], np.asarray(values)[order]


def test_recording_has_entities_and_timeline(recorded):
    from rerun.chunk import RrdReader

    result, path = recorded
    schema = RrdReader(path).store().schema()
    assert ENTITIES <= set(schema.entity_paths())
    assert [str(c) for c in schema.index_columns()] == ["Index(timeline:sim_time)"]
    t, ms = scalar_series(path, "/plots/tick_ms")
    np.testing.assert_allclose(t, result.t, atol=1e-9)  # one sample a tick, 0 .. end of run
    assert t[0] == 0.0 and t[-1] == pytest.approx(result.t[-1])
    np.testing.assert_allclose(ms, result.tick_ms, rtol=1e-12)


def test_recorded_clearance_is_the_metric_clearance(recorded):
    result, path = recorded
    t, centre = scalar_series(path, "/plots/clearance/center")
    # Ground-truth clearance of every present pedestrian, recomputed from the result.
    d = np.linalg.norm(result.ped_pose[..., :2] - result.xy[:, None], axis=2)
    expected = np.nanmin(np.where(np.isnan(d), np.inf, d), axis=1)
    have = np.isfinite(expected)
    np.testing.assert_allclose(t, result.t[have], atol=1e-9)
    np.testing.assert_allclose(centre, expected[have], rtol=1e-12)
    assert np.min(centre) == pytest.approx(result.metrics["min_clearance_center"])


def test_danger_field_is_the_union_of_danger_indices():
    model = hd.StochasticModel()
    field = viewer.DangerField(model, (-1.0, 3.0, -1.0, 1.0), cell=0.25)
    poses = np.array([[0.0, 0.0, 0.0], [1.0, 0.5, np.pi / 2]])
    got = field(poses)
    di = np.stack(
        [np.asarray(hd.danger_index(model, hd.to_human_frame(field.grid, p))) for p in poses]
    )
    # float32 in two differently shaped loops: XLA's 512-bit vector rsqrt and its scalar one
    # differ by an ulp (hd.use_wide_vectors), so to the engine's float32 accuracy (1e-6)
    np.testing.assert_allclose(got, 1 - np.prod(1 - di, axis=0), rtol=0, atol=1e-6)
    assert got.shape == (8, 16) and np.all((got >= 0) & (got <= 1))
    assert np.all(field(np.zeros((0, 3))) == 0)


def test_bad_mode():
    with pytest.raises(ValueError, match="^mode must be one of"):
        viewer.RerunViewer("web")


def _software_vulkan() -> bool:
    return bool(ctypes.util.find_library("vulkan")) and bool(
        glob.glob("/usr/share/vulkan/icd.d/lvp_icd*.json")
    )


def test_headless_screenshot(recorded, tmp_path):
    """Skips without software Vulkan (a failure under HRDANGER_STRICT=1, as in CI, where
    ``.ci/run`` installs it)."""
    import matplotlib.image as mpimg

    if not _software_vulkan():
        pytest.skip("no software Vulkan (Debian: mesa-vulkan-drivers, libvulkan1)")
    if not (Path(sys.executable).parent / "rerun").exists() and shutil.which("rerun") is None:
        pytest.skip("the rerun viewer executable is not installed")
    result, path = recorded
    shot = viewer.save_screenshot(path, tmp_path / "shot.png", t=1.0, port=9878)
    img = mpimg.imread(shot)
    assert img.shape[0] >= 720 and img.shape[1] >= 1280
    # Not a blank frame: the map, the path, the heat map and the plots make many colours.
    colours = np.unique((img[..., :3] * 255).astype(np.uint8).reshape(-1, 3), axis=0)
    assert colours.shape[0] > 50
