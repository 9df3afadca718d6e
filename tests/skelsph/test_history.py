"""The history across commits (skelsph.studies.history): one record per commit, machine and tier, a
rerun replacing its record, the changes between records flagged by the report's thresholds, the page,
and a commit run by its own code in a git worktree."""

import json
import subprocess
from pathlib import Path

import pytest

from skelsph.studies import history

ROOT = Path(__file__).resolve().parents[2]


def _summary(commit, value=0.01, passed=True, wall=10.0):
    return {"provenance": {"commit": commit, "tier": "coarse"},
            "cases": {"dam_break_2d": {"passed": passed, "wall_seconds": wall, "variant": "numba",
                                       "particle_steps_per_second": 1e6,
                                       "metrics": {"front_speed_rel_error": {"value": value, "passed": passed,
                                                                             "tolerance": {"max": 0.1}}}}}}


def test_records_are_kept_per_commit_and_a_rerun_replaces_its_own(tmp_path):
    history.record(history.entry_from_summary(_summary("a" * 40), commit_date="2026-01-01T00:00:00+00:00"), tmp_path)
    history.record(history.entry_from_summary(_summary("b" * 40), commit_date="2026-01-02T00:00:00+00:00"), tmp_path)
    history.record(history.entry_from_summary(_summary("a" * 40, value=0.02), commit_date="2026-01-01T00:00:00+00:00"),
                   tmp_path)
    entries = history.load(tmp_path)
    assert [e["commit"][0] for e in entries] == ["a", "b"]  # in commit order; the rerun of a replaced it
    assert entries[0]["cases"]["dam_break_2d"]["metrics"]["front_speed_rel_error"]["value"] == 0.02
    assert entries[0]["machine"]["id"] == history.machine()["id"]


def test_changes_flag_verdict_flips_metric_moves_and_slowdowns_only():
    base = history.entry_from_summary(_summary("a" * 40))
    same = history.entry_from_summary(_summary("b" * 40, value=0.0105, wall=11.0))  # +5 %, +10 %: noise
    assert history.changes(base, same) == []
    worse = history.entry_from_summary(_summary("c" * 40, value=0.2, passed=False, wall=20.0))
    flags = {c["what"]: c["change"] for c in history.changes(base, worse)}
    assert flags == {"verdict": "now FAILS", "front_speed_rel_error": "now FAILS", "wall time": "10.0 -> 20.0 s (+100 %)"}
    moved = history.entry_from_summary(_summary("d" * 40, value=0.05))
    assert [c["what"] for c in history.changes(base, moved)] == ["front_speed_rel_error"]


def test_the_page_has_a_row_per_commit_and_a_figure_per_case(tmp_path):
    for k, c in enumerate("abc"):
        history.record(history.entry_from_summary(_summary(c * 40, value=0.01 * (k + 1)),
                                                  commit_date=f"2026-01-0{k + 1}T00:00:00+00:00"), tmp_path)
    page = history.history_page(tmp_path)
    html = page.read_text()
    assert all(c * 12 in html for c in "abc")
    assert "front_speed_rel_error: 0.01 -&gt; 0.02" in html or "front_speed_rel_error: 0.01 -> 0.02" in html
    assert list(tmp_path.glob("history_*_coarse_dam_break_2d.png"))


@pytest.mark.skipif(not (ROOT / ".git").exists(), reason="needs the git checkout")
def test_a_commit_runs_with_its_own_code_in_a_worktree(tmp_path):
    head = subprocess.run(["git", "-C", str(ROOT), "rev-parse", "HEAD"], capture_output=True, text=True).stdout.strip()
    [entry] = history.run_commits(["HEAD"], ["free_fall"], tmp_path, variant="reference", repo=ROOT)
    assert entry["commit"] == head and not entry.get("error")
    assert entry["cases"]["free_fall"]["passed"] is True
    assert entry["cases"]["free_fall"]["metrics"]["position_rel_error"]["value"] < 1e-12
    assert json.loads((tmp_path / history.HISTORY_FILE).read_text().splitlines()[0])["commit"] == head
    with pytest.raises(ValueError, match="not a commit"):
        history.run_commits(["no-such-commit"], ["free_fall"], tmp_path, repo=ROOT)


def test_throughput_and_version_are_recorded_and_a_slowdown_is_flagged():
    def with_perf(commit, pss):
        s = _summary(commit)
        s["performance"] = {"rows": [{"label": "dam break 2D", "implementation": "numba", "threads": 2,
                                      "fluid_particle_steps_per_second": pss}]}
        return history.entry_from_summary(s)

    a, b = with_perf("a" * 40, 2.0e6), with_perf("b" * 40, 1.4e6)
    assert a["version"] and a["dirty"] is False
    assert a["throughput"] == {"dam break 2D numba (2 threads)": 2.0e6}
    [flag] = history.changes(a, b)
    assert flag["case"] == "throughput" and "-30 %" in flag["change"]
    assert history.changes(a, with_perf("c" * 40, 1.9e6)) == []
    assert history._flagged([1.0, 1.05, 2.0, float("nan"), 2.1], 0.25) == [False, False, True, False, False]


def test_a_report_draws_only_its_own_machines_figures_and_keeps_every_table(tmp_path):
    """The page of a build draws the figures of its own (machine, tier) group only; another machine's
    records keep their table (a figure costs about a second per case and group, and the groups grow)."""
    here = history.machine()["id"]
    for k, c in enumerate("ab"):
        history.record(history.entry_from_summary(_summary(c * 40, value=0.01 * (k + 1)),
                                                  commit_date=f"2026-01-0{k + 1}T00:00:00+00:00"), tmp_path)
    other = history.entry_from_summary(_summary("e" * 40), commit_date="2026-01-03T00:00:00+00:00")
    other["machine"] = {**other["machine"], "id": "0ther0machine", "cpu": "another CPU"}
    history.record(other, tmp_path)
    html = history.history_page(tmp_path, draw=(here, "coarse")).read_text()
    assert "e" * 12 in html and "another CPU" in html and "a" * 12 in html
    assert list(tmp_path.glob(f"history_{here}_coarse_dam_break_2d.png"))
    assert not list(tmp_path.glob("history_0ther0machine_*.png"))
    history.history_page(tmp_path)  # skelsph history: every group
    assert list(tmp_path.glob("history_0ther0machine_coarse_dam_break_2d.png"))
