"""The soak run of ``hrnav bench``: its criteria by hand, and a short run end to end."""

import json

import pytest

from planner.app import soak


def metrics(p95, nodes, rss, goals=12):
    return {
        "goals_reached": goals,
        "graph_nodes_max": max(nodes),
        "tick_ms_p95_per_minute": p95,
        "graph_nodes_per_minute": nodes,
        "rss_mb_per_minute": rss,
    }


def test_criteria_by_hand():
    ok = soak.soak_checks(metrics([40.0, 50.0, 59.0], [2000, 2100, 2050], [500.0, 520.0, 540.0]))
    assert ok["nodes_max_over_first_minute"] == pytest.approx(2100 / 2000)
    assert ok["rss_growth_after_first_minute"] == pytest.approx(0.08)
    assert ok["tick_p95_last_over_first_minute"] == pytest.approx(59.0 / 40.0)
    assert ok["ok"] is True
    for bad in (
        metrics([40.0, 61.0], [2000, 2000], [500.0, 500.0]),  # ticks 1.525x slower
        metrics([40.0, 40.0], [2000, 3100], [500.0, 500.0]),  # graph 1.55x larger
        metrics([40.0, 40.0], [2000, 2000], [500.0, 551.0]),  # memory +10.2 %
        metrics([40.0, 40.0], [2000, 2000], [500.0, 500.0], goals=1),  # stuck
    ):
        assert soak.soak_checks(bad)["ok"] is False


@pytest.mark.slow
@pytest.mark.biwi
def test_a_short_soak_end_to_end(biwi_dir, tmp_path):
    result = soak.run_soak(70.0, data_dir=str(biwi_dir), extra=("--nodes", "400"))
    m = result["metrics"]
    assert len(m["tick_ms_p95_per_minute"]) == len(m["graph_nodes_per_minute"]) == 2
    assert m["tick_compiles"] == 0 and result["cpu_s"] > 0
    assert set(result["checks"]) >= {"ok", "goals_reached", "nodes_max_over_first_minute"}
    # the typical tick at equal load, per minute, from the run's own ticks (comparable: the
    # first minute's people are seen again in the second, or nobody in both)
    level = m["tick_ms_per_minute_at_equal_load"]
    assert len(level) == 2 and all(v > 0 for v in level)
    ratio = result["checks"]["tick_last_over_first_minute_at_equal_load"]
    assert ratio == pytest.approx(level[1] / level[0], rel=1e-12)
    print(soak.format_curve(m))
    png = soak.plot_soak(result, tmp_path / "soak.png")
    assert png.stat().st_size > 10_000


def test_the_report_states_each_criterion_as_checked():
    m = metrics([40.0, 61.0], [2000, 2000], [500.0, 500.0])
    m.update(time_limit=120.0, tick_ms_median=30.0, tick_ms_p95=50.0, tick_ms_max=70.0)
    m.update(ticks_late=0, tick_compiles=0, rss_mb_max=501.0, outcome="time_limit", collisions=0)
    result = {"metrics": m, "checks": soak.soak_checks(m), "wall_s": 10.0, "cpu_s": 5.0}
    text = soak.markdown(result, note="on a quiet machine")
    assert "| tick p95, last minute / first minute (wall) | 1.52 | <= 1.5 | fails |" in text
    assert "| memory growth after the first minute | +0.0 % | < 10 % | holds |" in text
    assert "| `graph_nodes_max` / nodes in the first minute | 1.000 | <= 1.5 | holds |" in text
    assert "on a quiet machine" in text and "--time-limit 120" in text
    assert "0 planning calls longer than a tick; 0 compilations inside ticks" in text
    m.update(ticks_late=1, tick_compiles=2, collisions=1)
    text = soak.markdown(result)
    assert "1 planning call longer than a tick; 2 compilations inside ticks" in text
    assert "1 contact counted" in text


def test_the_json_keeps_the_note_and_renders_the_same_report(tmp_path):
    m = metrics([40.0, 44.0], [2000, 2000], [500.0, 510.0])
    m.update(time_limit=120.0, tick_ms_median=30.0, tick_ms_p95=50.0, tick_ms_max=70.0)
    m.update(ticks_late=0, tick_compiles=0, rss_mb_max=510.0, outcome="time_limit", collisions=0)
    result = {"metrics": m, "checks": soak.soak_checks(m), "wall_s": 10.0, "cpu_s": 5.0}
    result["out_dir"] = str(tmp_path / "gone")
    path = soak.write_json(result, tmp_path / "soak.json", note="load 0.3")
    doc = json.loads(path.read_text())
    assert doc["note"] == "load 0.3" and "out_dir" not in doc
    # the report from the file (its own note) equals the report of the run
    md = tmp_path / "soak.md"
    assert soak.main(["--from-json", str(path), "--markdown", str(md)]) == 0
    assert md.read_text() == soak.markdown(result, "load 0.3")


def test_the_curve_shows_the_people_sensed_where_the_run_recorded_them():
    m = metrics([40.0, 61.0], [2000, 2000], [500.0, 500.0])
    assert "people" not in soak.format_curve(m)
    m["humans_sensed_per_minute"] = [1.75, 6.66]
    lines = soak.format_curve(m).splitlines()
    assert lines[0].endswith("rss_mb  people")
    assert lines[1].split() == ["1", "40.0", "-", "2000", "500", "1.8"]
    assert lines[2].split()[-1] == "6.7"


def test_the_ratio_at_equal_load_sits_beside_the_p95_criterion():
    # a p95 that rose 1.525x while the typical tick at equal load rose 1.05x: the criterion
    # still fails (it is the stated target); the report gives both
    m = metrics([40.0, 61.0], [2000, 2000], [500.0, 500.0])
    m["tick_ms_per_minute_at_equal_load"] = [8.0, 8.4]
    m["tick_cpu_ms_per_minute_at_equal_load"] = [10.0, 9.0]
    c = soak.soak_checks(m)
    assert c["tick_last_over_first_minute_at_equal_load"] == pytest.approx(1.05)
    assert c["tick_cpu_last_over_first_minute_at_equal_load"] == pytest.approx(0.9)
    assert c["ok"] is False
    m.update(time_limit=120.0, tick_ms_median=30.0, tick_ms_p95=50.0, tick_ms_max=70.0)
    m.update(ticks_late=0, tick_compiles=0, rss_mb_max=501.0, outcome="time_limit", collisions=0)
    text = soak.markdown({"metrics": m, "checks": c, "wall_s": 10.0, "cpu_s": 5.0})
    assert (
        "| typical tick at equal load, last minute / first minute (wall) | 1.05 | (beside the "
        "p95: the people sensed held equal) | |" in text
    )
    assert "at equal load, last minute / first minute (process CPU time) | 0.90 |" in text
    lines = soak.format_curve(m).splitlines()
    assert lines[0].endswith("rss_mb  equal_load_ms")
    assert lines[2].split() == ["2", "61.0", "-", "2000", "500", "8.40"]
    # a minute without a level (no ticks in it) is left out; a run from before the fit (no
    # series) reports without the ratio
    m["tick_ms_per_minute_at_equal_load"] = [None, 8.0, 8.8]
    assert soak.soak_checks(m)["tick_last_over_first_minute_at_equal_load"] == pytest.approx(1.1)
    del m["tick_ms_per_minute_at_equal_load"], m["tick_cpu_ms_per_minute_at_equal_load"]
    assert not any("equal_load" in k for k in soak.soak_checks(m))
