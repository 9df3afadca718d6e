"""The validator registry: every built-in validator registered by name with its figure beside it, metrics
a case file writes without code (the observable validator), a validator from outside the package
(``type = "module:Class"``), companions executed by the runner, and clear refusals."""

import math
import textwrap

import numpy as np

import pytest

from skelsph.schema import CaseError
from skelsph.case import load_case
from skelsph.data import CASES_DIR
from skelsph.run import run_case
from skelsph.validators import FIGURES, VALIDATORS, Validator

FREE_FALL = (CASES_DIR / "free_fall.toml").read_text()
V_END = math.hypot(1.0, 2.0 - 9.81 * 0.5)  # |v0 + g t| at t = 0.5 s, m/s


def test_every_validator_is_registered_in_its_own_module_with_its_figure():
    modules = {cls.__module__ for cls in VALIDATORS.values()}
    assert len(modules) >= 9 and all(m.startswith("skelsph.validators.") for m in modules)
    for name in ("hydrostatic_exact", "dam_break_martin_moyce", "shape_match", "channel_flow_series",
                 "taylor_green_decay", "diffusion_gaussian", "advection_transport"):
        assert FIGURES[name].__module__ == VALIDATORS[name].__module__  # the figure sits beside its validator


def _observable_case(tmp_path, gravity=-9.81):
    text = FREE_FALL.split("[validation]")[0].replace("acceleration = [0.0, -9.81]", f"acceleration = [0.0, {gravity}]")
    text += textwrap.dedent(f"""
        [validation]
        type = "observables"
        [[validation.measures]]
        metric = "final_speed_over_exact"
        observable = "max_speed"
        reduce = "last"
        scale = {V_END!r}
        [[validation.measures]]
        metric = "first_speed"
        observable = "max_speed"
        reduce = "first"
        [validation.tolerances]
        final_speed_over_exact = {{ min = 0.999999, max = 1.000001 }}
        first_speed = {{ max = 2.2361 }}

        [tiers.coarse]
        """)
    path = tmp_path / "free_fall.toml"
    path.write_text(text)
    return path


def test_a_metric_written_in_the_case_file_passes_on_right_physics_and_fails_on_wrong(tmp_path):
    r = run_case(load_case(_observable_case(tmp_path)), tmp_path / "right", frames=False, progress=False)
    assert r["passed"], r["metrics"]
    assert r["metrics"]["final_speed_over_exact"]["value"] == pytest.approx(1.0, abs=1e-9)
    assert r["metrics"]["first_speed"]["value"] == pytest.approx(math.sqrt(5.0))
    wrong = run_case(load_case(_observable_case(tmp_path, gravity=-9.0)), tmp_path / "wrong", frames=False,
                     progress=False)  # gravity 8 % weak: the final speed misses its exact value
    assert not wrong["passed"] and wrong["metrics"]["final_speed_over_exact"]["passed"] is False


def test_observable_metrics_are_checked_against_the_case(tmp_path):
    path = _observable_case(tmp_path)
    path.write_text(path.read_text().replace('first_speed = { max = 2.2361 }', 'nope = { max = 1 }'))
    with pytest.raises(CaseError, match="no such metric"):
        load_case(path)
    path.write_text(_observable_case(tmp_path).read_text().replace('observable = "max_speed"\nreduce = "first"',
                                                                   'observable = "max_sped"\nreduce = "first"'))
    with pytest.raises(CaseError, match="max_sped"):
        run_case(load_case(path), tmp_path / "r", frames=False, progress=False)


def test_a_validator_from_outside_the_package(tmp_path, monkeypatch):
    (tmp_path / "ke_checks_outside.py").write_text(textwrap.dedent("""
        import numpy as np
        from skelsph.validators import Validator

        class KineticEnergyExact(Validator):
            name = "kinetic_energy_exact"
            metrics = ("energy_rel_error",)

            def evaluate(self, sim, history, companions):
                f = sim.state.fluid
                ke = 0.5 * np.sum(sim.state.mass[f] * (sim.state.velocity[f] ** 2).sum(1))
                exact = 0.5 * sim.state.mass[f].sum() * self.params_speed ** 2
                return {"energy_rel_error": abs(ke / exact - 1.0)}
        """))
    monkeypatch.syspath_prepend(str(tmp_path))
    text = FREE_FALL.split("[validation]")[0] + textwrap.dedent("""
        [validation]
        type = "ke_checks_outside:KineticEnergyExact"
        [validation.tolerances]
        energy_rel_error = { max = 1e-12 }
        [tiers.coarse]
        """)
    path = tmp_path / "ke.toml"
    path.write_text(text)
    import ke_checks_outside

    ke_checks_outside.KineticEnergyExact.params_speed = V_END
    assert issubclass(ke_checks_outside.KineticEnergyExact, Validator)
    r = run_case(load_case(path), tmp_path / "ke", frames=False, progress=False)
    assert r["passed"] and r["metrics"]["energy_rel_error"]["value"] < 1e-12
    path.write_text(text.replace("ke_checks_outside:KineticEnergyExact", "ke_checks_outside:NoSuchClass"))
    with pytest.raises(CaseError, match="cannot import"):
        load_case(path)


def test_shape_match_declares_its_uncontrolled_companion_and_the_runner_runs_it(tmp_path):
    case = load_case("sphere_keyframe_2d", overrides={"time.end": 0.2, "validation.metric_time": 0.1,
                                                     "time.output_interval": 0.1,
                                                     "validation.compare_uncontrolled": True})
    from skelsph.build import build
    from skelsph.run import make_validator
    from skelsph.validators import CaseWithout

    validator = make_validator(case)
    assert validator.companions(build(case)) == {"uncontrolled": CaseWithout("skeletal_control", 0.1)}
    r = run_case(case, tmp_path / "s", variant="numba", frames=False, progress=False)
    unc = r["validator_info"]["uncontrolled"]
    assert unc["time"] == pytest.approx(0.1) and len(unc["position"]) == r["n_fluid"]


def _lattice_state(points, spacing, rest_density):
    from reference.state import ParticleKind, ParticleState

    n, dim = points.shape
    st = ParticleState(points, np.zeros_like(points), np.full(n, rest_density * spacing**dim), np.full(n, ParticleKind.FLUID))
    st.density[:] = rest_density
    return st


@pytest.mark.parametrize("name", ["hand_smoke_3d", "letters_path_2d"])
def test_part_iou_sees_a_missing_finger_or_letter_that_the_global_iou_forgives(name):
    """Fluid on the lattice inside the target scores IoU ~1 and every part ~1; take one part away (the
    thumb, or the letter S) and part_iou_min falls below its gate while the global IoU stays high."""
    from reference.control.targets import capsule_distance
    from reference.smoothing_kernels import make_kernel
    from skelsph.build import lattice
    from skelsph.run import make_validator

    case = load_case(name, tier="coarse")
    dx, dim = case["sph"]["spacing"], case.dim
    validator = make_validator(case)
    target = validator._target(None)
    lo, hi = target.bounds()
    pts = lattice(lo - dx, hi + dx, dx)
    pts = pts[target.inside(pts)]
    kernel = make_kernel(case["sph"]["density_kernel"], case["sph"]["support_factor"] * dx, dim)
    full = validator.shape_metrics(_lattice_state(pts, dx, 1.0), dx, kernel)
    gate = case["validation"]["tolerances"]["part_iou_min"]["min"]
    assert full["iou"] >= 0.9 and min(full["parts"]) >= 0.75 >= gate  # the lattice: the best a run can hold
    if name == "hand_smoke_3d":
        a, b, r = target.fingers()[-1]  # the thumb
        keep = capsule_distance(pts, a, b, r) > 0.0
        keep |= target.signed_distance(pts) < -r  # the palm under the thumb's base stays
    else:
        keep = pts[:, 0] > lo[0] + 0.3 * (hi[0] - lo[0])  # the S (the leftmost letter) taken away
    cut = validator.shape_metrics(_lattice_state(pts[keep], dx, 1.0), dx, kernel)
    assert min(cut["parts"]) < gate
    assert cut["iou"] > 0.6  # a global IoU that still looks acceptable


def test_finger_regions_are_disjoint_and_a_full_palm_fills_no_finger():
    """Each voxel within dx of the hand belongs to at most one finger's region (its nearest capsule), the
    palm to none: fluid that fills only the palm scores no finger, and every finger of a full hand ~1."""
    from reference.control.targets import capsule_distance
    from reference.control.voxels import voxelise_inside
    from reference.smoothing_kernels import make_kernel
    from skelsph.build import lattice
    from skelsph.run import make_validator

    case = load_case("hand_smoke_3d", tier="coarse")
    dx = case["sph"]["spacing"]
    validator = make_validator(case)
    target = validator._target(None)
    lo, hi = target.bounds()
    grid = voxelise_inside(target.inside, lo - 2 * dx, hi + 2 * dx, dx / 2, 3)
    regions = validator._part_regions(target, grid, dx)
    assert len(regions) == 5 and int(np.sum(regions, axis=0).max()) == 1  # disjoint
    pts = lattice(lo - dx, hi + dx, dx)
    pts = pts[target.inside(pts)]
    palm = np.min([capsule_distance(pts, a, b, r) for a, b, r in target.segments[:2]], axis=0) <= 0
    beyond = np.min([capsule_distance(pts, a, b, r) for a, b, r in target.fingers()], axis=0) < \
        np.min([capsule_distance(pts, a, b, r) for a, b, r in target.segments[:2]], axis=0)
    kernel = make_kernel(case["sph"]["density_kernel"], case["sph"]["support_factor"] * dx, 3)
    full = validator.shape_metrics(_lattice_state(pts, dx, 1.0), dx, kernel)
    only_palm = validator.shape_metrics(_lattice_state(pts[palm & ~beyond], dx, 1.0), dx, kernel)
    assert min(full["parts"]) >= 0.75 and max(only_palm["parts"]) < 0.3


def test_a_shape_held_by_compression_fails_the_density_gate():
    """The colour weight V = m / rho fills a voxel with compressed fluid as with fluid at rest: the target's
    lattice at 1.6 rho0 keeps most of its IoU, and density_inside_mean sees it (gate 1 / the IoU gate)."""
    from reference.smoothing_kernels import make_kernel
    from skelsph.build import lattice
    from skelsph.run import make_validator

    case = load_case("sphere_keyframe_2d", tier="coarse")
    dx = case["sph"]["spacing"]
    validator = make_validator(case)
    target = validator._target(None)
    lo, hi = target.bounds()
    pts = lattice(lo - dx, hi + dx, dx)
    pts = pts[target.inside(pts)]
    kernel = make_kernel(case["sph"]["density_kernel"], case["sph"]["support_factor"] * dx, 2)
    rho0 = case["fluid"]["rest_density"]
    gate = case["validation"]["tolerances"]["density_inside_mean"]["max"]
    rest = validator.shape_metrics(_lattice_state(pts, dx, rho0), dx, kernel)
    squeezed = _lattice_state(pts, dx, rho0)
    squeezed.density[:] = 1.6 * rho0
    packed = validator.shape_metrics(squeezed, dx, kernel)
    assert rest["density_inside_mean"] == pytest.approx(1.0) and rest["density_inside_mean"] <= gate
    assert packed["iou"] > rest["iou"] - 0.1 and packed["density_inside_mean"] > gate  # 1/1.6 of the volume, -0.07 IoU


def test_every_metric_of_every_validator_has_a_unit_and_a_meaning():
    """metrics.json describes each metric (unit, meaning, the gate in words) from the glossary: no
    validator may report a metric the glossary does not know."""
    from skelsph.validators.glossary import describe, gate_text

    missing = [(v.name, m) for v in VALIDATORS.values() for m in v.metrics if describe(m) is None]
    assert not missing, missing
    assert gate_text(None) == "reported, not gated"
    assert gate_text({"min": 0.9, "max": None, "invariant": False}) == ">= 0.9"
    assert gate_text({"min": None, "max": 0.0, "invariant": True}).startswith("<= 0 (an invariant")


@pytest.mark.parametrize("dim", [2, 3])
def test_a_checkerboard_pressure_exerts_no_force_and_the_interpolant_removes_it(dim):
    """Why hydrostatic_exact reports the pressure's interpolant beside the particle values: on the lattice
    the checkerboard (-1)^(i+j+k) has no SPH gradient (sum_j grad W_ij (-1)^(parity of j) = 0), so an
    incompressible solver's pressure may carry it unseen. The particle metric sees all of it; the
    interpolant (Shepard-normalised, the density kernel) a small fraction, and a smooth field is kept."""
    from reference.smoothing_kernels import lattice_neighbours, make_kernel
    from skelsph.build import lattice
    from skelsph.validators.hydrostatic import interpolate_fluid

    dx = 0.02
    kernel = make_kernel("wendland_c2", (4.0 if dim == 2 else 3.0) * dx, dim)
    x_ij, _, grad = lattice_neighbours(kernel, dx, dim)
    parity = (-1.0) ** np.round(x_ij / dx).sum(axis=1)
    assert np.abs(grad.T @ parity).max() < 1e-9 * np.abs(grad).sum()  # no force from the checkerboard
    assert np.abs(grad.T @ x_ij[:, -1]).max() > 1.0  # while a linear field has its gradient
    pts = lattice([0.0] * dim, [0.4] * dim, dx)
    idx = np.round(pts / dx - 0.5).astype(int).sum(axis=1)
    smooth = 1.0 - pts[:, -1]
    board = 0.05 * (-1.0) ** idx
    state = _lattice_state(pts, dx, 1000.0)
    inner = np.all((pts > 0.1) & (pts < 0.3), axis=1)  # beyond a support of every edge
    got = interpolate_fluid(state, smooth + board, kernel)
    assert np.abs(got - smooth)[inner].max() < 0.02 * 0.05  # 98 % of the checkerboard gone (measured: 99.5 % in 2D, 99.0 % in 3D)
    assert np.abs(interpolate_fluid(state, smooth, kernel) - smooth)[inner].max() < 1e-9  # a linear field kept
