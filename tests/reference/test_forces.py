"""Forces: two-particle hand computations, momentum conservation, and the consistency of the pressure
forms on a linear pressure field."""

import numpy as np
import pytest

from helpers import make_context, set_fields
from reference.effects import EFFECTS

PI = np.pi


def effect(name, info, **params):
    cls = EFFECTS[name]
    full = {k: p.default for k, p in cls.parameters.items()}
    full.update(params)
    return cls(full, info)


def test_two_particle_pressure_force_matches_hand_computation():
    h, d, m, k, rho0 = 0.1, 0.04, 2.0, 100.0, 100.0  # rho ~ 400 kg/m^3 > rho0: p > 0
    ctx, info = make_context([[0.0, 0.0], [d, 0.0]], mass=[m, m], support=h, stiffness=k, rest_density=rho0)
    # by hand: poly6 2D density, p = k (rho - rho0), spiky 2D gradient
    w0 = 4 / (PI * h**8) * h**6
    wd = 4 / (PI * h**8) * (h**2 - d**2) ** 3
    rho = m * (w0 + wd)
    p = k * (rho - rho0)
    grad_i = -30 / (PI * h**5) * (h - d) ** 2 * np.array([-d, 0.0]) / d  # r_ij = x_0 - x_1 = (-d, 0)
    a0 = -m * (p + p) / (2 * rho * rho) * grad_i
    a = effect("pressure_mueller2003", info).acceleration(ctx)
    np.testing.assert_allclose(ctx.density, [rho, rho], rtol=1e-13)
    np.testing.assert_allclose(a[0], a0, rtol=1e-12)
    np.testing.assert_allclose(a[1], -a0, rtol=1e-12)
    # with positive pressure the force pushes the particles apart
    assert p > 0 and a[0, 0] < 0


def test_two_particle_viscosity_force_matches_hand_computation():
    h, d, m, nu, rho0 = 0.1, 0.03, 1.5, 1e-3, 1000.0
    ctx, info = make_context([[0.0, 0.0], [0.0, d]], velocity=[[1.0, 0.0], [-1.0, 0.5]], mass=[m, m],
                             support=h, rest_density=rho0)
    rho = ctx.density[0]
    mu = rho0 * nu
    lap = 40 / (PI * h**5) * (h - d)
    a0 = mu * m * (np.array([-1.0, 0.5]) - np.array([1.0, 0.0])) / (rho * rho) * lap
    a = effect("viscosity_mueller2003", info, kinematic_viscosity=nu).acceleration(ctx)
    np.testing.assert_allclose(a[0], a0, rtol=1e-12)
    np.testing.assert_allclose(a[1], -a0, rtol=1e-12)


INTERNAL = [
    ("pressure_mueller2003", {}),
    ("pressure_monaghan1992", {"kernel": "wendland_c2"}),
    ("viscosity_mueller2003", {"kinematic_viscosity": 1e-2}),
    ("viscosity_morris1997", {"kinematic_viscosity": 1e-2}),
    ("artificial_viscosity_monaghan1992", {"alpha": 0.5, "beta": 1.0}),
]


@pytest.mark.parametrize("name, params", INTERNAL)
@pytest.mark.parametrize("dim", [2, 3])
def test_internal_forces_conserve_linear_momentum(name, params, dim, rng):
    n = 150 if dim == 2 else 300
    x = rng.uniform(0, 0.3, size=(n, dim))
    v = rng.normal(size=(n, dim))
    m = rng.uniform(0.5, 1.5, size=n)
    ctx, info = make_context(x, v, m, support=0.08, stiffness=50.0, rest_density=float(np.mean(m)) * 300)
    a = effect(name, info, **params).acceleration(ctx)
    total = (m[:, None] * a).sum(axis=0)
    scale = np.abs(m[:, None] * a).sum()
    assert scale > 0
    assert np.all(np.abs(total) <= 1e-12 * scale)


def test_mueller_mean_pressure_form_delivers_half_the_gradient():
    """On a uniform lattice with p = G y, Müller 2003 eq. 10 gives a = -grad p / (2 rho), while the
    Monaghan symmetric form gives -grad p / rho: sum_j V_j (p_i + p_j)/2 grad W = (1/2) grad p."""
    dx, rho0, G = 0.01, 1000.0, 5000.0  # Pa/m
    ax = (np.arange(21) - 10) * dx
    X, Y = np.meshgrid(ax, ax, indexing="ij")
    x = np.column_stack([X.ravel(), Y.ravel()])
    m = rho0 * dx**2
    ctx, info = make_context(x, mass=np.full(len(x), m), support=3 * dx, density_kernel="wendland_c2")
    set_fields(ctx, np.full(len(x), rho0), 1e4 + G * x[:, 1])
    centre = np.flatnonzero(np.all(np.abs(x) < 1e-9, axis=1))[0]
    exact = -G / rho0
    a_mu = effect("pressure_mueller2003", info, kernel="wendland_c2").acceleration(ctx)[centre]
    a_mo = effect("pressure_monaghan1992", info, kernel="wendland_c2").acceleration(ctx)[centre]
    # Wendland C2 at 3 dx: discrete gradient moment 0.997 (2D)
    assert a_mo[1] == pytest.approx(exact, rel=0.01)
    assert a_mu[1] == pytest.approx(0.5 * exact, rel=0.01)
    assert abs(a_mo[0]) < 1e-9 and abs(a_mu[0]) < 1e-9


def test_surface_tension_pulls_a_disk_inwards():
    dx = 0.01
    ax = (np.arange(31) - 15) * dx
    X, Y = np.meshgrid(ax, ax, indexing="ij")
    x = np.column_stack([X.ravel(), Y.ravel()])
    x = x[np.linalg.norm(x, axis=1) < 0.1]
    ctx, info = make_context(x, mass=np.full(len(x), 1000 * dx**2), support=3 * dx, density_kernel="wendland_c2")
    a = effect("surface_tension_mueller2003", info, surface_tension=0.07).acceleration(ctx)
    r = np.linalg.norm(x, axis=1)
    rim = r > 0.09  # the outermost ring
    radial = np.einsum("ij,ij->i", a[rim], x[rim] / r[rim, None])
    assert np.all(radial < 0)  # towards the centre
    assert np.all(a[r < 0.05] == 0)  # interior particles are below the surface threshold


def _ring_disk(radius_over_dx):
    """A 2D disk of concentric rings a spacing apart (ring k at radius k + 1/2, round(2 pi r_k) particles,
    alternate rings staggered): a smooth free surface, as a relaxed drop has, in units of the spacing."""
    rings = []
    for k in range(radius_over_dx):
        rk = k + 0.5
        nk = int(round(2 * PI * rk))
        theta = (np.arange(nk) + 0.5 * (k % 2)) * 2 * PI / nk
        rings.append(np.column_stack([rk * np.cos(theta), rk * np.sin(theta)]))
    return np.vstack(rings)


def _mean_curvature_over_exact(points, radius_over_dx):
    """{divergence: the surface band's mean geometric curvature / (d - 1) / R} for a disk or ball of ``points``
    (in spacings; dx = 0.01 m, equal volumes filling the radius R), with the droplet case's support 2.5 dx
    and threshold 0.1, averaged with the surface delta |n| as the force weights it."""
    dx = 0.01
    x = points * dx
    dim = x.shape[1]
    radius = radius_over_dx * dx
    volume = (PI * radius**2 if dim == 2 else 4 / 3 * PI * radius**3) / len(x)
    ctx, info = make_context(x, mass=np.full(len(x), 1000 * volume), support=2.5 * dx, density_kernel="wendland_c2")
    _, n, _ = ctx.colour_field
    norm = np.sqrt((n**2).sum(axis=1))
    mean = {}
    for divergence in ("tangential", "kernel_mass"):
        tension = effect("surface_tension_mueller2003", info, surface_tension=1.0, threshold=0.1,
                         curvature="normalised_normal", divergence=divergence)
        surface = norm > tension.threshold
        kappa = tension._geometric_curvature(ctx, n, norm, surface)
        mean[divergence] = np.average(kappa[surface], weights=norm[surface]) * radius / (dim - 1)
    return mean


@pytest.mark.parametrize("radius_over_dx", [8, 16, 32])
def test_tangential_curvature_of_a_disk_converges_to_one_over_r(radius_over_dx):
    """The geometric curvature -div(n^) of a disk's surface band (support 2.5 dx, threshold 0.1, the droplet
    case's), averaged with the surface delta |n| as the force weights it: the tangential renormalised
    divergence gives 1.067, 1.032, 1.016 / R at R/dx = 8, 16, 32 (its bias, the band's inner particles at
    r < R, falls like dx / R), within 10, 5 and 2.5 % (half the bias per doubling, from 8 dx's 10 %).
    Morris' kernel-mass correction gives 0.915, 0.887, 0.876 / R: no convergence, and it fails at 16 and 32."""
    mean = _mean_curvature_over_exact(_ring_disk(radius_over_dx), radius_over_dx)
    tolerance = 0.10 * 8 / radius_over_dx
    assert mean["tangential"] == pytest.approx(1.0, abs=tolerance)
    if radius_over_dx >= 16:
        assert abs(mean["kernel_mass"] - 1.0) > tolerance


def _shell_ball(radius_over_dx):
    """A 3D ball of concentric shells a spacing apart (shell k at radius k + 1/2, round(4 pi r_k^2) points
    on a Fibonacci spiral, each shell turned by k radians), in units of the spacing."""
    shells = []
    for k in range(radius_over_dx):
        rk = k + 0.5
        nk = int(round(4 * PI * rk**2))
        idx = np.arange(nk) + 0.5
        z = 1 - 2 * idx / nk
        phi = idx * PI * (3 - np.sqrt(5)) + k
        s = np.sqrt(1 - z * z)
        shells.append(rk * np.column_stack([s * np.cos(phi), s * np.sin(phi), z]))
    return np.vstack(shells)


@pytest.mark.parametrize("radius_over_dx", [8, 12])
def test_tangential_curvature_of_a_ball_is_two_over_r(radius_over_dx):
    """The same in 3D, where the tangent plane has two directions: the tangential divergence gives 0.967 and
    0.947 of 2 / R at R/dx = 8 and 12 (0.996 at 16), within the 10 % of the 2D disk at R/dx = 8; the
    kernel-mass correction gives 1.44 and 1.63 and fails it."""
    mean = _mean_curvature_over_exact(_shell_ball(radius_over_dx), radius_over_dx)
    assert mean["tangential"] == pytest.approx(1.0, abs=0.10)
    assert abs(mean["kernel_mass"] - 1.0) > 0.10


@pytest.mark.parametrize("dim,support_factor", [(2, 3.0), (3, 3.0), (2, 4.0)])
def test_morris_lattice_correction_makes_the_laplacian_of_a_quadratic_exact(dim, support_factor):
    """On a perfect lattice with the masses every case is built with (m = rho0 / sum W, skelsph.build), the
    Morris operator applied to v = (x^2 / 2, 0[, 0]) gives nu * 1 with the lattice correction, and misses
    it by the lattice factor (< 1 at a fixed support / dx) without it. A calibration with the volume dx^d
    instead of m / rho0 fails this by 0.51 % (2D, 3 dx), 0.31 % (3D) and 0.12 % (2D, 4 dx)."""
    from reference.effects.viscosity_morris1997 import lattice_laplacian
    from reference.simulation import SimulationInfo
    from reference.smoothing_kernels import lattice_sum, make_kernel

    dx = 0.01
    support = support_factor * dx
    reach = int(support_factor) + 1
    axis = np.arange(-reach, reach + 1) * dx
    x = np.stack(np.meshgrid(*([axis] * dim), indexing="ij"), axis=-1).reshape(-1, dim)
    v = np.zeros_like(x)
    v[:, 0] = 0.5 * x[:, 0] ** 2
    rho0, nu = 1000.0, 1e-3
    kernel = make_kernel("wendland_c2", support, dim)
    mass = rho0 / lattice_sum(kernel, dx)
    assert abs(mass / (rho0 * dx**dim) - 1.0) > 1e-3  # the volume differs from dx^d at this support
    ctx, _ = make_context(x, velocity=v, mass=np.full(len(x), mass), support=support,
                          density_kernel="wendland_c2")
    set_fields(ctx, np.full(len(x), rho0), np.zeros(len(x)))
    centre = int(np.argmin(np.linalg.norm(x, axis=1)))
    factor = lattice_laplacian(kernel, kernel, dx, dim)
    assert 0.97 < factor < 0.999
    info = SimulationInfo(dim=dim, rest_density=rho0, support_radius=support, spacing=dx,
                          density_kernel="wendland_c2")
    for corrected, expected in ((True, nu), (False, nu * factor)):
        effect = EFFECTS["viscosity_morris1997"]({"kinematic_viscosity": nu, "kernel": "wendland_c2",
                                                   "lattice_correction": corrected}, info)
        a = effect.acceleration(ctx)
        assert a[centre, 0] == pytest.approx(expected, rel=1e-10)
        assert np.abs(a[centre, 1:]).max() < 1e-12 * nu


@pytest.mark.parametrize("dim,support_factor", [(2, 4.0), (2, 3.0), (3, 4.0)])
def test_pressure_lattice_correction_makes_a_linear_pressure_exact(dim, support_factor):
    """On the perfect lattice at rest, with the masses of the density normalisation (m = rho0 / sum W), a
    pressure of unit gradient p = G x gives Monaghan's a = -G / rho0 with the lattice correction and
    -kappa G / rho0 without it (kappa = 0.9980 for Wendland C2 at 4 dx in 2D: the hydrostatic column's
    0.2 % floor); Müller's form refuses it."""
    from reference.effects.pressure_monaghan1992 import lattice_gradient
    from reference.simulation import SimulationInfo
    from reference.smoothing_kernels import lattice_sum, make_kernel

    dx = 0.01
    support = support_factor * dx
    reach = int(support_factor) + 1
    axis = np.arange(-reach, reach + 1) * dx
    x = np.stack(np.meshgrid(*([axis] * dim), indexing="ij"), axis=-1).reshape(-1, dim)
    rho0, G = 1000.0, 5.0e3
    kernel = make_kernel("wendland_c2", support, dim)
    mass = rho0 / lattice_sum(kernel, dx)
    ctx, _ = make_context(x, mass=np.full(len(x), mass), support=support, density_kernel="wendland_c2")
    set_fields(ctx, np.full(len(x), rho0), G * x[:, 0])
    centre = int(np.argmin(np.linalg.norm(x, axis=1)))
    kappa = lattice_gradient(kernel, kernel, dx, dim)
    assert 0.99 < kappa < 1.01 and kappa != 1.0
    info = SimulationInfo(dim=dim, rest_density=rho0, support_radius=support, spacing=dx, density_kernel="wendland_c2")
    for corrected, expected in ((True, -G / rho0), (False, -kappa * G / rho0)):
        effect = EFFECTS["pressure_monaghan1992"]({"kernel": "wendland_c2", "lattice_correction": corrected}, info)
        a = effect.acceleration(ctx)
        assert a[centre, 0] == pytest.approx(expected, rel=1e-10)
        assert np.abs(a[centre, 1:]).max() < 1e-10 * G / rho0
    mueller = EFFECTS["pressure_mueller2003"].parameters["lattice_correction"]  # accepted as false only
    assert mueller.check(False) is None and "published" in mueller.check(True)
