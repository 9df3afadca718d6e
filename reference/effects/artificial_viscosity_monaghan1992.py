"""Artificial viscosity, Monaghan 1992 (ARA&A 30:543, eq. 4.1-4.2):

a_i = -sum_j m_j Pi_ij grad W_ij,
Pi_ij = (-alpha c mu_ij + beta mu_ij^2) / rho_bar_ij  if v_ij . r_ij < 0, else 0,
mu_ij = h^ v_ij . r_ij / (|r_ij|^2 + 0.01 h^^2),

c the EOS sound speed, rho_bar the pair mean density, h^ the smoothing length (support / 2).
Equivalent kinematic viscosity nu ~ alpha h^ c / (2(d + 2)) (Monaghan 2005). Walls enter with their
own (prescribed) velocity; with ``wall_pairs = false`` the fluid-wall pairs are left out, as a free-slip
wall exerts no viscous stress (Adami, Hu & Adams 2012 §2.3 omit the viscous interaction with walls for
free slip). Kept in, a resting wall drags the fluid sliding along it: the dam-break front over a
free-slip floor is then slower (dam_break_2d's front speed 1.249 with the pairs, 1.34 without any
viscosity, the data 1.334; see the case file). The pairs also damp the approach of fluid onto a wall:
without them, violent_dam_break_2d's sloshing gains kinetic energy (its maximum 0.323 of M U^2 / 2,
above the 0.30 bound the released potential energy sets), so it keeps them.
"""

from __future__ import annotations

import numpy as np

from ..params import Param, non_negative
from ..smoothing_kernels import KERNELS, make_kernel
from .base import Effect

SINGULARITY_GUARD = 0.01


class ArtificialViscosityMonaghan1992(Effect):
    name = "artificial_viscosity_monaghan1992"
    parameters = {
        "alpha": Param("float", doc="linear coefficient (dimensionless)", check=non_negative),
        "beta": Param("float", 0.0, doc="quadratic coefficient (dimensionless)", check=non_negative),
        "kernel": Param("str", "spiky", doc="kernel whose gradient is used", choices=tuple(KERNELS)),
        "wall_pairs": Param("bool", True, doc="include fluid-wall pairs (walls at their own velocity); false "
                            "for free-slip walls, which exert no viscous stress (Adami 2012)"),
    }

    def __init__(self, params, info):
        super().__init__(params, info)
        self.alpha, self.beta = params["alpha"], params["beta"]
        self.wall_pairs = params["wall_pairs"]
        self.kernel = make_kernel(params["kernel"], info.support_radius, info.dim)

    def acceleration(self, ctx):
        pairs = ctx.fluid_pairs
        i, j = pairs.i, pairs.j
        v, m, rho = ctx.state.velocity, ctx.state.mass, ctx.density
        h = ctx.smoothing_length
        v_dot_r = np.einsum("ij,ij->i", v[i] - v[j], pairs.r_ij)
        mu = h * np.minimum(v_dot_r, 0.0) / (pairs.distance**2 + SINGULARITY_GUARD * h**2)
        c = ctx.eos.sound_speed
        pi_ij = (-self.alpha * c * mu + self.beta * mu**2) / (0.5 * (rho[i] + rho[j]))
        if not self.wall_pairs:
            pi_ij = np.where(ctx.state.fluid[j], pi_ij, 0.0)
        grad = ctx.kernel_gradient(self.kernel)
        return -pairs.sum((m[j] * pi_ij)[:, None] * grad)
