"""The StepContext builds shared quantities on first use, at most once, and only when an effect needs them."""

import numpy as np

from skelsph.build import build
from skelsph.case import load_case
from skelsph.schema import Case, thawed
from reference.integrate import evaluate_accelerations


def test_free_fall_runs_no_neighbour_search():
    sim = build(load_case("free_fall"))
    for _ in range(5):
        sim.step(1.0)
    assert sim.stats.force_evaluations >= 5
    assert sim.stats.neighbour_searches == 0
    _, ctx = evaluate_accelerations(sim, sim.state)
    assert ctx.computed == []


def test_case_without_surface_tension_never_builds_the_colour_field():
    sim = build(load_case("dam_break_2d"))
    _, ctx = evaluate_accelerations(sim, sim.state)
    assert "colour_field" not in ctx.computed
    assert ctx.computed.count("pairs") == 1 and ctx.computed.count("density") == 1
    for _ in range(3):
        sim.step(1.0)
    assert sim.stats.colour_field_builds == 0
    assert sim.stats.neighbour_searches == sim.stats.force_evaluations  # one search per evaluation


def test_each_shared_quantity_is_built_at_most_once_per_step():
    base = load_case("dam_break_2d", overrides={})
    data = thawed(base.data)  # a resolved case is read-only: a changed one is a new Case
    data["effects"].append({"type": "surface_tension_mueller2003", "surface_tension": 0.07, "threshold": 0.3,
                            "curvature": "mueller2003", "divergence": "tangential", "normalise_delta": False})
    sim = build(Case(base.name, base.file, base.tier, data))
    _, ctx = evaluate_accelerations(sim, sim.state)
    for name in set(ctx.computed):
        assert ctx.computed.count(name) == 1, name
    assert "colour_field" in ctx.computed


def test_symplectic_euler_matches_its_discrete_free_fall_solution():
    """v_n = v0 + n dt g, x_n = x0 + n dt v0 + dt^2 g n(n+1)/2 for symplectic Euler."""
    case = load_case("free_fall", overrides={"time.integrator": "symplectic_euler"})
    sim = build(case)
    x0, v0 = sim.state.position.copy(), sim.state.velocity.copy()
    dt, n = case["time"]["dt"], 200
    for _ in range(n):
        sim.step(1.0)
    g = np.array([0.0, -9.81])
    np.testing.assert_allclose(sim.state.velocity, v0 + n * dt * g, rtol=1e-12)
    np.testing.assert_allclose(sim.state.position, x0 + n * dt * v0 + dt**2 * g * n * (n + 1) / 2, rtol=1e-12)


def test_a_search_made_after_the_force_pass_is_counted():
    """Static particles with heat conduction: no force needs pairs, the scalar rate (after the force pass)
    does; each of three steps searches once, and the count covers the whole step."""
    sim = build(load_case("diffusion_2d"))
    for _ in range(3):
        sim.step(1.0)
    assert sim.stats.neighbour_searches == 3 == sim.stats.force_evaluations


def _noisy_lattice(seed=0):
    from reference.state import ParticleKind

    dx = 0.01
    g = (np.arange(20) + 0.5) * dx
    x = np.stack(np.meshgrid(g, g, indexing="ij"), axis=-1).reshape(-1, 2)
    from helpers import make_context

    ctx, _ = make_context(x, mass=np.full(len(x), 1000.0 * dx * dx), support=3 * dx, density_kernel="wendland_c2",
                          kind=np.full(len(x), ParticleKind.FLUID))
    rng = np.random.default_rng(seed)
    ctx.state.density[:] = 1000.0 * (1.0 + 0.01 * rng.standard_normal(len(x)))
    return ctx


def test_density_diffusion_conserves_mass_and_damps_density_noise():
    """Molteni & Colagrossi 2009: sum_i V_i D_i = 0 (the pair terms are antisymmetric) and the term moves
    each density toward its neighbours' (d/dt of the variance < 0); with its sign flipped it would grow."""
    ctx = _noisy_lattice()
    ctx.settings.density_diffusion = 0.1
    D = ctx.density_diffusion_rate
    rho = ctx.state.density
    V = ctx.state.mass / rho
    assert abs(np.sum(V * D)) <= 1e-9 * np.sum(V * np.abs(D))
    fluct = rho - rho.mean()
    assert np.sum(fluct * D) < 0.0  # the variance falls
    assert np.corrcoef(D, -fluct)[0, 1] > 0.5


def test_density_diffusion_is_zero_on_a_uniform_density_and_off_by_default():
    ctx = _noisy_lattice()
    ctx.state.density[:] = 1000.0
    ctx.settings.density_diffusion = 0.1
    assert np.abs(ctx.density_diffusion_rate).max() == 0.0
    ctx2 = _noisy_lattice()
    assert ctx2.settings.density_diffusion == 0.0


def test_the_hydrostatic_correction_leaves_a_column_at_rest_alone():
    """Fourtakas et al. 2019: on the linear hydrostatic density rho0 (1 + g (H - y) / c^2) of a column the
    corrected diffusion is 0 (its pair differences cancel the hydrostatic ones), where the plain form
    moves the densities of the rows near the top and the bottom (their neighbours lie on one side) and so
    diffuses the stratification away; on density noise the corrected form still damps the noise."""
    from reference.simulation import BodyAcceleration

    class Gravity:
        g = np.array([0.0, -9.81])

        @staticmethod
        def factor(time):
            return 1.0

    ctx = _noisy_lattice()
    c2 = float(ctx.eos.sound_speed) ** 2
    y = ctx.state.position[:, 1]
    ctx.state.density[:] = 1000.0 * (1.0 + 9.81 * (y.max() - y) / c2)
    ctx.settings.density_diffusion = 0.1
    plain = ctx.density_diffusion_rate.copy()
    ctx.settings.density_diffusion_gravity = BodyAcceleration(Gravity, 2)
    corrected = ctx.density_diffusion_rate
    edge = (y < y.min() + 0.03) | (y > y.max() - 0.03)  # the rows within a support (0.03 m) of the ends
    assert np.abs(plain[edge]).max() > 100 * np.abs(plain[~edge]).max()  # the plain form moves the end rows
    assert np.abs(corrected).max() <= 1e-9 * np.abs(plain).max()
    noisy = _noisy_lattice()
    noisy.settings.density_diffusion = 0.1
    noisy.settings.density_diffusion_gravity = BodyAcceleration(Gravity, 2)
    fluct = noisy.state.density - noisy.state.density.mean()
    assert np.sum(fluct * noisy.density_diffusion_rate) < 0.0  # the variance still falls
