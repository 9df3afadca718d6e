"""The pair sums of the DFSPH solver (reference.steppers.dfsph), on one step context's neighbours.

``DFSPHOperators(ctx)`` is made once per step by the solver; it reads the shared quantities of the
context (its pairs, kernel gradients, summation density) and keeps its own (the factor sums, the linear
fit), so the shared step context knows nothing of this solver. A variant hands the solver compiled
operators of the same interface through the Variant protocol (``Variant.stepper_parts("dfsph")``:
``{"operators": factory}``, e.g. variants/numba/dfsph_operators.py), and the iteration logic of
reference.steppers.dfsph is the same in every variant. Units SI; d is the dimension.
"""

from __future__ import annotations

from functools import cached_property

import numpy as np

from ..linear_fit import linear_fit_matrix


class DFSPHOperators:
    """BK17's operators (reference.steppers.dfsph) by numpy pair sums over ``ctx.fluid_pairs``."""

    jacobi = None  # a variant's compiled twin of DivergenceFreeSPH._solve (its signature), or None: the solver's loop runs

    def __init__(self, ctx):
        self.ctx = ctx
        self.state = ctx.state

    @cached_property
    def density(self) -> np.ndarray:
        """(n,) the solver's rho_i, kg/m^3 (wall rows unused): the summation density rho_i = sum_j m_j W_ij
        (self included; the context's ``summation_density``); with the continuity density form, the fluid
        rows are the integrated density of the state instead (reference.steppers.dfsph: the free surface)."""
        self.ctx.mark("dfsph_density")
        st = self.state
        rho = self.ctx.summation_density.copy()
        if self.ctx.settings.density_form == "continuity":
            rho[st.fluid] = st.density[st.fluid]
        return rho

    @cached_property
    def factor_sums(self) -> tuple[np.ndarray, np.ndarray]:
        """(|sum_j m_j grad W_ij|^2 + sum_{j fluid} |m_j grad W_ij|^2 (kg^2/m^(2d+2)), neighbour count) per
        fluid row (0 on walls): the denominator of the stiffness factor alpha_i (BK17 eq. 11)."""
        ctx = self.ctx
        ctx.mark("dfsph_factors")
        st, pairs = self.state, ctx.fluid_pairs
        g = st.mass[pairs.j, None] * ctx.kernel_gradient(ctx.density_kernel)
        square = np.where(st.fluid[pairs.j], np.einsum("ij,ij->i", g, g), 0.0)
        vector = pairs.sum(g)
        counts = np.bincount(pairs.i, minlength=st.n).astype(float)
        return np.einsum("ij,ij->i", vector, vector) + pairs.sum(square), counts

    @cached_property
    def linear_fit(self):
        """(n, n) sparse matrix of the linear moving-least-squares fit over each fluid particle's fluid
        neighbours with the density kernel's weights (reference.linear_fit)."""
        ctx = self.ctx
        ctx.mark("linear_fit")
        pairs, k = ctx.fluid_pairs, ctx.density_kernel
        return linear_fit_matrix(pairs.i, pairs.j, pairs.r_ij, k.value(pairs.distance), float(k.value(np.zeros(1))[0]),
                                 self.state.fluid, k.support_radius)

    def apply_linear_fit(self, f: np.ndarray) -> np.ndarray:
        """The linear fit of the per-particle field ``f`` (its units): ``linear_fit @ f``."""
        return self.linear_fit @ f

    def velocity_divergence(self, velocity: np.ndarray) -> np.ndarray:
        """(n,) sum_j m_j (v_i - v_j) . grad W_ij for ``velocity`` on fluid rows (0 on walls), kg/m^3/s:
        the continuity rate D rho_i / Dt (BK17 eq. 12) of any velocity field."""
        ctx = self.ctx
        pairs = ctx.fluid_pairs
        grad = ctx.kernel_gradient(ctx.density_kernel)
        m = self.state.mass
        return pairs.sum(m[pairs.j] * np.einsum("ij,ij->i", velocity[pairs.i] - velocity[pairs.j], grad))

    def wall_pressure(self, fluid_pressure: np.ndarray, body_force: bool) -> np.ndarray:
        """``fluid_pressure`` (Pa) with the walls' from the boundary model (reference.boundaries:
        BoundaryAdami2012.wall_pressure, the fluid density that of ``density``)."""
        return self.ctx.settings.boundary.wall_pressure(self.ctx, self.density, fluid_pressure, body_force)

    def stiffness_acceleration(self, k: np.ndarray) -> np.ndarray:
        """(n, d) a_i = -sum_j m_j (k_i + k_j) grad W_ij with k = kappa / rho = p / rho^2 (m^5/(kg s^2)) on
        every particle (BK17 eq. 9); m/s^2 on fluid rows, 0 on walls."""
        ctx = self.ctx
        pairs = ctx.fluid_pairs
        grad = ctx.kernel_gradient(ctx.density_kernel)
        return pairs.sum(-(self.state.mass[pairs.j] * (k[pairs.i] + k[pairs.j]))[:, None] * grad)
