"""Diffusion of a passive scalar: SPH heat conduction of Cleary & Monaghan 1999 (J. Comput. Phys.
148:227, eq. 13) with a constant diffusivity D (m^2/s):

  dT_i/dt = sum_j 2 D V_j (T_i - T_j) (r_ij . grad_i W_ij) / (|r_ij|^2 + eta^2),   V_j = m_j / rho_j

(with k_i = k_j the harmonic mean of the conductivities is k; dividing by rho c_p gives D), eta = 0.1 h^
against the singularity at r = 0. r_ij . grad_i W_ij <= 0, so heat flows from hot to cold. The flux is
antisymmetric, so sum_i V_i T_i is conserved for constant volumes. Time-step limit ("diffusive"):
dt <= C_visc h^2 / D, the viscous number of the case. The scalar is stored on state.scalar; this effect
adds no acceleration.
"""

from __future__ import annotations

import numpy as np

from ..params import Param, non_negative
from ..smoothing_kernels import KERNELS, make_kernel
from .base import Effect


class HeatConductionCleary1999(Effect):
    name = "heat_conduction_cleary1999"
    parameters = {
        "diffusivity": Param("float", unit="m^2/s", doc="D", check=non_negative),
        "kernel": Param("str", "wendland_c2", doc="kernel whose gradient is used", choices=tuple(KERNELS)),
    }

    def __init__(self, params, info):
        super().__init__(params, info)
        self.D = params["diffusivity"]
        self.kernel = make_kernel(params["kernel"], info.support_radius, info.dim)
        self.eta2 = (0.1 * 0.5 * info.support_radius) ** 2

    def acceleration(self, ctx):
        return np.zeros_like(ctx.state.position)

    def scalar_rate(self, ctx) -> np.ndarray:
        st = ctx.state
        pairs = ctx.fluid_pairs
        grad = ctx.kernel_gradient(self.kernel)
        volume = st.mass / ctx.density
        rdotg = np.einsum("ij,ij->i", pairs.r_ij, grad)
        T = st.scalar
        terms = 2.0 * self.D * volume[pairs.j] * (T[pairs.i] - T[pairs.j]) * rdotg / (pairs.distance**2 + self.eta2)
        rate = pairs.sum(terms)
        rate[~st.fluid] = 0.0
        return rate

    def time_step_limits(self, ctx, coefficients):
        if self.D <= 0:
            return {}
        return {"diffusive": coefficients["viscous_number"] * ctx.smoothing_length**2 / self.D}
