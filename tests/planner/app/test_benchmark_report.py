"""The benchmark's report (planner.app.benchmark_report) rendered from a results folder alone."""

from __future__ import annotations

import json

import numpy as np

from planner.app import benchmark as bm
from planner.app import benchmark_report as br
from planner.app import claims


def _folder(tmp_path):
    rng = np.random.default_rng(3)
    rows = []
    for scene in ("biwi-hotel", "ucy-zara01"):
        for pair in range(6):
            for planner, late, arrive in (
                ("rrtx-length", 0, 6.0),
                ("rrtx-sm", 2 * (pair == 0), 7.0),
                ("orca", 0, 5.0),
            ):
                row = {k: None for k in bm.CSV_COLUMNS}
                row.update(
                    scene=scene,
                    pedestrians="replay",
                    planner=planner,
                    pair=pair,
                    seed=0,
                    outcome="goal" if pair or planner != "rrtx-sm" else "time_limit",
                    success=bool(pair or planner != "rrtx-sm"),
                    time_to_goal=arrive + rng.normal(0, 0.1)
                    if pair or planner != "rrtx-sm"
                    else None,
                    min_distance=rng.uniform(0.3, 1.0),
                    ticks_late=late,
                    tick_ms_p95=10.0 + pair,
                    trajectory_sha=f"{scene}{planner}{pair}",
                )
                rows.append(row)
    rows.append({**rows[0], "planner": "social-force", "outcome": "error", "error": "X: broke"})
    with open(tmp_path / "results.csv", "w") as f:
        f.write(",".join(bm.CSV_COLUMNS) + "\n")
        for r in rows:
            f.write(",".join(bm._format(r.get(k)) for k in bm.CSV_COLUMNS) + "\n")
    run = {"commands": ["hrnav benchmark --pairs 6"], "note": "On a test machine."}
    (tmp_path / "run.json").write_text(json.dumps(run))
    return rows


def test_the_report_holds_the_commands_the_claims_the_costs_and_the_tables(tmp_path):
    _folder(tmp_path)
    doc = br.load(tmp_path)
    text = br.report(doc)
    assert "hrnav benchmark --pairs 6" in text and "On a test machine." in text
    assert "37 runs, 1 of them errors." in text
    assert claims.markdown(claims.judge(doc["rows"]), claims.beaten(doc["rows"])) in text
    # the SM missed its first pair in each scene: 5 of 6 against 6 of 6
    assert "| biwi-hotel | replay | 6 / 6 | 5 / 6 |" in text
    # rrtx-sm: two runs (pair 0 of each scene) with 2 late ticks each
    assert "| rrtx-sm | 12 | 2 | 4 |" in text
    # the summary follows, its headings one level down
    assert "\n## Social-navigation benchmark\n" in text and "\n### biwi-hotel, replay" in text
    assert br.report(br.load(tmp_path)) == text  # a function of the files
