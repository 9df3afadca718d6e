"""The DFSPH solver's operators (reference.steppers.dfsph_operators) on the numba variant's context,
compiled: the density, the stiffness-factor sums and the stored pairs with their kernel gradients in one
set-up pass a step (``dfsph.setup``; SPlisHSPlasH's precomputeValues), the velocity divergence and the
stiffness acceleration over those stored pairs, the linear fit on them, and the solves' whole Jacobi
loop (``jacobi``, variants/numba/dfsph.py). Formulas and sources as in reference.steppers.dfsph_operators;
``operators(ctx)`` is what this variant hands the solver (``STEPPER_PARTS``, the Variant protocol)."""

from __future__ import annotations

from functools import cached_property

import numpy as np

from reference.boundaries import BoundaryAdami2012
from reference.linear_fit import MAX_CONDITION
from reference.steppers.dfsph_operators import DFSPHOperators

from .context import NumbaStepContext
from .dfsph import jacobi_velocity, linear_fit_apply, linear_fit_weights, residual, setup, update, wall_weights
from .jit import njit_parallel, prange
from .kernels import kernel_args


@njit_parallel
def divergence_stored(offsets, end, nbr, rows, mass, v, g):
    """sum_j m_j (v_i - v_j) . grad_i W_ij over the stored pairs (rows offsets[i]:end[i]), fluid rows; kg/m^3/s."""
    n, d = len(offsets) - 1, g.shape[1]
    out = np.zeros(n)
    for row in prange(len(rows)):
        i = rows[row]
        s = 0.0
        for q in range(offsets[i], end[i]):
            j = nbr[q]
            dot = (v[i, 0] - v[j, 0]) * g[q, 0] + (v[i, 1] - v[j, 1]) * g[q, 1]
            if d == 3:
                dot += (v[i, 2] - v[j, 2]) * g[q, 2]
            s += mass[j] * dot
        out[i] = s
    return out


@njit_parallel
def stiffness_acceleration_stored(offsets, end, nbr, rows, mass, kr, g):
    """a_i = -sum_j m_j (k_i + k_j) grad_i W_ij over the stored pairs (rows offsets[i]:end[i]), fluid rows; m/s^2."""
    n, d = len(offsets) - 1, g.shape[1]
    a = np.zeros((n, d))
    for row in prange(len(rows)):
        i = rows[row]
        a0, a1, a2 = 0.0, 0.0, 0.0
        for q in range(offsets[i], end[i]):
            f = -mass[nbr[q]] * (kr[i] + kr[nbr[q]])
            a0 += f * g[q, 0]
            a1 += f * g[q, 1]
            if d == 3:
                a2 += f * g[q, 2]
        a[i, 0] = a0
        a[i, 1] = a1
        if d == 3:
            a[i, 2] = a2
    return a


class NumbaDFSPHOperators(DFSPHOperators):
    """DFSPHOperators over a NumbaStepContext's Verlet lists (``ctx.lists``), compiled."""

    @cached_property
    def _setup(self):
        """rho, the factor sums and the stored pairs of this step in one compiled pass (``dfsph.setup``);
        its rho is the context's summation density too (``StepContext.adopt``: not summed again)."""
        st = self.state
        out = setup(self.ctx.lists.args, st.fluid, st.mass, kernel_args(self.ctx.density_kernel))
        self.ctx.adopt("summation_density", out[0])
        return out

    @cached_property
    def density(self):
        self.ctx.mark("dfsph_density")
        rho = self._setup[0]
        if self.ctx.settings.density_form == "continuity":  # the integrated density on fluid rows (reference)
            rho = rho.copy()
            rho[self.state.fluid] = self.state.density[self.state.fluid]
        return rho

    @cached_property
    def _linear_fit_weights(self):
        """reference.linear_fit on the stored pairs (``dfsph.linear_fit_weights``)."""
        self.ctx.mark("linear_fit")
        off, end, nbr, _ = self.pairs
        _, _, x, wrap, length, _ = self.ctx.lists.args
        return linear_fit_weights(off, end, nbr, x, wrap, length, self.ctx.fluid_rows, self.state.fluid,
                                  kernel_args(self.ctx.density_kernel), MAX_CONDITION)

    def apply_linear_fit(self, f):
        """DFSPHOperators.apply_linear_fit, compiled."""
        off, end, nbr, _ = self.pairs
        return linear_fit_apply(off, end, nbr, self.ctx.fluid_rows, *self._linear_fit_weights, np.ascontiguousarray(f))

    @cached_property
    def factor_sums(self):
        self.ctx.mark("dfsph_factors")
        return self._setup[1], self._setup[2]

    @cached_property
    def pairs(self):
        """(offsets, end, j, grad W): the fluid rows' pairs within the support, row i at offsets[i]:end[i],
        with their kernel gradients, computed once a step (``dfsph.setup``; SPlisHSPlasH's precomputeValues)
        and read by every iteration of the solves instead of evaluating the kernel again (the candidates
        beyond the support, a third to a half of them with a skin, add 0 and are left out)."""
        self.ctx.mark("dfsph_gradients")
        _, _, _, end, j, g = self._setup
        return self.ctx.lists.offsets, end, j, g

    def velocity_divergence(self, velocity):
        offsets, end, nbr, g = self.pairs
        return divergence_stored(offsets, end, nbr, self.ctx.fluid_rows, self.state.mass, np.ascontiguousarray(velocity), g)

    def stiffness_acceleration(self, k):
        offsets, end, nbr, g = self.pairs
        return stiffness_acceleration_stored(offsets, end, nbr, self.ctx.fluid_rows, self.state.mass, np.ascontiguousarray(k),
                                             g)

    def jacobi(self, solver, kind, kappa, active, body_force, dt, tolerance, min_iterations, max_iterations):
        """reference.steppers.dfsph.DivergenceFreeSPH._solve, compiled (variants/numba/dfsph.py); None (the reference
        loop runs) with a wall model other than Adami's."""
        st, b = self.state, self.ctx.settings.boundary
        fluid = st.fluid
        walls = b is not None and not np.all(fluid)
        if walls and type(b) is not BoundaryAdami2012:
            return None
        rho = self.density
        off, end, nbr, g = self.pairs
        x_args = self.ctx.lists.args
        wall_rows = np.flatnonzero(~fluid) if walls else np.zeros(0, np.int64)
        gravity = np.asarray(b.body_acceleration(st.time) if (walls and body_force) else np.zeros(st.dim), dtype=np.float64)
        w_off, w_f, w_w, w_c, w_total = wall_weights(x_args, wall_rows, fluid, rho, gravity,
                                                     kernel_args(self.ctx.density_kernel))
        density = kind == "density"
        scale = dt**2 if density else dt
        n_fluid = max(int(fluid.sum()), 1)
        rows = self.ctx.fluid_rows
        v0 = np.ascontiguousarray(st.velocity, dtype=np.float64).copy()
        alpha, mass, rho0 = solver.alpha, st.mass, solver.rest_density
        uniform = bool(len(mass)) and bool(np.all(mass == mass[0]))
        pairs = (off, end, nbr, g, mass, uniform)
        wall_terms = (wall_rows, w_off, w_f, w_w, w_c, w_total, rho0**2)
        iterations = 0
        while True:
            v = jacobi_velocity(kappa, rho, rows, wall_terms, pairs, v0, dt) if np.any(kappa) else v0
            source, err = residual(pairs, v, rows, rho, kappa, dt, rho0, scale, density)
            if density and solver.source_filter == "linear_fit":  # as the reference: the fitted source and its error
                source = self.apply_linear_fit(source)
                e = source * scale
                err = np.where(kappa > 0.0, np.abs(e), np.maximum(e, 0.0))
            if density:
                error = float(err[fluid].mean()) if np.any(fluid) else 0.0
            else:
                error = (float(err[active].mean()) if np.any(active) else 0.0) * dt * active.sum() / n_fluid
            if (iterations >= min_iterations and error <= tolerance) or iterations >= max_iterations:
                break
            kappa = update(kappa, source, alpha, solver.omega, active)
            iterations += 1
        st.velocity[:] = v
        return kappa, iterations, error


def operators(ctx) -> DFSPHOperators:
    """The DFSPH operators of ``ctx``: compiled on this variant's context, the reference's on any other."""
    return NumbaDFSPHOperators(ctx) if isinstance(ctx, NumbaStepContext) else DFSPHOperators(ctx)
