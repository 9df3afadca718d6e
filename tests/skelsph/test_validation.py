"""Canonical and control cases at the coarse tier: every metric that has a tolerance in its case file must
pass. The tolerances are read from the case, so the test, the CLI and the report judge the same numbers.

Whole cases run the compiled variant (numba; an effect it lacks runs the reference's code, recorded in
metrics.json): its agreement with the reference is tested on short runs of the same cases in
tests/variants/test_variants.py, so these tests judge the physics at a fraction of the reference's cost."""

import math
from pathlib import Path

import pytest

from skelsph.case import load_case
from skelsph.run import run_case

ROOT = Path(__file__).resolve().parents[2]


# No case gates a cost (a time measured under whatever else runs is not physics): the control's share of
# the step is reported, and the paper's claim that control costs little is benchmarks/test_control_cost.py.


def out_of_reach(name):
    """{metric: the published method's best value} for the gates that control case ``name``'s best member
    fails, when no finished member of its equal-budget skeletal search (reports/sweeps/search, the evidence
    the page shows beside its FAIL) met every gate at once (a member that broke is no evidence either way);
    {} where a member met them all or no search was saved."""
    from skelsph.studies.search import ROWS, load, score

    figure = next((c for c, (skeletal, _) in ROWS.items() if skeletal == name), None)
    found = load(ROOT / "reports" / "sweeps" / "search")["searches"]
    if figure is None or (figure, "skeletal") not in found:
        return {}
    search = found[(figure, "skeletal")]
    tolerances = search["tolerances"]
    finished = [r for r in search["records"] if r["status"] == "ok"]
    if not finished or any(r["score"] >= 1.0 for r in finished):  # the score the search judged it by
        return {}
    best = search["best"]["metrics"]
    published = found.get((figure, "published"), {}).get("best", {}).get("metrics", {})
    return {m: published.get(m) for m, tol in tolerances.items() if m in best and score(best, {m: tol}) < 1.0}


def run_and_check(name, tmp_path, expected_metrics, frames=False, variant="numba", overrides=None):
    """Run a case's coarse tier and hold it to its gates. Where a control case's saved search found no
    skeletal member that meets every gate, the gates its best member fails may fail here (the page shows
    FAIL with the evidence), but not fall below the published method's best member: every other gate must
    pass."""
    case = load_case(name, tier="coarse", overrides=overrides)
    result = run_case(case, tmp_path / name, variant=variant, fallback=True, frames=frames, progress=False)
    metrics = result["metrics"]
    for m in expected_metrics:
        assert m in metrics and metrics[m]["tolerance"] is not None, f"{name}: {m} has no tolerance"
    allowed = out_of_reach(name) if set(overrides or {}) <= {"time.end"} else {}  # the member itself, maybe stopped early
    failed = {k: (v["value"], v["tolerance"]) for k, v in metrics.items() if v["passed"] is False and k not in allowed}
    assert not failed, f"{name}: failed metrics {failed}"
    for k, published in allowed.items():  # the skeletal row at least as good as the published method's best
        tol = metrics[k]["tolerance"]
        if published is not None:
            assert (metrics[k]["value"] >= published) if tol.get("min") is not None else (metrics[k]["value"] <= published), k
    for k, v in metrics.items():
        assert v["value"] is not None and math.isfinite(v["value"]), k
    assert result["passed"] is (not any(metrics[k]["passed"] is False for k in allowed))
    if variant == "numba":  # the compiled code ran (what the reference runs instead is recorded)
        assert result["variant"] == "numba" and any("numba" in v for v in result["implementations"].values())
    crossing_tol = metrics.get("wall_crossings", {}).get("tolerance")
    assert result["wall_crossings"] <= (crossing_tol["max"] if crossing_tol else 0)  # 0 unless the case states more
    return result


def test_free_fall_is_exact(tmp_path):
    r = run_and_check("free_fall", tmp_path, ["position_rel_error", "velocity_rel_error", "neighbour_searches"],
                      variant="reference")
    assert r["metrics"]["position_rel_error"]["value"] <= 1e-12
    assert r["neighbour_searches"] == 0


# hydrostatic_column_2d: its coarse run is the first half of tests/skelsph/test_convergence.py


@pytest.mark.slow
def test_dam_break_2d_against_martin_moyce(tmp_path):
    r = run_and_check("dam_break_2d", tmp_path, ["front_shift", "front_mean_abs_dz", "front_max_abs_dz",
                                                 "front_speed_rel_error", "residual_mean_abs_dh_unshifted"])
    shift = r["metrics"]["front_shift"]
    assert shift["tolerance"] == {"min": 0.0, "max": 0.35, "invariant": False}
    assert r["metrics"]["residual_mean_abs_dh_unshifted"]["tolerance"]["max"] == 0.05  # the data's own axis
    for m in ("residual_mean_abs_dh", "residual_max_abs_dh", "residual_max_abs_dh_unshifted"):  # reported
        assert r["metrics"][m]["tolerance"] is None and math.isfinite(r["metrics"][m]["value"])


@pytest.mark.slow
def test_dam_break_2d_by_dfsph_against_martin_moyce(tmp_path):
    """The incompressible solver (reference.steppers.dfsph) on the same scene and gates as dam_break_2d."""
    r = run_and_check("dam_break_2d_dfsph", tmp_path, ["front_shift", "front_mean_abs_dz", "front_max_abs_dz",
                                                       "front_speed_rel_error", "residual_mean_abs_dh_unshifted"])
    assert r["pressure_solver"]["solver"] == "dfsph" and r["pressure_solver"]["density_iterations_per_step"] >= 2
    assert r["implementations"]["artificial_viscosity_monaghan1992"] == "numba"
    _check_solve_record(tmp_path / "dam_break_2d_dfsph", r["pressure_solver"], load_case("dam_break_2d_dfsph"))


def _check_solve_record(run, summary, case):
    """pressure_solves.csv holds every step's solves: as many rows as steps, the capped count and the last
    errors of metrics.json recomputed from it (a solve is capped at max_iterations with its error above
    its tolerance, reference.steppers.dfsph)."""
    import numpy as np

    from reference.steppers.dfsph import SOLVE_COLUMNS

    path = run / "pressure_solves.csv"
    assert path.read_text().splitlines()[0] == ",".join(SOLVE_COLUMNS)
    t, dt, its, err, its_v, err_v = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2).T
    ps = case["pressure_solver"]
    assert len(t) == summary["steps"] and np.allclose(np.cumsum(dt), t, rtol=1e-9)
    capped = np.sum((its >= ps["max_iterations"]) & (err > ps["density_error"] / 100.0))
    capped_v = np.sum((its_v >= ps["max_iterations_divergence"]) & (err_v > ps["divergence_error"] / 100.0))
    assert (capped, capped_v) == (summary["capped_density_solves"], summary["capped_divergence_solves"])
    assert (err[-1], err_v[-1]) == (summary["density_error_last"], summary["divergence_error_last"])
    assert its.sum() == summary["density_iterations_total"]


@pytest.mark.slow(seconds=55)
def test_hydrostatic_column_2d_by_dfsph_is_exact_to_its_gates(tmp_path):
    """The incompressible solver on the weakly compressible case's gates: the particle pressures against
    rho0 g (H - y), the max speed, no wall crossing (reference.steppers.dfsph: the continuity density and the
    linear-fit source filter the case selects; BK17's summation density failed pressure_l1, L-inf and the
    max speed, see the case's header)."""
    r = run_and_check("hydrostatic_column_2d_dfsph", tmp_path,
                      ["pressure_l1", "pressure_linf_interior", "bottom_pressure_error", "max_speed", "wall_crossings"])
    assert r["pressure_solver"]["solver"] == "dfsph"


@pytest.mark.slow(seconds=55)
def test_hydrostatic_column_3d(tmp_path):
    run_and_check("hydrostatic_column_3d", tmp_path, ["pressure_l1", "max_speed", "wall_crossings"])


@pytest.mark.slow(seconds=25)
def test_dam_break_3d_front_speed(tmp_path):
    r = run_and_check("dam_break_3d", tmp_path, ["front_speed_rel_error", "front_shift", "wall_crossings"])
    assert r["metrics"]["front_speed_rel_error"]["tolerance"]["max"] == 0.15


@pytest.mark.slow
@pytest.mark.parametrize("name", ["sphere_keyframe_2d", "sphere_keyframe_3d"])
def test_sphere_keyframe(tmp_path, name):
    r = run_and_check(name, tmp_path, ["iou", "chamfer_over_dx", "inside_fraction", "density_inside_mean",
                                       "density_inside_max", "mass_change"])
    m = r["metrics"]
    assert m["iou"]["tolerance"]["min"] == 0.92
    assert m["chamfer_over_dx"]["tolerance"]["max"] == 1.0 and m["control_share"]["tolerance"] is None
    assert 0 < m["control_share"]["value"] < 1  # measured and reported; the cost claim is a benchmark
    assert m["iou_uncontrolled"]["tolerance"] is None  # reported, not a gate: the targets sit away from the fluid


@pytest.mark.slow(seconds=80)
@pytest.mark.parametrize("name", ["hand_smoke_3d", "hand_liquid_3d", "letters_path_2d"])
def test_paper_figure_cases(tmp_path, name):
    """The gated shapes of each paper-figure case by the skeletal method. The liquid hand stops one frame after its gated keyframe
    (0.8 s, the release): its fall onto the floor (0.8-1.1 s, a third of its steps) has no shape gate,
    and its wall_crossings gate is held by boundary.collision (tests/reference/test_constraints.py and the
    report's whole run)."""
    gated = {"hand_smoke_3d": ["iou", "iou_later", "part_iou_min"], "hand_liquid_3d": ["iou", "part_iou_min"],
             "letters_path_2d": ["iou", "iou_later", "part_iou_min", "iou_start"]}[name]
    gated += ["density_inside_mean", "density_inside_max"]  # a shape held by compression cannot pass
    overrides = {"time.end": 0.84} if name == "hand_liquid_3d" else None
    run_and_check(name, tmp_path, gated + ["mass_change"], frames=True, overrides=overrides)
    frames = sorted((tmp_path / name / "frames").glob("frame_*.vtp"))  # headless run writes its frames
    assert len(frames) >= 10 and (tmp_path / name / "series.pvd").exists()
    import pyvista as pv  # and the skeletal particles beside them, with the target, for ParaView

    skeleton = sorted((tmp_path / name / "frames").glob("skeleton_*.vtp"))
    assert len(skeleton) == len(frames) and (tmp_path / name / "skeleton.pvd").exists()
    sk = pv.read(str(skeleton[-1]))
    assert sk.n_points > 5 and {"control_radius", "rbf_weight", "force_scale"} <= set(sk.point_data.keys())
    assert pv.read(str(tmp_path / name / "target.vtp")).n_points > 100
