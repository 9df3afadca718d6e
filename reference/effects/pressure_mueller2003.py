"""Pressure force, Müller, Charypar & Gross 2003 eq. 10 (symmetrised 'mean pressure' form).

f_i = -sum_{j != i} m_j (p_i + p_j) / (2 rho_j) grad W_spiky(x_i - x_j, h),   a_i = f_i / rho_i

Pressure comes from the case's equation of state (paper: p = k(rho - rho0)); wall neighbours carry the
boundary model's pressure and density. The pairwise term m_i a_i is antisymmetric, so linear momentum is
conserved. Imposes the acoustic CFL limit dt <= C_cfl h^ / (c + |v|_max) (Monaghan 1992).
"""

from __future__ import annotations

from ..params import Param
from ..smoothing_kernels import KERNELS, make_kernel
from .base import Effect


def _no_correction(v):
    return None if v is False else ("the mean-pressure form has no lattice correction (its factor-two error is the "
                                    "published form's); pressure_monaghan1992 has one")


class PressureMueller2003(Effect):
    name = "pressure_mueller2003"
    parameters = {
        "kernel": Param("str", "spiky", doc="kernel whose gradient is used (Müller: spiky)", choices=tuple(KERNELS)),
        "lattice_correction": Param("bool", False, doc="false only (pressure_monaghan1992 has the correction)",
                                    check=_no_correction),
    }

    def __init__(self, params, info):
        super().__init__(params, info)
        self.kernel = make_kernel(params["kernel"], info.support_radius, info.dim)

    def pair_coefficient(self, ctx, i, j):
        """(p_i + p_j) / (2 rho_i rho_j) per pair (Pa m^6/kg^2); times m_j grad W it is an acceleration."""
        rho, p = ctx.density, ctx.pressure
        return (p[i] + p[j]) / (2.0 * rho[i] * rho[j])

    def acceleration(self, ctx):
        pairs = ctx.fluid_pairs
        i, j = pairs.i, pairs.j
        coeff = ctx.state.mass[j] * self.pair_coefficient(ctx, i, j)
        grad = ctx.kernel_gradient(self.kernel)
        return -pairs.sum(coeff[:, None] * grad)

    def time_step_limits(self, ctx, coefficients):
        c = ctx.eos.sound_speed
        return {"cfl": coefficients["cfl_number"] * ctx.smoothing_length / (c + ctx.max_fluid_speed)}
