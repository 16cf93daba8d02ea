"""The patrols of each RRTX navigator (planner.app.patrols): runs, resume, refusals, table."""

from __future__ import annotations

import json

import pytest

from planner.app import patrols


def test_each_planner_maps_to_its_simulate_options():
    assert patrols.simulate_args("rrtx-length") == ["--planner", "rrtx", "--cost", "length"]
    assert patrols.simulate_args("rrtx-gmr") == [
        "--planner", "rrtx", "--cost", "danger", "--model", "gmr",
    ]  # fmt: skip
    assert patrols.simulate_args("rrtx-cv") == ["--planner", "rrtx-cv"]
    with pytest.raises(ValueError, match="got 'orca'"):
        patrols.simulate_args("orca")


def _fake(calls):
    def simulate(planner, pedestrians, duration, latency, data_dir, extra):
        calls.append((planner, pedestrians))
        goals = {"rrtx-sm": 12, "rrtx-length": 15}[planner]
        metrics = {k: 0 for k in patrols.KEPT}
        metrics.update(
            goals_reached=goals,
            collisions=3 if planner == "rrtx-length" else 1,
            time_limit=duration,
            latency=latency,
            outcome="time_limit",
        )
        return metrics, 1.0

    return simulate


def test_rates_are_per_simulated_minute_and_a_resume_runs_only_what_is_missing(tmp_path):
    path = tmp_path / "patrols.jsonl"
    calls = []
    kw = dict(planners=("rrtx-sm", "rrtx-length"), duration=600.0, log=lambda *_: None)
    rows = patrols.run_patrols(path, simulate=_fake(calls), **kw)
    assert len(calls) == 4 and len(rows) == 4
    by = {(r["planner"], r["pedestrians"]): r for r in rows}
    # 12 goals and 1 contact in 10 minutes; 15 goals and 3 contacts
    assert by[("rrtx-sm", "replay")]["goals_per_minute"] == pytest.approx(1.2)
    assert by[("rrtx-length", "reactive")]["contacts_per_minute"] == pytest.approx(0.3)
    # a kill during the last write: the cut line is dropped and that run alone runs again
    lines = path.read_text().splitlines(keepends=True)
    path.write_text("".join(lines[:3]) + lines[3][:20])
    calls.clear()
    again = patrols.run_patrols(path, simulate=_fake(calls), **kw)
    assert calls == [(rows[3]["planner"], rows[3]["pedestrians"])]
    assert [json.loads(x) for x in path.read_text().splitlines()[:3]] == rows[:3]
    assert len(again) == 4


def test_a_file_of_other_runs_is_refused_before_anything_runs(tmp_path):
    path = tmp_path / "patrols.jsonl"
    patrols.run_patrols(path, ["rrtx-sm"], ["replay"], 600.0, simulate=_fake([]),
                        log=lambda *_: None)  # fmt: skip
    before = path.read_text()
    calls = []
    with pytest.raises(ValueError, match="600 s with latency measured; this asks 300 s"):
        patrols.run_patrols(path, ["rrtx-sm"], ["reactive"], 300.0, simulate=_fake(calls))
    with pytest.raises(ValueError, match="latency measured; this asks 600 s with latency 0"):
        patrols.run_patrols(path, ["rrtx-sm"], ["reactive"], 600.0, "0", simulate=_fake(calls))
    with pytest.raises(ValueError, match="got 'crowd'"):
        patrols.run_patrols(path, ["rrtx-sm"], ["crowd"], 600.0, simulate=_fake(calls))
    assert calls == [] and path.read_text() == before


def test_the_table_has_a_row_per_run_in_planner_order():
    rows = [
        patrols.patrol_row(
            p, "replay", dict(_fake([])(p, "replay", 600.0, "measured", None, ())[0]), 5.0
        )  # fmt: skip
        for p in ("rrtx-length", "rrtx-sm")
    ]
    text = patrols.markdown(rows[::-1], note="on a quiet machine")
    assert "600 s with each RRTX navigator" in text and "on a quiet machine" in text
    body = [x for x in text.splitlines() if x.startswith("| replay |")]
    assert body[0].startswith("| replay | rrtx-length | ran its 600 s | 15 | 1.50 | 3 | 0.30 |")
    assert body[1].startswith("| replay | rrtx-sm | ran its 600 s | 12 | 1.20 | 1 | 0.10 |")


@pytest.mark.slow
@pytest.mark.biwi
def test_a_short_reactive_patrol_end_to_end(biwi_dir, tmp_path):
    path = tmp_path / "patrols.jsonl"
    rows = patrols.run_patrols(
        path, ["rrtx-cv"], ["reactive"], 12.0, data_dir=str(biwi_dir),
        extra=("--nodes", "300"), log=lambda *_: None,
    )  # fmt: skip
    (row,) = rows
    assert row["duration_s"] == 12.0 and row["latency"] == "measured"
    assert row["goals_per_minute"] == pytest.approx(row["goals_reached"] / 0.2)
    assert (
        row["collisions"] == row["collisions_robot_on_person"] + row["collisions_person_on_robot"]
    )
    assert row["tick_ms_median"] > 0 and row["outcome"] in ("time_limit", "goal")
    assert patrols.read_rows(path) == rows


def test_hrnav_patrols_renders_a_file_and_names_a_bad_option(tmp_path, capsys):
    from planner.app import cli

    path, md = tmp_path / "p.jsonl", tmp_path / "p.md"
    patrols.run_patrols(path, ["rrtx-sm"], ["replay"], 600.0, simulate=_fake([]),
                        log=lambda *_: None)  # fmt: skip
    assert cli.main(["patrols", "--out", str(path), "--report-only", "--markdown", str(md)]) == 0
    assert md.read_text() == patrols.markdown(patrols.read_rows(path))
    assert cli.main(["patrols", "--out", str(path), "--duration", "-5"]) == 2
    assert "duration must be a positive number of seconds; got -5.0" in capsys.readouterr().err


def test_the_summary_names_the_runs_an_obstacle_ended_and_the_fewest_contacts():
    def row(planner, mode, goals, contacts, outcome="time_limit"):
        m = dict(_fake([])(planner, mode, 600.0, "measured", None, ())[0])
        m.update(goals_reached=goals, collisions=contacts, outcome=outcome)
        return patrols.patrol_row(planner, mode, m, 1.0)

    rows = [
        row("rrtx-sm", "replay", 60, 3),
        row("rrtx-length", "replay", 90, 6),
        row("rrtx-sm", "reactive", 12, 0, "collision"),
        row("rrtx-length", "reactive", 30, 2),
    ]
    assert patrols.summary(rows) == (
        "A static obstacle ended rrtx-sm among reactive people after 12 goals. "
        "The other 3 runs reached 3.0-9.0 goals a minute with 0.2-0.6 contacts a minute. "
        "Fewest contacts among replay people: rrtx-sm (3 in 10 minutes). "
        "Fewest contacts among reactive people: rrtx-length (2 in 10 minutes)."
    )
