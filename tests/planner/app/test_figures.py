"""The paper's figures: the rule that picks the crossing shown, and the figures drawn."""

import pytest

from planner.app import crossing_figures
from planner.app import figures as figs
from planner.sim import scenes
from planner.sim import simulation as sim


def test_pick_crossing_rule():
    rows = [
        {"pair": 0, "cost": "length", "success": True, "min_clearance_center": 0.9},
        {"pair": 1, "cost": "length", "success": False, "min_clearance_center": 0.1},
        {"pair": 2, "cost": "length", "success": True, "min_clearance_center": 0.4},
        {"pair": 2, "cost": "danger-sm", "success": True, "min_clearance_center": 0.05},
        {"pair": 3, "cost": "length", "success": True, "min_clearance_center": None},
    ]
    # Closest successful length-only run; the danger-aware result plays no part.
    assert figs.pick_crossing(rows) == 2
    assert figs.pick_crossing(rows[1:2]) is None


def test_figures_render(tmp_path):
    scene = scenes.sidewalk(seed=0)
    runs = []
    for goal in ((3.0, -1.0), (2.0, -1.0)):
        cfg = sim.RunConfig(start=(3.0, -9.0), goal=goal, cost="length", time_limit=3.0)
        cfg = cfg.resolve(scene)
        shots = figs.SnapshotObserver()
        runs.append(
            (
                sim.simulate(
                    scene, cfg, planner=sim.StraightLineNavigator(cfg.goal), observer=shots
                ),
                shots,
            )
        )
    p2 = figs.fig2b(runs[0][0], runs[1][0], tmp_path / "fig2b.png")
    p3 = figs.fig3(scene, runs[1][1].shots, runs[1][0].config, tmp_path / "fig3.png")
    assert [s["t"] for s in runs[1][1].shots] == pytest.approx([0.7, 1.5, 2.1])
    for p in (p2, p3):
        assert p.stat().st_size > 10_000


def test_the_benchmark_pick_is_the_closest_length_only_arrival():
    base = {"scene": "biwi-hotel", "pedestrians": "replay", "planner": "rrtx-length"}
    rows = [
        {**base, "pair": 0, "seed": 0, "success": True, "min_distance": 0.4},
        {**base, "pair": 1, "seed": 0, "success": False, "min_distance": -0.1},  # did not arrive
        {**base, "pair": 2, "seed": 0, "success": True, "min_distance": 0.2},
        {**base, "pair": 3, "seed": 0, "success": True, "min_distance": 0.2},  # tie: lower pair
        {**base, "planner": "rrtx-sm", "pair": 4, "seed": 0, "success": True, "min_distance": 0},
        {**base, "pedestrians": "reactive", "pair": 5, "seed": 0, "success": True,
         "min_distance": 0.0},
    ]  # fmt: skip
    assert crossing_figures.benchmark_pick(rows, "biwi-hotel")["pair"] == 2
    assert crossing_figures.benchmark_pick(rows, "ucy-zara01") is None


@pytest.mark.slow
def test_the_benchmark_figures_rerun_the_benchmark_runs_exactly(tmp_path):
    from planner.app import benchmark as bm

    scene = bm.load_scene("sidewalk", None)
    jobs = bm.plan_jobs({"sidewalk": scene}, ["replay"], ["rrtx-length", "rrtx-sm"], 2,
                        range(1), 6.0, 300, None)  # fmt: skip
    rows = [bm.run_job(j) for j in jobs]
    assert all(r["outcome"] != "error" for r in rows), rows
    for r in rows:
        r["success"] = True  # whichever arrived: the pick needs a candidate
    drawn = crossing_figures.benchmark_figures(scene, rows, tmp_path)
    pick = crossing_figures.benchmark_pick(rows, "sidewalk")
    assert (drawn["pair"], drawn["seed"]) == (pick["pair"], pick["seed"])
    # with no latency a run is deterministic: the re-runs drove the benchmark's trajectories
    assert drawn["same_trajectory_as_benchmark"] == {"rrtx-length": True, "rrtx-sm": True}
    assert (tmp_path / "fig2b.png").stat().st_size > 10_000
    assert (tmp_path / "fig3.png").stat().st_size > 10_000
