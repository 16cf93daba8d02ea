"""The paper's figures: the rule that picks the crossing shown, and the figures drawn."""

import pytest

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
