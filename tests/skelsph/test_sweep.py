"""Sweeps: a small sweep on a dask LocalCluster equals the serial run, a failing point is recorded and
does not stop the sweep, and a repeated sweep costs nothing (every point cached)."""

import json

import pytest

from skelsph.studies.sweep import cheapest_passing, pareto, pareto_figures, points, run_sweep


class SerialExecutor:
    """concurrent.futures-style executor that runs each call at once, in this process."""

    def submit(self, fn, *args):
        from concurrent.futures import Future

        fut = Future()
        fut.set_result(fn(*args))
        return fut


def _points():
    ok = points(["free_fall"], "coarse", ["reference", "numba"], {"sph.spacing": [0.05, 0.04]})
    # c = 100 sqrt(gH) with a fixed step 16x above the CFL limit: the guard stops it (a failing point)
    bad = points(["stiff_column_2d"], "coarse", ["reference"], {"time.step": ["fixed"], "time.dt": [1.0e-3],
                                                                "time.end": [0.2]})
    return ok + bad


def _essentials(results):
    return [(r["key"], r["status"], r["passed"], r.get("metrics")) for r in results]


def test_sweep_on_dask_equals_serial_and_records_the_failure(tmp_path):
    distributed = pytest.importorskip("distributed")
    pts = _points()
    serial = run_sweep(pts, tmp_path / "serial", SerialExecutor())
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cluster:
        with distributed.Client(cluster) as client:
            parallel = run_sweep(pts, tmp_path / "dask", client.get_executor(), threads=1)
    assert _essentials(serial) == _essentials(parallel)
    failed = [r for r in parallel if r["status"] == "failed"]
    assert len(failed) == 1 and "SimulationError" in failed[0]["error"]
    assert sum(r["status"] == "ok" for r in parallel) == 4
    # free fall is exact whatever the spacing or variant
    assert all(r["metrics"]["position_rel_error"] < 1e-12 for r in parallel if r["status"] == "ok")
    table = (tmp_path / "dask" / "sweep.csv").read_text().splitlines()
    assert len(table) == 1 + len(pts) and table[0].startswith("case,scene,solver,tier,variant")
    assert json.loads((tmp_path / "dask" / "sweep.json").read_text())["points"][0]["key"] == pts[0]["key"]
    # a repeated sweep reruns nothing
    again = run_sweep(pts, tmp_path / "dask", SerialExecutor())
    assert all(r["cached"] for r in again) and _essentials(again) == _essentials(parallel)
    best = cheapest_passing(parallel)
    assert best[("free_fall", "coarse")] is not None and best[("stiff_column_2d", "coarse")] is None
    assert any(pareto([r for r in parallel if r["case"] == "free_fall"]))
    assert [p.name for p in pareto_figures(parallel, tmp_path)] == ["pareto_free_fall_coarse.png",
                                                                  "pareto_stiff_column_2d_coarse.png"]


def test_linked_option_keys_take_one_value_and_labelled_variants_are_accepted():
    from skelsph.studies.sweep import parse_option

    key, values = parse_option("time.output_interval+time.observe_interval=0.1,0.2")
    assert values == [0.1, 0.2]
    pts = points(["free_fall"], ["coarse", "fine"], ["numba", "numba_float32"], {key: values})
    assert len(pts) == 2 * 2 * 2
    assert all(p["overrides"] == {"time.output_interval": v, "time.observe_interval": v}
               for p, v in zip(pts, [0.1, 0.1, 0.2, 0.2] * 2))
    assert {p["tier"] for p in pts} == {"coarse", "fine"}


def test_option_values_may_be_tables_and_run_as_their_case():
    """An EOS sweep: inline tables split at top-level commas only, each a valid case override."""
    from skelsph.build import build
    from skelsph.case import load_case
    from skelsph.studies.sweep import parse_option

    key, values = parse_option('fluid.eos={type="ideal_gas", stiffness=400.0},{type="tait", sound_speed=20.0, '
                               'clamp_negative=true}')
    assert key == "fluid.eos" and values == [{"type": "ideal_gas", "stiffness": 400.0},
                                             {"type": "tait", "sound_speed": 20.0, "clamp_negative": True}]
    sim = build(load_case("dam_break_2d", overrides={key: values[1]}))
    assert type(sim.settings.eos).__name__ == "TaitMonaghan1994" and sim.settings.eos.sound_speed == 20.0


def test_minimum_gates_count_and_failing_points_are_never_on_the_front():
    from skelsph.studies.sweep import gate_ratio

    assert gate_ratio({"value": 0.8, "tolerance": {"min": 0.85, "max": None}}) == pytest.approx(0.85 / 0.8)
    assert gate_ratio({"value": 0.01, "tolerance": {"max": 0.02, "min": None}}) == pytest.approx(0.5)
    assert gate_ratio({"value": 0.0, "tolerance": {"max": 0, "min": None}}) is None  # an exact count: no ratio
    assert gate_ratio({"value": 0.9, "tolerance": None}) is None
    fast_failing = {"status": "ok", "passed": False, "worst_ratio": 1.06, "wall_seconds": 1.0}
    slow_passing = {"status": "ok", "passed": True, "worst_ratio": 0.9, "wall_seconds": 5.0}
    slower_worse = {"status": "ok", "passed": True, "worst_ratio": 0.95, "wall_seconds": 9.0}
    assert pareto([fast_failing, slow_passing, slower_worse]) == [False, True, False]


def test_a_case_file_path_sweeps_and_force_reruns_the_cached_points(tmp_path):
    import shutil

    from skelsph.data import CASES_DIR

    path = tmp_path / "my_free_fall.toml"
    shutil.copy(CASES_DIR / "free_fall.toml", path)
    pts = points([str(path)], "coarse", ["reference"], {"time.integrator": ["symplectic_euler", "leapfrog_kdk"]})
    first = run_sweep(pts, tmp_path / "sweep", SerialExecutor())
    assert [r["status"] for r in first] == ["ok", "ok"] and [r["passed"] for r in first] == [False, True]
    assert first[0]["worst_metric"] in ("position_rel_error", "velocity_rel_error")
    again = run_sweep(pts, tmp_path / "sweep", SerialExecutor())
    assert all(r["cached"] for r in again)
    forced = run_sweep(pts, tmp_path / "sweep", SerialExecutor(), force=True)
    assert not any(r["cached"] for r in forced)


def test_the_solvers_of_one_scene_share_one_accuracy_cost_plane(tmp_path):
    """dam_break_2d (an equation of state) and dam_break_2d_dfsph (DFSPH) solve one scene with the same
    gates: their points carry scene and solver and are drawn on one Pareto plot, whose table names both."""
    import csv

    pts = points(["dam_break_2d", "dam_break_2d_dfsph"], "coarse", ["numba"], {})
    assert [(p["scene"], p["solver"]) for p in pts] == [("dam_break_2d", "weakly_compressible"),
                                                         ("dam_break_2d", "dfsph")]
    results = [{**p, "status": "ok", "passed": passed, "worst_ratio": ratio, "wall_seconds": wall}
               for p, passed, ratio, wall in zip(pts, [True, True], [0.6, 0.5], [10.0, 4.0])]
    # a point saved before the solver was recorded counts as the weakly compressible one of its own case
    old = {k: v for k, v in results[0].items() if k not in ("scene", "solver")}
    figures = pareto_figures(results + [{**old, "worst_ratio": 0.9, "wall_seconds": 20.0}], tmp_path)
    assert [f.name for f in figures] == ["pareto_dam_break_2d_coarse.png"]
    rows = list(csv.DictReader(open(tmp_path / "pareto_dam_break_2d_coarse.csv")))
    assert [(r["case"], r["solver"], r["non_dominated"]) for r in rows] == [
        ("dam_break_2d", "weakly_compressible", "False"), ("dam_break_2d_dfsph", "dfsph", "True"),
        ("dam_break_2d", "weakly_compressible", "False")]


def test_a_scene_must_name_a_built_in_case():
    from skelsph.schema import CaseError
    from skelsph.case import load_case

    with pytest.raises(CaseError, match="case.scene.*no built-in case"):
        load_case("dam_break_2d_dfsph", overrides={"case.scene": "dam_brake_2d"})
