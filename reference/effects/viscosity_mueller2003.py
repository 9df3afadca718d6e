"""Viscosity force, Müller, Charypar & Gross 2003 eq. 14 (velocity-difference form).

f_i = mu sum_{j != i} m_j (v_j - v_i) / rho_j lap W_visc(x_i - x_j, h),   a_i = f_i / rho_i,   mu = rho0 nu

The paper writes the kinematic viscosity nu; Müller's force uses the dynamic mu; we take mu = rho0 nu
(equations.md A5), which keeps the momentum-conserving form. Wall neighbours enter with the boundary
model's no-slip velocity. Imposes the viscous limit dt <= C_visc h^2 / nu (Morris et al. 1997).
"""

from __future__ import annotations

from ..params import Param, non_negative
from ..smoothing_kernels import KERNELS, make_kernel
from .base import Effect


class ViscosityMueller2003(Effect):
    name = "viscosity_mueller2003"
    parameters = {
        "kinematic_viscosity": Param("float", unit="m^2/s", doc="nu", check=non_negative),
        "kernel": Param("str", "viscosity", doc="kernel whose Laplacian is used", choices=tuple(KERNELS)),
    }

    def __init__(self, params, info):
        super().__init__(params, info)
        self.nu = params["kinematic_viscosity"]
        self.mu = info.rest_density * self.nu  # Pa s
        self.kernel = make_kernel(params["kernel"], info.support_radius, info.dim)

    def acceleration(self, ctx):
        pairs = ctx.fluid_pairs
        i, j = pairs.i, pairs.j
        rho, v, m = ctx.density, ctx.viscous_velocity, ctx.state.mass
        coeff = self.mu * m[j] / (rho[j] * rho[i]) * self.kernel.laplacian(pairs.distance)
        return pairs.sum(coeff[:, None] * (v[j] - v[i]))

    def time_step_limits(self, ctx, coefficients):
        if self.nu <= 0:
            return {}
        return {"viscous": coefficients["viscous_number"] * ctx.smoothing_length**2 / self.nu}
