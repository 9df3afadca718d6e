"""The numba variant against the reference, its oracle: the same neighbour set, one step to rtol 1e-10,
200 steps within a stated tolerance, the case's validation metrics still passing, and clear refusals of
effects it lacks (or a recorded fallback when asked)."""

import numpy as np
import pytest

from reference.build import build
from reference.case import load_case
from reference.neighbours import find_pairs
from reference.params import CaseError
from reference.run import run_case
from variants.numba.neighbours import find_neighbours

ONE_STEP_RTOL = 1e-10
# 200 steps: round-off (1e-16 a step) grows through the dynamics; the dam break's impact amplifies it most
MANY_STEPS_RTOL = 1e-8
# fastmath may reassociate sums and approximate reciprocals: a looser, stated contract (measured on the
# canonical cases: 4e-15 one step, 2e-13 after 200 steps, the same order as the float64 variant)
FASTMATH_ONE_STEP_RTOL = 1e-8
FASTMATH_MANY_STEPS_RTOL = 1e-6

# canonical cases, and the eulerian channel flows for the viscous no-slip wall path
CASES = ["free_fall", "hydrostatic_column_2d", "hydrostatic_column_3d", "dam_break_2d", "dam_break_3d",
         "poiseuille_2d", "couette_2d"]


def _rel(a, b):
    scale = np.abs(a).max()
    return float(np.abs(a - b).max() / scale) if scale > 0 else float(np.abs(a - b).max())


def _compare(ref, var, rtol):
    for name in ("position", "velocity", "density"):
        a, b = getattr(ref.state, name), getattr(var.state, name)
        assert _rel(a, b) <= rtol, (name, _rel(a, b))
    # p = c^2 (rho - rho0) cancels: a density equal to rtol gives a pressure equal to rtol rho0 c^2
    eos = ref.settings.eos
    scale = max(np.abs(ref.state.pressure).max(), eos.rest_density * eos.sound_speed**2)
    assert np.abs(ref.state.pressure - var.state.pressure).max() <= rtol * scale
    assert ref.state.time == pytest.approx(var.state.time, rel=rtol)


@pytest.mark.parametrize("dim,periodic", [(2, None), (3, None), (2, [1.0, 0.0]), (3, [1.0, 0.0, 0.3]), (2, [0.1, 1.0])])
def test_cell_list_finds_the_reference_pairs(dim, periodic):
    rng = np.random.default_rng(dim)
    n = 2000
    x = rng.uniform(0.0, 1.0, (n, dim))
    lengths = None if periodic is None else np.array(periodic)
    if lengths is not None:
        for k in range(dim):
            if lengths[k] > 0:
                x[:, k] = rng.uniform(0.0, lengths[k], n)
    h = 0.07 if dim == 2 else 0.15
    active = rng.uniform(size=n) > 0.3
    lower = None if lengths is None else np.zeros(dim)
    ref = find_pairs(x, h, lengths, lower, active)
    csr = find_neighbours(x, h, lengths, lower, active)
    got = csr.to_pairs()
    assert len(got.i) == len(ref.i)
    a, b = np.lexsort((ref.j, ref.i)), np.lexsort((got.j, got.i))
    assert np.array_equal(ref.i[a], got.i[b]) and np.array_equal(ref.j[a], got.j[b])
    assert np.allclose(ref.r_ij[a], got.r_ij[b], rtol=0, atol=1e-15)
    assert np.all(np.diff(csr.offsets) >= 0)


@pytest.mark.parametrize("name", CASES)
def test_one_step_matches_the_reference(name):
    case = load_case(name, tier="coarse")
    ref, var = build(case), build(case, "numba")
    assert set(var.implementations.values()) <= {"numba", "shared (no neighbour sums)"}
    for _ in range(2):  # the first step, and one with the state the first produced
        ref.step(case["time"]["end"])
        var.step(case["time"]["end"])
        _compare(ref, var, ONE_STEP_RTOL)


@pytest.mark.parametrize("name", ["hydrostatic_column_2d", "dam_break_3d", "couette_2d"])
def test_fastmath_variant_one_and_200_steps(name):
    """numba_fastmath: a separate, labelled variant, held to its own looser tolerances."""
    case = load_case(name, tier="coarse")
    ref, var = build(case), build(case, "numba_fastmath")
    import variants.numba_fastmath.jit as fast_jit

    assert fast_jit.FLAGS["fastmath"] and var.context_class.__module__ == "variants.numba_fastmath.context"
    ref.step(case["time"]["end"])
    var.step(case["time"]["end"])
    _compare(ref, var, FASTMATH_ONE_STEP_RTOL)
    for _ in range(199):
        ref.step(case["time"]["end"])
        var.step(case["time"]["end"])
    _compare(ref, var, FASTMATH_MANY_STEPS_RTOL)


@pytest.mark.parametrize("name", ["hydrostatic_column_2d", "dam_break_2d", "dam_break_3d", "poiseuille_2d"])
def test_200_steps_stay_with_the_reference(name):
    case = load_case(name, tier="coarse")
    ref, var = build(case), build(case, "numba")
    for _ in range(200):
        ref.step(case["time"]["end"])
        var.step(case["time"]["end"])
    _compare(ref, var, MANY_STEPS_RTOL)


def test_a_missing_effect_is_refused_or_falls_back_when_asked():
    case = load_case("sphere_keyframe_2d", tier="coarse")
    with pytest.raises(CaseError, match="skeletal_control.*--fallback"):
        build(case, "numba")
    sim = build(case, "numba", fallback=True)
    assert sim.implementations["skeletal_control"] == "reference"
    assert sim.implementations["pressure_monaghan1992"] == "numba"
    ref = build(case)
    ref.step(case["time"]["end"])
    sim.step(case["time"]["end"])
    _compare(ref, sim, ONE_STEP_RTOL)


def test_unknown_variant_is_refused():
    with pytest.raises(CaseError, match="unknown variant"):
        build(load_case("free_fall"), "numba_float16")


@pytest.mark.slow
@pytest.mark.parametrize("name", ["hydrostatic_column_2d", "dam_break_2d"])
def test_validation_passes_with_numba(tmp_path, name):
    case = load_case(name, tier="coarse")
    result = run_case(case, tmp_path / name, variant="numba", frames=False, progress=False)
    failed = {k: v["value"] for k, v in result["metrics"].items() if v["passed"] is False}
    assert not failed and result["passed"]
    assert result["variant"] == "numba" and result["implementations"]["pressure_monaghan1992"] == "numba"


def test_verlet_lists_equal_a_fresh_search_as_particles_move():
    from variants.numba.neighbours import VerletLists

    rng = np.random.default_rng(3)
    x = rng.uniform(0.0, 1.0, (3000, 2))
    lengths, lower, h = np.array([1.0, 0.0]), np.zeros(2), 0.05
    lists = VerletLists(skin=0.2)
    for step in range(12):
        x = x + rng.uniform(-1, 1, x.shape) * 0.02 * h  # ~0.02 h a step: a rebuild every few steps
        x[:, 0] %= 1.0
        got = lists.find(x, h, lengths, lower, None).to_pairs()
        ref = find_pairs(x, h, lengths, lower, None)
        assert set(zip(got.i.tolist(), got.j.tolist())) == set(zip(ref.i.tolist(), ref.j.tolist())), step
    assert 1 < lists.builds < 12
