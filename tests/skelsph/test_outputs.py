"""A run directory holds the resolved case, its hash, metrics, frames with a .pvd index and the state."""

import json
import subprocess
import sys
import tomllib

import numpy as np
import pyvista as pv

from skelsph.case import load_case
from skelsph.run import run_case

REQUIRED = ["case", "case_hash", "variant", "dimension", "n_fluid", "n_steps", "simulated_time", "wall_seconds",
            "particle_steps_per_second", "metrics", "passed", "versions", "git_commit", "verdict", "near_misses",
            "setup_seconds", "total_seconds", "profile", "working_tree", "threads"]


def test_margins_and_verdicts():
    from skelsph.run.result import margin, near_misses, verdict

    assert abs(margin(0.9, {"max": 1.0, "min": None}) - 0.1) < 1e-12
    assert margin(1.2, {"max": 1.0}) < 0 and margin(0.86, {"min": 0.85}) > 0 and margin(0.8, {"min": 0.85}) < 0
    assert abs(margin(0.5, {"max": 1.0, "min": 0.45}) - 0.05 / 0.55) < 1e-12  # a band: nearer edge / width
    assert abs(margin(0.149, {"min": 0.0, "max": 0.35}) - 0.149 / 0.35) < 1e-12
    assert margin(None, {"max": 1.0}) is None and margin(1.0, None) is None
    m = {"a": {"value": 0.95, "tolerance": {"max": 1.0}, "passed": True, "margin": 0.05},
         "b": {"value": 0.0, "tolerance": {"max": 0.0}, "passed": True, "margin": 0.0},
         "c": {"value": 3.0, "tolerance": None, "passed": None, "margin": None}}
    assert near_misses(m) == ["a"]  # a gate at 0 is an exact count, never a near miss
    assert verdict(m) == "passed" and verdict({"c": m["c"]}) == "no gates"
    assert verdict({**m, "d": {"value": 2.0, "tolerance": {"max": 1.0}, "passed": False, "margin": -1.0}}) == "failed"


def test_run_directory_contents(tmp_path):
    case = load_case("free_fall", overrides={"time.end": 0.2})
    result = run_case(case, tmp_path, progress=False)
    for key in REQUIRED:
        assert key in result
    saved = json.loads((tmp_path / "metrics.json").read_text())
    assert saved["case_hash"] == case.hash == (tmp_path / "case_hash.txt").read_text().strip()
    assert saved["passed"] is True and saved["verdict"] == "passed"
    assert saved["threads"] == 1 and set(saved["working_tree"]) == {"commit", "dirty", "diff_sha256"}
    assert saved["total_seconds"] >= saved["wall_seconds"] and "build" in saved["setup_seconds"]
    assert set(saved["profile"]["effect_seconds"]) == {"gravity"}
    for name in ("matplotlib", "pyvista", "vtk", "py-pde", "cvxpy"):
        assert name in saved["versions"], name
    assert saved["schema_version"] == 2
    for name, m in saved["metrics"].items():  # each metric describes itself (skelsph.validators.glossary)
        assert set(m) == {"value", "tolerance", "passed", "margin", "unit", "meaning", "gate"}
        assert m["unit"] and m["meaning"] and m["gate"], name
    assert saved["metrics"]["position_rel_error"]["unit"] == "1"
    resolved = tomllib.loads((tmp_path / "case.toml").read_text())
    assert resolved["time"]["end"] == 0.2
    state = np.load(tmp_path / "state.npz")
    for arr in ("position", "velocity", "density", "pressure", "mass", "kind", "time"):
        assert arr in state
    assert float(state["time"]) == np.float64(0.2)
    reader = pv.get_reader(str(tmp_path / "series.pvd"))
    assert len(reader.time_values) == 3  # t = 0, 0.1, 0.2
    reader.set_active_time_value(reader.time_values[-1])
    frame = reader.read()[0]
    for name in ("velocity", "density", "pressure", "kind", "mass", "id"):
        assert name in frame.point_data
    np.testing.assert_allclose(frame.points[:, :2], state["position"])
    np.testing.assert_array_equal(frame.point_data["id"], np.arange(len(state["mass"])))
    assert list(frame.field_data["kind_meaning"]) == ["0 FLUID", "1 WALL"]  # the frame describes itself
    assert "pressure Pa" in list(frame.field_data["units"]) and float(frame.field_data["time"][0]) == 0.2


def test_cli_run_writes_results_and_a_failing_metric_exits_1(tmp_path):
    ok = subprocess.run([sys.executable, "-m", "skelsph.cli", "run", "free_fall", "--out", str(tmp_path / "a"),
                         "--no-frames"], capture_output=True, text=True, timeout=120)
    assert ok.returncode == 0, ok.stderr
    assert (tmp_path / "a" / "metrics.json").exists()
    bad = subprocess.run([sys.executable, "-m", "skelsph.cli", "run", "free_fall", "--out", str(tmp_path / "b"),
                          "--no-frames", "--set", "validation.tolerances.position_rel_error.max=1e-30"],
                         capture_output=True, text=True, timeout=120)
    assert bad.returncode == 1
    assert "FAIL" in bad.stdout


def test_profile_counts_each_effects_time_step_limit(monkeypatch):
    """An effect's own time in the step profile is its acceleration and its time-step limit (the control's
    share is read from it): a limit that takes 20 ms per step shows up in that effect's seconds."""
    import time

    from reference.effects.base import Effect
    from skelsph.build import build

    sim = build(load_case("hydrostatic_column_2d", tier="coarse"))
    pressure = next(e for e in sim.effects if type(e).time_step_limits is not Effect.time_step_limits)
    limits = pressure.time_step_limits

    def slow(ctx, coefficients):
        time.sleep(0.02)
        return limits(ctx, coefficients)

    monkeypatch.setattr(pressure, "time_step_limits", slow)
    for _ in range(3):
        sim.step(1.0)
    assert sim.stats.effect_seconds[pressure.name] >= 0.06
    assert sim.stats.step_seconds >= sum(sim.stats.effect_seconds.values())


def test_target_surface_lies_on_the_target(tmp_path):
    """target.vtp (3D: the zero level of the signed distance, marching cubes) lies on the target's surface,
    within the sampling spacing; in 2D it is the target's voxel centres."""
    import pyvista as pv

    from reference.control.targets import make_target
    from skelsph.output import write_target

    for spec, dim in (({"type": "hand", "center": [0.0, 0.0, 0.3], "scale": 0.15}, 3),
                      ({"type": "sphere", "center": [0.1, 0.0], "radius": 0.05}, 2)):
        target = make_target(spec, dim)
        write_target(tmp_path / "t.vtp", target, 0.004)
        pts = np.asarray(pv.read(str(tmp_path / "t.vtp")).points)[:, :dim]
        d = target.signed_distance(pts)
        assert len(pts) > 100
        assert (np.abs(d).max() <= 0.004) if dim == 3 else (d.max() <= 0.0)
