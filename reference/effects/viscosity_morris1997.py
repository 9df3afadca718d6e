"""Laminar viscosity of Morris, Fox & Zhu 1997 (JCP 136:214, eq. 8), the validation-grade form:

a_i = sum_{j != i} m_j (mu_i + mu_j) (r_ij . grad_i W_ij) / (rho_i rho_j (|r_ij|^2 + 0.01 h^2)) v_ij

with mu = rho0 nu for every particle and h^ the smoothing length (= support / 2). The 0.01 h^2 term only
avoids the singularity at r -> 0 (Morris eq. 8). Walls enter with the no-slip velocity.

``lattice_correction = true`` divides mu by the operator's value on the initial lattice for a field
whose Laplacian is 1 (``lattice_laplacian``: f = x^2 / 2 around a particle of the perfect lattice of
spacing dx, the sum over its neighbours within the support), so the discrete Laplacian is exact for
quadratic fields on the lattice the particles start on, as the mass m = rho0 / sum_j W_ij makes the
density summation exact there (equations.md §3.4). The operator's volumes are m_j / rho_j, so the
calibration takes the particle volume of that mass normalisation, V = m / rho0 = 1 / sum_j W_ij of the
density kernel (as pressure_monaghan1992's), not dx^d: Wendland C2 at 3 dx sums to 1.0051 / dx^2 on the
2D lattice (1.0031 / dx^3 in 3D, 1.0012 / dx^2 at 4 dx), so a calibration with V = dx^d left the
viscosity 0.51 % (0.31 %, 0.12 %) low on the lattice it was meant to make exact.
At a fixed support / dx the uncorrected sum misses the Laplacian by a constant fraction that no
refinement removes: Wendland C2 at 3 dx gives 0.980 in 2D and 0.988 in 3D (0.984 and 0.988 at 4 dx),
a viscosity 2 % (2D) too low, which drove poiseuille_2d's centre-line velocity about 1.5 % high at every
resolution (its steady error 3.3 %, 2.0 %, 1.6 % at 10, 20, 40 particles across, before any correction).
"""

from __future__ import annotations

import numpy as np

from ..params import Param, non_negative
from ..smoothing_kernels import KERNELS, lattice_neighbours, lattice_sum, make_kernel
from .base import Effect

SINGULARITY_GUARD = 0.01  # eta^2 / h^2 in Morris et al. 1997 eq. 8


def lattice_laplacian(kernel, density_kernel, spacing: float, dim: int) -> float:
    """The Morris operator sum_j V_j 2 (x_ij . grad_i W_ij) / (|x_ij|^2 + 0.01 h^2) (f_i - f_j) at a particle
    of the perfect lattice (spacing dx) at rest for f = x^2 / 2, whose Laplacian is 1, with the particle
    volume V = m / rho0 = 1 / lattice_sum(density_kernel) of the mass normalisation (dimensionless; 1 in
    the continuum)."""
    x_ij, r, grad = lattice_neighbours(kernel, spacing, dim)  # particle i at the origin
    h = 0.5 * kernel.support_radius
    f_ij = -0.5 * x_ij[:, 0] ** 2  # f_i - f_j with f(0) = 0
    ops = 2.0 * np.einsum("ij,ij->i", x_ij, grad) / (r**2 + SINGULARITY_GUARD * h**2) * f_ij
    return float(ops.sum() / lattice_sum(density_kernel, spacing))


class ViscosityMorris1997(Effect):
    name = "viscosity_morris1997"
    parameters = {
        "kinematic_viscosity": Param("float", unit="m^2/s", doc="nu", check=non_negative),
        "kernel": Param("str", "wendland_c2", doc="kernel whose gradient is used", choices=tuple(KERNELS)),
        "lattice_correction": Param("bool", False, doc="scale mu so the operator is exact for quadratic fields "
                                    "on the initial lattice (see the module docstring)"),
    }

    def __init__(self, params, info):
        super().__init__(params, info)
        self.nu = params["kinematic_viscosity"]
        self.kernel = make_kernel(params["kernel"], info.support_radius, info.dim)
        self.lattice_factor = 1.0
        if params["lattice_correction"]:
            density_kernel = make_kernel(info.density_kernel, info.support_radius, info.dim)
            self.lattice_factor = lattice_laplacian(self.kernel, density_kernel, info.spacing, info.dim)
        self.mu = info.rest_density * self.nu / self.lattice_factor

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
