"""The linear moving-least-squares fit (reference.linear_fit) that filters the DFSPH density solve's source:
it reproduces a linear field exactly everywhere (beside walls, the free surface and the corners too, where
a Shepard average is one-sided), averages the lattice checkerboard away inside the fluid, and leaves a
particle whose neighbours cannot support a fit at its own value."""

import numpy as np
import pytest
import scipy.sparse as sp

from reference.linear_fit import MAX_CONDITION, linear_fit_matrix
from reference.smoothing_kernels import make_kernel
from reference.steppers.dfsph_operators import DFSPHOperators
from skelsph.build import build
from skelsph.case import load_case

CASES = {"hydrostatic_column_2d_dfsph": 0.02, "hydrostatic_column_3d_dfsph": 0.5 / 12}  # name: coarse spacing (m)


def _column(name):
    sim = build(load_case(name))
    return sim.state, sim.context_class(sim.state, sim.settings)


@pytest.mark.parametrize("name", CASES)
def test_a_linear_field_is_reproduced_at_every_fluid_particle(name):
    st, ctx = _column(name)
    x = st.position
    field = 3.0 + 2.0 * x[:, 0] - 5.0 * x[:, -1]  # any linear field (e.g. the hydrostatic pressure)
    fitted = DFSPHOperators(ctx).linear_fit @ field
    assert np.abs(fitted - field)[st.fluid].max() <= 1e-12 * np.abs(field).max()
    assert np.all(fitted[~st.fluid] == 0.0)
    shepard = ctx.density_kernel  # the Shepard average is not exact at the walls and the surface
    pairs = ctx.fluid_pairs
    keep = st.fluid[pairs.j]
    w = shepard.value(pairs.distance[keep])
    w0 = float(shepard.value(np.zeros(1))[0])
    num = np.bincount(pairs.i[keep], weights=w * field[pairs.j[keep]], minlength=st.n) + w0 * field
    den = np.bincount(pairs.i[keep], weights=w, minlength=st.n) + w0
    assert np.abs(num / den - field)[st.fluid].max() > 1e-3 * np.abs(field).max()


@pytest.mark.parametrize("name", CASES)
def test_the_checkerboard_is_averaged_away_inside_the_fluid(name):
    """Measured: 0.5 % (2D) and 1.0 % (3D) of the checkerboard's amplitude is left more than a support from
    the block's faces (up to 32 % on them, where the fit is one-sided); asserted: under 5 %."""
    st, ctx = _column(name)
    x = st.position
    board = np.where(st.fluid, (-1.0) ** np.floor(x / CASES[name]).astype(int).sum(axis=1), 0.0)
    fitted = DFSPHOperators(ctx).linear_fit @ board
    h = ctx.density_kernel.support_radius
    lo, hi = x[st.fluid].min(axis=0), x[st.fluid].max(axis=0)
    inside = st.fluid & np.all((x > lo + h) & (x < hi - h), axis=1)
    assert inside.sum() > 50
    assert np.abs(fitted[inside]).max() < 0.05


def test_a_particle_without_a_fit_keeps_its_own_value():
    """Three particles on a line: their moment matrices are singular in 2D (no neighbour off the line)."""
    kernel = make_kernel("wendland_c2", 0.08, 2)
    x = np.array([[0.0, 0.0], [0.02, 0.0], [0.04, 0.0], [0.5, 0.5], [0.52, 0.5], [0.5, 0.52]])
    i, j = np.nonzero((np.linalg.norm(x[:, None] - x[None], axis=2) < 0.08) & ~np.eye(len(x), dtype=bool))
    r = x[i] - x[j]
    F = linear_fit_matrix(i, j, r, kernel.value(np.linalg.norm(r, axis=1)), float(kernel.value(np.zeros(1))[0]),
                          np.ones(len(x), bool), 0.08)
    assert sp.issparse(F)
    field = np.array([1.0, 5.0, 2.0, 1.0, 2.0, 3.0])
    out = F @ field
    assert np.array_equal(out[:3], field[:3])  # collinear: no fit
    assert np.allclose(out[3:], field[3:])  # three points span a plane: the fit passes through each
    assert MAX_CONDITION < 1e16
