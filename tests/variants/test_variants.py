"""The numba variant against the reference, its oracle: the same neighbour set, one step to rtol 1e-10,
200 steps within a stated tolerance, the case's validation metrics still passing, and clear refusals of
effects it lacks (or a recorded fallback when asked)."""

import copy
from types import SimpleNamespace

import numpy as np
import pytest

from skelsph.build import build
from skelsph.case import load_case
from reference.neighbours import find_pairs
from skelsph.schema import CaseError
from variants.numba.neighbours import find_neighbours

ONE_STEP_RTOL = 1e-10
# 200 steps: round-off (1e-16 a step) grows through the dynamics; the dam break's impact amplifies it most
MANY_STEPS_RTOL = 1e-8
# fastmath may reassociate sums and approximate reciprocals: a looser, stated contract (measured on the
# canonical cases: 4e-15 one step, 2e-13 after 200 steps, the same order as the float64 variant)
FASTMATH_ONE_STEP_RTOL = 1e-8
FASTMATH_MANY_STEPS_RTOL = 1e-6
# float32 neighbour search and lists (float64 sums): positions rounded to float32 move each r_ij by
# ~1e-7 of the domain; measured on the canonical cases 4e-7 one step, 1.2e-5 after 200 steps
FLOAT32_ONE_STEP_RTOL = 1e-5
FLOAT32_MANY_STEPS_RTOL = 1e-4

# canonical cases, and the eulerian channel flows for the viscous no-slip wall path
CASES = ["free_fall", "hydrostatic_column_2d", "hydrostatic_column_3d", "dam_break_2d", "dam_break_3d",
         "poiseuille_2d", "couette_2d", "taylor_green_2d"]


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


def _scattered(dim, periodic, seed, n=2000):
    """n random points in the unit box (periodic axes: in [0, L)), their periods, support and activity."""
    rng = np.random.default_rng(seed)
    x = rng.uniform(0.0, 1.0, (n, dim))
    lengths = None if periodic is None else np.array(periodic)
    if lengths is not None:
        for k in range(dim):
            if lengths[k] > 0:
                x[:, k] = rng.uniform(0.0, lengths[k], n)
    h = 0.07 if dim == 2 else 0.15
    active = rng.uniform(size=n) > 0.3
    lower = None if lengths is None else np.zeros(dim)
    return x, lengths, lower, h, active


@pytest.mark.parametrize("dim,periodic", [(2, None), (3, None), (2, [1.0, 0.0]), (3, [1.0, 0.0, 0.3]), (2, [0.1, 1.0])])
def test_cell_list_finds_the_reference_pairs(dim, periodic):
    x, lengths, lower, h, active = _scattered(dim, periodic, dim)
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


_REFERENCE_RUNS: dict = {}


def _reference_run(name):
    """The reference's states after 1 and 200 steps of ``name`` (coarse), made once per test process and
    shared by the tests of that case (their xdist group keeps them in one process)."""
    if name not in _REFERENCE_RUNS:
        case = load_case(name, tier="coarse")
        ref = build(case)
        snapshots = []
        for k in range(200):
            ref.step(case["time"]["end"])
            if k in (0, 199):
                snapshots.append(SimpleNamespace(state=copy.deepcopy(ref.state), settings=ref.settings))
        _REFERENCE_RUNS[name] = snapshots
    return _REFERENCE_RUNS[name]


def _sharing_the_reference(*names):
    return [pytest.param(*n, marks=pytest.mark.xdist_group(f"reference_200_{n[0]}")) for n in names]


@pytest.mark.slow(seconds=70)  # the variant's compilation
@pytest.mark.parametrize("name,variant", _sharing_the_reference(("dam_break_3d", "numba_fastmath"),
                                                                ("hydrostatic_column_2d", "numba_float32")))
def test_labelled_variants_one_and_200_steps(name, variant):
    """numba_fastmath and numba_float32: separate, labelled variants, held to their own tolerances. Each
    runs one case (3D and 2D between them): a run's cost is the variant's compilation for that dimension,
    and the loops are the same source in both dimensions."""
    import importlib

    one, many = {"numba_fastmath": (FASTMATH_ONE_STEP_RTOL, FASTMATH_MANY_STEPS_RTOL),
                 "numba_float32": (FLOAT32_ONE_STEP_RTOL, FLOAT32_MANY_STEPS_RTOL)}[variant]
    case = load_case(name, tier="coarse")
    first, last = _reference_run(name)
    var = build(case, variant)
    jit = importlib.import_module(f"variants.{variant}.jit")
    assert var.context_class.__module__ == f"variants.{variant}.context"
    assert jit.FLAGS["fastmath"] == (variant == "numba_fastmath")
    assert jit.REAL == (np.float32 if variant == "numba_float32" else np.float64)
    var.step(case["time"]["end"])
    if variant == "numba_float32":
        assert var.context_class.verlet.built_at.dtype == np.float32  # the positions the loops read
    _compare(first, var, one)
    for _ in range(199):
        var.step(case["time"]["end"])
    _compare(last, var, many)


@pytest.mark.slow
@pytest.mark.parametrize("name", _sharing_the_reference(("hydrostatic_column_2d",), ("dam_break_2d",),
                                                        ("dam_break_3d",), ("poiseuille_2d",)))
def test_200_steps_stay_with_the_reference(name):
    case = load_case(name, tier="coarse")
    var = build(case, "numba")
    for _ in range(200):
        var.step(case["time"]["end"])
    _compare(_reference_run(name)[1], var, MANY_STEPS_RTOL)


def test_a_missing_effect_is_refused_or_falls_back_when_asked():
    case = load_case("diffusion_2d", tier="coarse")
    with pytest.raises(CaseError, match="heat_conduction_cleary1999.*--fallback"):
        build(case, "numba")
    sim = build(case, "numba", fallback=True)
    assert sim.implementations["heat_conduction_cleary1999"] == "reference"
    ref = build(case)
    ref.step(case["time"]["end"])
    sim.step(case["time"]["end"])
    _compare(ref, sim, ONE_STEP_RTOL)


def test_unknown_variant_is_refused():
    with pytest.raises(CaseError, match="unknown variant"):
        build(load_case("free_fall"), "numba_float16")


@pytest.mark.parametrize("capacity", [4, 30, 400])
@pytest.mark.parametrize("dim,periodic,outside", [(2, None, 0), (3, None, 0), (2, [1.0, 0.0], 0), (3, [1.0, 0.0, 0.3], 0),
                                                  (2, [0.1, 1.0], 0), (3, [0.0, 1.0, 0.0], 0), (3, [0.0, 1.0, 0.0], 5)])
def test_buffered_search_finds_the_reference_pairs(dim, periodic, outside, capacity):
    """The rebuild path of the Verlet lists (j only, rows of ``capacity`` slots; a row that does not fit
    falls back to counting first): the reference's pairs, each row in the order of the exact search, with
    periodic axes of 1 to 14 cells (axis 0 wrapping cell by cell; the images fixed per neighbour cell,
    or per pair where the axis has fewer than 3 cells or ``outside`` particles lie beyond the box) and
    inactive particles."""
    x, lengths, lower, h, active = _scattered(dim, periodic, 10 * dim + capacity)
    if lengths is not None:
        k = int(np.flatnonzero(lengths)[0])
        x[:outside, k] = -0.01 * lengths[k]  # not wrapped into the box: the per-pair image
    exact = find_neighbours(x, h, lengths, lower, active)
    got = find_neighbours(x, h, lengths, lower, active, offsets_too=False, capacity=capacity)
    assert np.array_equal(exact.offsets, got.offsets) and np.array_equal(exact.j, got.j)
    ref = find_pairs(x, h, lengths, lower, active)
    assert set(zip(ref.i.tolist(), ref.j.tolist())) == set(zip(got.to_pairs().i.tolist(), got.j.tolist()))


@pytest.mark.parametrize("periodic", [None, [0.0, 0.0, 0.6]])
def test_buffered_search_on_a_lattice_at_the_cells_faces(periodic):
    """A lattice whose support is exactly 2 spacings, so that particles sit on cell faces and pairs at
    exactly the support: the cells the buffered search skips (those whose box lies a support away) lose
    no pair (the float32 lists: test_labelled_variants_one_and_200_steps, from a lattice too)."""
    dx = 0.05
    g = np.arange(12) * dx
    x = np.stack([a.ravel() for a in np.meshgrid(g, g, g, indexing="ij")], axis=1)
    lengths = None if periodic is None else np.array(periodic)
    lower = None if periodic is None else np.zeros(3)
    active = np.ones(len(x), bool)
    active[::7] = False
    exact = find_neighbours(x, 2 * dx, lengths, lower, active)
    got = find_neighbours(x, 2 * dx, lengths, lower, active, offsets_too=False, capacity=400)
    assert np.array_equal(exact.offsets, got.offsets) and np.array_equal(exact.j, got.j)
    ref = find_pairs(x, 2 * dx, lengths, lower, active)
    assert set(zip(ref.i.tolist(), ref.j.tolist())) == set(zip(got.to_pairs().i.tolist(), got.j.tolist()))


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


def test_verlet_lists_drop_a_skin_that_lasts_one_step_and_take_it_back_when_the_steps_shrink():
    """Steps of 0.3 h (DFSPH's CFL steps) outrun a skin of 0.15 h: after one one-step list the lists have
    no skin (fewer candidates, rebuilt every step); steps of 0.01 h bring the skin back, and the lists
    last. Every step's pairs are a fresh search's."""
    from variants.numba.neighbours import VerletLists

    rng = np.random.default_rng(5)
    x = rng.uniform(0.0, 1.0, (3000, 2))
    lengths, lower, h = np.array([1.0, 0.0]), np.zeros(2), 0.05
    lists = VerletLists(skin=0.15)
    skins, candidates = [], []
    for step in range(24):
        size = 0.3 if step < 12 else 0.01
        x = x + rng.uniform(-1, 1, x.shape) * size * h / np.sqrt(2)
        x[:, 0] %= 1.0
        got = lists.find(x, h, lengths, lower, None).to_pairs()
        ref = find_pairs(x, h, lengths, lower, None)
        assert set(zip(got.i.tolist(), got.j.tolist())) == set(zip(ref.i.tolist(), ref.j.tolist())), step
        skins.append(lists.current_skin)
        candidates.append(len(lists.candidates.j))
    assert skins[0] == 0.15 and set(skins[2:12]) == {0.0}  # the first one-step list, then none
    assert candidates[5] < 0.8 * candidates[0]  # (1.15)^2 = 1.32 times the candidates with the skin
    assert skins[-1] == 0.15 and lists.builds < 12 + 1 + 6  # back, and lasting several steps


@pytest.mark.parametrize("name,kernel", [("dam_break_2d", "viscosity"), ("dam_break_3d", "viscosity"),
                                         ("poiseuille_2d", "poly6")])
def test_mueller_viscosity_twin_matches_the_reference(name, kernel):
    """viscosity_mueller2003 (no canonical case declares it): the compiled twin's acceleration on a moving
    state, walls included (no-slip in poiseuille_2d), against the reference effect's, to rtol 1e-10."""
    from reference.simulation import SimulationInfo
    from reference.context import StepContext
    from reference.effects.viscosity_mueller2003 import ViscosityMueller2003
    from variants.numba import COMPILED, NumbaStepContext, adapt

    case = load_case(name, tier="coarse")
    sim = build(case)
    for _ in range(20):
        sim.step(case["time"]["end"])
    info = SimulationInfo(dim=case.dim, rest_density=case["fluid"]["rest_density"],
                          support_radius=sim.settings.support_radius, spacing=sim.spacing)
    params = {"kinematic_viscosity": 1e-3, "kernel": kernel}
    ref_effect = ViscosityMueller2003(params, info)
    (twin,), impl = adapt([COMPILED["viscosity_mueller2003"](params, info)], info, fallback=False)
    assert impl == {"viscosity_mueller2003": "numba"}
    a_ref = ref_effect.acceleration(StepContext(sim.state, sim.settings))
    a_var = twin.acceleration(NumbaStepContext(sim.state, sim.settings))
    assert np.abs(a_ref).max() > 0
    assert _rel(a_ref, a_var) <= ONE_STEP_RTOL


@pytest.mark.parametrize("name,effect", [
    ("droplet_oscillation_2d", "surface_tension_mueller2003"), ("isolated_particles_2d", "surface_tension_mueller2003"),
    ("sphere_keyframe_2d", "skeletal_control"), ("letters_path_2d", "skeletal_control"),
    ("strong_control_2d", "skeletal_control")])
def test_compiled_effect_cases_match_the_reference(name, effect):
    """surface_tension_mueller2003 through the compiled colour field; skeletal_control compiled (pair
    search, coverage, forces, control-velocity limit; keyframes and scripted paths): one step and 50
    steps against the reference."""
    case = load_case(name, tier="coarse")
    ref, var = build(case), build(case, "numba")
    assert var.implementations[effect].startswith("numba")  # surface tension: numba colour field + reference force
    ref.step(case["time"]["end"])
    var.step(case["time"]["end"])
    _compare(ref, var, ONE_STEP_RTOL)
    for _ in range(49):
        ref.step(case["time"]["end"])
        var.step(case["time"]["end"])
    _compare(ref, var, MANY_STEPS_RTOL)
    assert var.stats.limit_counts == ref.stats.limit_counts


DIFFUSION = {"sph.density_diffusion": 0.1}  # delta-SPH, as dam_break_obstacle_3d


@pytest.mark.parametrize("name", ["hand_liquid_3d", "sphere_keyframe_2d", "free_fall"])
def test_symmetric_summation_density_equals_the_full_rows(name):
    """The summation density over the half lists (each pair once; walls gain their fluid neighbours'
    terms) equals summation_density's full rows on every particle, walls included, to rounding."""
    import numba

    from variants.numba import NumbaStepContext
    from variants.numba.context import summation_density, summation_density_symmetric
    from variants.numba.kernels import kernel_args

    case = load_case(name, tier="coarse")
    sim = build(case, "numba", fallback=True)
    for _ in range(20):
        sim.step(case["time"]["end"])
    assert sim.settings.density_form == "summation"
    ctx = NumbaStepContext(sim.state, sim.settings)
    rho = ctx.density  # before the walls' Adami values replace theirs: compare the raw sums
    lists = ctx.lists
    full = summation_density(lists.args, sim.state.mass, kernel_args(ctx.density_kernel))
    half = summation_density_symmetric(lists.half_args, ctx.fluid_rows, sim.state.mass,
                                       kernel_args(ctx.density_kernel), numba.get_num_threads())
    assert _rel(full, half) <= 1e-13, _rel(full, half)
    assert np.allclose(rho[sim.state.fluid], full[sim.state.fluid], rtol=1e-13, atol=0)


@pytest.mark.parametrize("name", ["hand_liquid_3d_paper", "droplet_oscillation_2d"])
def test_symmetric_colour_field_equals_the_full_rows(name):
    """The colour field (c, n, lap c) over the half lists equals colour_sums' full rows on every particle,
    walls included (the liquid hand's floor), to rounding."""
    import numba

    from variants.numba import NumbaStepContext
    from variants.numba.context import colour_sums, colour_sums_symmetric
    from variants.numba.kernels import kernel_args, laplacian_args

    case = load_case(name, tier="coarse")
    sim = build(case, "numba", fallback=True)
    for _ in range(20):
        sim.step(case["time"]["end"])
    ctx = NumbaStepContext(sim.state, sim.settings)
    st, kernel = sim.state, sim.settings.colour_kernel
    volume = st.mass / ctx.density
    args = (st.fluid, volume, kernel_args(kernel), *laplacian_args(kernel)[:2], kernel.dim)
    full = colour_sums(ctx.lists.args, *args)
    half = colour_sums_symmetric(ctx.lists.half_args, ctx.fluid_rows, *args, numba.get_num_threads())
    for a, b in zip(full, half):
        assert np.abs(a).max() > 0
        assert _rel(a, b) <= 1e-12, _rel(a, b)


@pytest.mark.parametrize("name", ["sphere_keyframe_2d", "sphere_keyframe_3d_paper", "poiseuille_2d"])
def test_symmetric_loops_equal_their_full_row_loops(name):
    """A pressure effect without the artificial viscosity, the Morris and the Müller viscosities over the
    half lists (each pair once, both particles' terms) give what their full-row loops give, to rounding,
    on a moving state (walls and their no-slip velocities in poiseuille_2d, a periodic axis too)."""
    from variants.numba import NumbaStepContext

    case = load_case(name, tier="coarse")
    sim = build(case, "numba", fallback=True)
    for _ in range(30):
        sim.step(case["time"]["end"])
    symmetric = [e for e in sim.effects if hasattr(e, "symmetric")]
    assert {e.name.split("_")[0] for e in symmetric} >= {"pressure", "viscosity"}
    ctx = NumbaStepContext(sim.state, sim.settings)
    halves = [e.acceleration(ctx) for e in symmetric]
    for e in symmetric:
        e.symmetric = False
    ctx = NumbaStepContext(sim.state, sim.settings)
    full = [e.acceleration(ctx) for e in symmetric]
    for e, a, b in zip(symmetric, halves, full):
        assert np.abs(b).max() > 0, e.name
        assert _rel(b, a) <= 1e-12, (e.name, _rel(b, a))


@pytest.mark.parametrize("name,overrides", [("dam_break_2d", {}), ("dam_break_3d", {}), ("dam_break_2d", DIFFUSION),
                                            ("dam_break_3d", DIFFUSION)])
def test_fused_pressure_and_viscosity_equal_their_separate_loops(name, overrides):
    """The one-pass pressure + artificial viscosity loop over the half lists (each pair once, both
    particles' terms) gives each effect's acceleration as its own full-row loop does, to rounding (the
    terms are summed in another order), on a moving state with walls; and the continuity density rate
    from the gradient factors that pass stored (with the density diffusion in the same pass, where the
    case has it) equals the full-row density rate (and the full-row diffusion loop)."""
    from variants.numba import NumbaStepContext

    case = load_case(name, tier="coarse", overrides=overrides)
    sim = build(case, "numba")
    for _ in range(30):
        sim.step(case["time"]["end"])
    pressure = next(e for e in sim.effects if e.name.startswith("pressure"))
    viscosity = next(e for e in sim.effects if e.name.startswith("artificial_viscosity"))
    assert pressure.pair_pass is viscosity.pair_pass is not None
    assert (pressure.pair_pass.pressure, pressure.pair_pass.viscosity) == (pressure, viscosity)
    ctx = NumbaStepContext(sim.state, sim.settings)
    fused = (pressure.acceleration(ctx), viscosity.acceleration(ctx), ctx.density_rate)
    assert hasattr(ctx, "_stored_gradients")  # the density rate came from the stored gradient factors
    pressure.symmetric = viscosity.symmetric = False  # their full-row loops
    ctx = NumbaStepContext(sim.state, sim.settings)
    separate = (pressure.acceleration(ctx), viscosity.acceleration(ctx), ctx.density_rate)
    assert not hasattr(ctx, "_stored_gradients")
    assert np.abs(separate[1]).max() > 0
    for a, b in zip(fused, separate):
        assert _rel(b, a) <= 1e-13, _rel(b, a)


@pytest.mark.parametrize("name,viscosity", [("poiseuille_2d", "viscosity_morris1997"),
                                            ("sphere_keyframe_3d", "viscosity_morris1997"),
                                            ("taylor_green_2d", "viscosity_morris1997"),
                                            ("sphere_keyframe_2d_paper", "viscosity_mueller2003"),
                                            ("hand_liquid_3d_paper", "viscosity_mueller2003")])
def test_morris_in_the_pressure_pass_equals_its_own_loop(name, viscosity):
    """The Morris viscosity summed in the pressure effect's half-list pass (walls and their no-slip
    velocities in poiseuille_2d, 3D in sphere_keyframe_3d, periodic axes in taylor_green_2d) gives, bit for
    bit, what its own half-list loop gives, and leaves the pressure's acceleration unchanged; so does
    Müller's Laplacian viscosity in the same slot (the paper's configurations: 2D with the paper's viscosity
    kernel, and 3D with walls and the poly6 kernel, whose Laplacian depends on the dimension)."""
    from variants.numba import NumbaStepContext
    from variants.numba.pair_pass import PairPass

    overrides = {"effects.viscosity_mueller2003.kernel": "poly6"} if name == "hand_liquid_3d_paper" else {}
    case = load_case(name, tier="coarse", overrides=overrides)
    sim = build(case, "numba", fallback=True)
    for _ in range(30):
        sim.step(case["time"]["end"])
    pressure = next(e for e in sim.effects if e.name.startswith("pressure"))
    morris = sim.effect(viscosity)
    shared = pressure.pair_pass
    assert shared is morris.pair_pass and (shared.pressure, shared.laplace) == (pressure, morris)
    ctx = NumbaStepContext(sim.state, sim.settings)
    fused = (morris.acceleration(ctx), pressure.acceleration(ctx))  # Morris first: either may start the pass
    pressure.pair_pass, morris.pair_pass = PairPass(pressure=pressure), PairPass(laplace=morris)  # one pass each
    ctx = NumbaStepContext(sim.state, sim.settings)
    separate = (morris.acceleration(ctx), pressure.acceleration(ctx))
    assert np.abs(separate[0]).max() > 0
    for a, b in zip(fused, separate):
        assert np.array_equal(a, b)


WHOLE_CASE_TESTED = [  # the cases tests/skelsph runs whole with the compiled variant, besides CASES above
    "sphere_keyframe_3d", "hand_smoke_3d", "hand_liquid_3d", "stiff_column_2d", "violent_dam_break_2d",
    "viscous_slump_2d", "gas_box_2d", "coincident_particles_2d", "long_hydrostatic_column_2d", "diffusion_2d",
    "taylor_green_2d", "taylor_green_plain_2d"]


PAPER_CONFIGURATIONS = ["sphere_keyframe_2d_paper", "hand_liquid_3d_paper"]  # fitted weighting, Müller's SPH


HYDROSTATIC_DIFFUSION = {**DIFFUSION, "sph.density_diffusion_form": "fourtakas2019"}


@pytest.mark.parametrize("name,overrides", [("dam_break_2d", DIFFUSION), ("dam_break_3d", DIFFUSION),
                                            ("dam_break_2d", HYDROSTATIC_DIFFUSION),
                                            ("hydrostatic_column_2d", HYDROSTATIC_DIFFUSION)])
def test_density_diffusion_in_the_fused_pass_matches_the_reference(name, overrides):
    """delta-SPH's diffusion, plain or with the hydrostatic correction, added by the half-list density
    pass (dam_break_obstacle_3d's path) or the full-row one (the column's), agrees with the reference's
    full-pair form: one step to rtol 1e-10, ten to 1e-8."""
    case = load_case(name, tier="coarse", overrides=overrides)
    ref, var = build(case), build(case, "numba")
    for k in range(10):
        ref.step(case["time"]["end"])
        var.step(case["time"]["end"])
        if k == 0:
            _compare(ref, var, ONE_STEP_RTOL)
    _compare(ref, var, MANY_STEPS_RTOL)


@pytest.mark.parametrize("name", WHOLE_CASE_TESTED + PAPER_CONFIGURATIONS)
def test_short_runs_of_the_whole_case_tests_match_the_reference(name):
    """Ten steps of each case that the validation tests run whole with numba (effects it lacks run the
    reference's code there and here) agree with the reference: one step to rtol 1e-10, ten to 1e-8."""
    case = load_case(name, tier="coarse")
    ref, var = build(case), build(case, "numba", fallback=True)
    assert var.context_class is not ref.context_class  # the compiled lists and shared quantities, at least
    ref.step(case["time"]["end"])
    var.step(case["time"]["end"])
    _compare(ref, var, ONE_STEP_RTOL)
    for _ in range(9):
        ref.step(case["time"]["end"])
        var.step(case["time"]["end"])
    _compare(ref, var, MANY_STEPS_RTOL)
    assert var.stats.limit_counts == ref.stats.limit_counts


@pytest.mark.parametrize("density_kernel,force_kernel", [("cubic_spline", "cubic_spline"), ("poly6", "spiky"),
                                                         ("poly6", "cubic_spline")])
@pytest.mark.parametrize("name", ["dam_break_2d", "dam_break_3d"])
def test_other_kernels_match_the_reference(name, density_kernel, force_kernel):
    """The compiled kernels besides Wendland C2 (the sweeps and the peer benchmark use them): density and
    pairwise forces with cubic spline, and Müller's poly6 density with spiky or cubic-spline gradients,
    two steps to rtol 1e-10."""
    case = load_case(name, tier="coarse", overrides={
        "sph.density_kernel": density_kernel, "effects.pressure_monaghan1992.kernel": force_kernel,
        "effects.artificial_viscosity_monaghan1992.kernel": force_kernel, "time.end": 0.01})
    ref, var = build(case), build(case, "numba")
    for _ in range(2):
        ref.step(case["time"]["end"])
        var.step(case["time"]["end"])
        _compare(ref, var, ONE_STEP_RTOL)


def test_labels_say_which_code_ran_each_effect():
    """An effect whose twin runs part of the reference's code inside a numba run says so."""
    sim = build(load_case("droplet_oscillation_2d", overrides={
        "effects.surface_tension_mueller2003.curvature": "mueller2003"}), "numba")
    assert sim.implementations["surface_tension_mueller2003"] == \
        "numba (colour field) + reference (force from the colour field)"
    geometric = build(load_case("droplet_oscillation_2d"), "numba")  # the case's normalised_normal curvature
    assert "geometric curvature" in geometric.implementations["surface_tension_mueller2003"]
    detail = build(load_case("sphere_keyframe_2d", overrides={"effects.skeletal_control.mode": "detail_preserving"}),
                   "numba")
    assert detail.implementations["skeletal_control"].startswith("numba (pair search) + reference")
    assert build(load_case("sphere_keyframe_2d"), "numba").implementations["skeletal_control"] == \
        "numba (coverage, attraction, velocity force, RBF field) + reference (shape force from the field)"
    field = load_case("sphere_keyframe_2d", overrides={"effects.skeletal_control.method": "distance_field",
                                                       "effects.skeletal_control.confinement_weight": 300.0})
    assert build(field, "numba").implementations["skeletal_control"] == \
        "numba (coverage, attraction, velocity force, RBF field) + reference (shape force from the field, confinement)"
    assert build(load_case("sphere_keyframe_2d_paper"), "numba").implementations["skeletal_control"] == "numba"


@pytest.mark.parametrize("name", ["hydrostatic_column_2d_dfsph", "dam_break_2d_dfsph"])
def test_dfsph_steps_match_the_reference(name):
    """The DFSPH solves (reference.steppers.dfsph) on the compiled operators (variants/numba/dfsph_operators.py): one step to
    rtol 1e-10, then 20 steps (each tens of Jacobi iterations, every one a function of the last) within
    the many-step tolerance, with the same iteration counts."""
    case = load_case(name, tier="coarse")
    ref, var = build(case), build(case, "numba")
    for steps, rtol in ((1, ONE_STEP_RTOL), (19, MANY_STEPS_RTOL)):
        for _ in range(steps):
            ref.step(case["time"]["end"])
            var.step(case["time"]["end"])
        for field, floor in (("position", 0.0), ("velocity", 1.0), ("density", 0.0), ("pressure", 1000.0)):
            # a column at rest moves by round-off (1e-17 m/s) in its first step: speeds are compared on the
            # scale of the flows (1 m/s; sqrt(g H) = 2.2 m/s), pressures on 1 kPa (rho0 g H = 4.9 kPa)
            a, b = getattr(ref.state, field), getattr(var.state, field)
            assert np.abs(a - b).max() <= rtol * max(np.abs(a).max(), floor), (field, steps)
        assert ref.pressure_solver.total_iterations == var.pressure_solver.total_iterations
        assert ref.pressure_solver.total_iterations_v == var.pressure_solver.total_iterations_v
    assert var.pressure_solver.total_iterations > 20  # the solves iterated


@pytest.mark.parametrize("dim,kernel", [(2, "wendland_c2"), (3, "poly6"), (3, "cubic_spline")])
def test_compiled_colour_image_equals_the_reference(dim, kernel):
    """The shape metrics' fluid image (variants.numba.voxels, visiting each particle's box of cells) is the
    reference's k-d tree image, cell for cell, with particles outside the grid and at its corners too."""
    from reference.control.voxels import colour_image, voxelise_inside
    from reference.smoothing_kernels import make_kernel
    from variants import get_variant

    rng = np.random.default_rng(dim)
    n, side = 3000, 0.1
    points = rng.uniform(-0.01, side + 0.01, (n, dim))
    dx = side / n ** (1 / dim)
    volumes = np.full(n, side**dim / n) * rng.uniform(0.5, 1.5, n)
    grid = voxelise_inside(lambda x: np.zeros(len(x), bool), np.zeros(dim), np.full(dim, side), 0.5 * dx, dim)
    w = make_kernel(kernel, 2 * dx, dim)
    expected = colour_image(points, volumes, grid, w)
    assert 0.3 < expected.mean() < 0.99  # a surface crosses the grid: cells on both sides of c = 1/2
    assert np.array_equal(get_variant("numba").colour_image(points, volumes, grid, w), expected)
    assert np.array_equal(get_variant("reference").colour_image(points, volumes, grid, w), expected)


def test_the_compiled_code_is_cached_in_the_user_cache_folder_only_for_skelsph():
    """numba's cache of variants/numba goes to the user's cache folder (a read-only install caches too),
    one folder per build (mode, threaded or plain), set only while skelsph's functions are decorated:
    numba's global setting is left as it was."""
    import os

    import numba
    import platformdirs

    from variants.numba import jit, neighbours
    from variants.numba_fastmath import jit as fast_jit

    root = os.environ.get("NUMBA_CACHE_DIR") or platformdirs.user_cache_dir("skelsph")
    assert jit.CACHE_DIR.is_relative_to(root) and jit.CACHE_DIR != fast_jit.CACHE_DIR
    assert jit.CACHE_DIR.name == f"float64-{'threaded' if jit.THREADED else 'serial'}"
    assert fast_jit.CACHE_DIR.name.startswith("fastmath-")
    assert neighbours._search._cache._cache_path.startswith(str(jit.CACHE_DIR))
    assert numba.config.CACHE_DIR == os.environ.get("NUMBA_CACHE_DIR", "")
