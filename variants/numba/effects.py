"""Compiled implementations of the pairwise effects, keyed by the reference effect names.

Each class subclasses the reference effect (same parameters, same time-step limits, the formulas and
sources in reference/effects/<name>.py) and replaces only ``acceleration`` by a prange loop over the
fluid particles' CSR rows. Wall rows are zero, as in the reference.
"""

from __future__ import annotations

import numpy as np

from reference.effects.artificial_viscosity_monaghan1992 import SINGULARITY_GUARD as AV_GUARD
from reference.effects.artificial_viscosity_monaghan1992 import ArtificialViscosityMonaghan1992
from reference.effects.pressure_monaghan1992 import PressureMonaghan1992
from reference.effects.pressure_mueller2003 import PressureMueller2003
from reference.effects.viscosity_morris1997 import SINGULARITY_GUARD as MORRIS_GUARD
from reference.effects.surface_tension_mueller2003 import SurfaceTensionMueller2003
from reference.effects.viscosity_mueller2003 import ViscosityMueller2003
from reference.effects.viscosity_morris1997 import ViscosityMorris1997

from .jit import njit_parallel, prange
from .kernels import gradient_factor, kernel_args, laplacian, laplacian_args

MONAGHAN, MUELLER = 0, 1


@njit_parallel
def _pressure(offsets, nbr, r_ij, distance, fluid, mass, rho, p, form, kid, k, H):
    d = r_ij.shape[1]
    a = np.zeros((len(offsets) - 1, d))
    for i in prange(len(offsets) - 1):
        if not fluid[i]:
            continue
        for q in range(offsets[i], offsets[i + 1]):
            j = nbr[q]
            if form == MONAGHAN:  # Monaghan 1992 eq. 3.3
                c = p[i] / rho[i] ** 2 + p[j] / rho[j] ** 2
            else:  # Müller 2003 eq. 10, divided by rho_i
                c = (p[i] + p[j]) / (2.0 * rho[i] * rho[j])
            f = -mass[j] * c * gradient_factor(kid, k, H, distance[q])
            for m in range(d):
                a[i, m] += f * r_ij[q, m]
    return a


@njit_parallel
def _artificial_viscosity(offsets, nbr, r_ij, distance, fluid, mass, rho, v, h, alpha, beta, c, guard, kid, k, H):
    d = r_ij.shape[1]
    a = np.zeros((len(offsets) - 1, d))
    for i in prange(len(offsets) - 1):
        if not fluid[i]:
            continue
        for q in range(offsets[i], offsets[i + 1]):
            j = nbr[q]
            vr = 0.0
            for m in range(d):
                vr += (v[i, m] - v[j, m]) * r_ij[q, m]
            mu = h * min(vr, 0.0) / (distance[q] ** 2 + guard * h * h)
            pi_ij = (-alpha * c * mu + beta * mu * mu) / (0.5 * (rho[i] + rho[j]))
            f = -mass[j] * pi_ij * gradient_factor(kid, k, H, distance[q])
            for m in range(d):
                a[i, m] += f * r_ij[q, m]
    return a


@njit_parallel
def _morris(offsets, nbr, r_ij, distance, fluid, mass, rho, v, h, mu, guard, kid, k, H):
    d = r_ij.shape[1]
    a = np.zeros((len(offsets) - 1, d))
    for i in prange(len(offsets) - 1):
        if not fluid[i]:
            continue
        for q in range(offsets[i], offsets[i + 1]):
            j = nbr[q]
            g = gradient_factor(kid, k, H, distance[q])
            r_dot_grad = 0.0
            for m in range(d):
                r_dot_grad += r_ij[q, m] * r_ij[q, m] * g
            coeff = mass[j] * 2.0 * mu * r_dot_grad / (rho[i] * rho[j] * (distance[q] ** 2 + guard * h * h))
            for m in range(d):
                a[i, m] += coeff * (v[i, m] - v[j, m])
    return a


@njit_parallel
def _mueller_viscosity(offsets, nbr, distance, fluid, mass, rho, v, mu, kid, kl, H, dim):
    """a_i = mu sum_j m_j (v_j - v_i) / (rho_j rho_i) lap W_ij (Müller 2003 eq. 14 / rho_i), fluid rows."""
    n, d = len(offsets) - 1, v.shape[1]
    a = np.zeros((n, d))
    for i in prange(n):
        if not fluid[i]:
            continue
        for q in range(offsets[i], offsets[i + 1]):
            j = nbr[q]
            coeff = mu * mass[j] / (rho[j] * rho[i]) * laplacian(kid, kl, H, dim, distance[q])
            for m in range(d):
                a[i, m] += coeff * (v[j, m] - v[i, m])
    return a


class PressureMonaghan1992Numba(PressureMonaghan1992):
    form = MONAGHAN

    def acceleration(self, ctx):
        c, st = ctx.csr, ctx.state
        return _pressure(c.offsets, c.j, c.r_ij, c.distance, st.fluid, st.mass, ctx.density, ctx.pressure,
                         self.form, *kernel_args(self.kernel))


class PressureMueller2003Numba(PressureMueller2003):
    form = MUELLER
    acceleration = PressureMonaghan1992Numba.acceleration


class ArtificialViscosityMonaghan1992Numba(ArtificialViscosityMonaghan1992):
    def acceleration(self, ctx):
        c, st = ctx.csr, ctx.state
        return _artificial_viscosity(c.offsets, c.j, c.r_ij, c.distance, st.fluid, st.mass, ctx.density, st.velocity,
                                     ctx.smoothing_length, self.alpha, self.beta, float(ctx.eos.sound_speed), AV_GUARD,
                                     *kernel_args(self.kernel))


class ViscosityMorris1997Numba(ViscosityMorris1997):
    def acceleration(self, ctx):
        c, st = ctx.csr, ctx.state
        return _morris(c.offsets, c.j, c.r_ij, c.distance, st.fluid, st.mass, ctx.density,
                       np.ascontiguousarray(ctx.viscous_velocity), ctx.smoothing_length, self.mu, MORRIS_GUARD,
                       *kernel_args(self.kernel))


class ViscosityMueller2003Numba(ViscosityMueller2003):
    def acceleration(self, ctx):
        c, st = ctx.csr, ctx.state
        return _mueller_viscosity(c.offsets, c.j, c.distance, st.fluid, st.mass, ctx.density,
                                  np.ascontiguousarray(ctx.viscous_velocity), self.mu, *laplacian_args(self.kernel))


class SurfaceTensionMueller2003Numba(SurfaceTensionMueller2003):
    """Its neighbour sums are the colour field, compiled in NumbaStepContext.colour_field; the force itself
    is the reference's per-particle arithmetic. The optional geometric curvature (normalised_normal)
    sums over ctx.fluid_pairs, which this variant builds from its CSR lists (the reference's code)."""


COMPILED = {cls.name: cls for cls in (PressureMonaghan1992Numba, PressureMueller2003Numba,
                                      ArtificialViscosityMonaghan1992Numba, ViscosityMorris1997Numba,
                                      ViscosityMueller2003Numba, SurfaceTensionMueller2003Numba)}
# effects without neighbour sums: a few vector operations on the state, the same code in every variant
PAIRLESS = ("gravity", "velocity_damping")
