"""Laminar viscosity of Morris, Fox & Zhu 1997 (JCP 136:214, eq. 8), the validation-grade form:

a_i = sum_{j != i} m_j (mu_i + mu_j) (r_ij . grad_i W_ij) / (rho_i rho_j (|r_ij|^2 + 0.01 h^2)) v_ij

with mu = rho0 nu for every particle and h^ the smoothing length (= support / 2). The 0.01 h^2 term only
avoids the singularity at r -> 0 (Morris eq. 8). Walls enter with the no-slip velocity.
"""

from __future__ import annotations

import numpy as np

from ..params import Param, non_negative
from ..smoothing_kernels import KERNELS, make_kernel
from .base import Effect

SINGULARITY_GUARD = 0.01  # eta^2 / h^2 in Morris et al. 1997 eq. 8


class ViscosityMorris1997(Effect):
    name = "viscosity_morris1997"
    parameters = {
        "kinematic_viscosity": Param("float", unit="m^2/s", doc="nu", check=non_negative),
        "kernel": Param("str", "wendland_c2", doc="kernel whose gradient is used", choices=tuple(KERNELS)),
    }

    def __init__(self, params, sim):
        super().__init__(params, sim)
        self.nu = params["kinematic_viscosity"]
        self.mu = sim.rest_density * self.nu
        self.kernel = make_kernel(params["kernel"], sim.support_radius, sim.dim)

    def acceleration(self, ctx):
        pairs = ctx.fluid_pairs
        i, j = pairs.i, pairs.j
        rho, v, m = ctx.density, ctx.viscous_velocity, ctx.state.mass
        h = ctx.smoothing_length
        grad = ctx.kernel_gradient(self.kernel)
        r_dot_grad = np.einsum("ij,ij->i", pairs.r_ij, grad)
        coeff = m[j] * 2.0 * self.mu * r_dot_grad / (rho[i] * rho[j] * (pairs.distance**2 + SINGULARITY_GUARD * h**2))
        return pairs.sum(coeff[:, None] * (v[i] - v[j]))

    def time_step_limits(self, ctx, coefficients):
        if self.nu <= 0:
            return {}
        return {"viscous": coefficients["viscous_number"] * ctx.smoothing_length**2 / self.nu}
