"""The work measure of the time-to-solution study (skelsph.studies.time_to_solution): the interacting
pairs per fluid particle, which tells a falling step rate apart into more neighbours and less speed per
neighbour. Its counts are exact on lattices and match the mean of a uniform random fill."""

import math

import numpy as np
import pytest

from skelsph.studies.time_to_solution import interacting_pairs_per_particle


def lattice(n, dim, dx=1.0):
    axes = [np.arange(n) * dx + 0.5 * dx] * dim
    return np.stack([g.ravel() for g in np.meshgrid(*axes, indexing="ij")], axis=1)


@pytest.mark.parametrize("dim, expected", [(2, 8), (3, 26)])
def test_a_periodic_lattice_at_a_support_of_two_spacings_has_its_exact_neighbour_count(dim, expected):
    """Square lattice, support 2 dx: the 4 + 4 neighbours at 1 and sqrt 2 spacings (those at exactly 2 lie
    on the support's edge, where the kernels vanish); cubic: 6 + 12 + 8."""
    n = 10
    x = lattice(n, dim)
    fluid = np.ones(len(x), bool)
    count = interacting_pairs_per_particle(x, fluid, 2.0, [0.0] * dim, [float(n)] * dim, [True] * dim)
    assert count == pytest.approx(expected, abs=1e-12)


def test_a_uniform_random_fill_has_the_mean_count_of_its_density():
    """N points uniform in a periodic unit square: each has (N - 1) pi h^2 neighbours closer than h on
    average (3 standard errors of the mean allowed)."""
    rng = np.random.default_rng(7)
    n, h = 20000, 0.02
    x = rng.random((n, 2))
    count = interacting_pairs_per_particle(x, np.ones(n, bool), h, [0.0, 0.0], [1.0, 1.0], [True, True])
    mean = (n - 1) * math.pi * h**2
    assert abs(count - mean) < 3 * math.sqrt(mean / n)


def test_walls_count_as_neighbours_and_non_periodic_axes_do_not_wrap():
    """A fluid row on a wall row one spacing below, in an open (non-periodic) domain: the row's ends see
    fewer neighbours (no wrap), the walls count, the walls themselves are not averaged over."""
    n = 20
    fluid_x = np.stack([np.arange(n) + 0.5, np.full(n, 1.5)], axis=1)
    wall_x = np.stack([np.arange(n) + 0.5, np.full(n, 0.5)], axis=1)
    x = np.concatenate([fluid_x, wall_x])
    fluid = np.arange(2 * n) < n
    count = interacting_pairs_per_particle(x, fluid, 1.5, [0.0, 0.0], [float(n), 2.0], [False, False])
    # each fluid particle: row neighbours at 1 (2, the ends 1), walls at 1 and sqrt 2 (3, the ends 2)
    assert count == pytest.approx((2 * (n - 2) + 2 * 1 + 3 * (n - 2) + 2 * 2) / n)
    wrapped = interacting_pairs_per_particle(x, fluid, 1.5, [0.0, 0.0], [float(n), 2.0], [True, False])
    assert wrapped == pytest.approx(5.0)  # the ends meet across the periodic x axis
