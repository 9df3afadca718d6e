"""Pressure force in the symmetric form of Monaghan 1992 (ARA&A 30:543, eq. 3.3; Becker & Teschner 2007):

a_i = -sum_{j != i} m_j (p_i / rho_i^2 + p_j / rho_j^2) grad W(x_i - x_j, h)

Conserves linear momentum exactly; the standard WCSPH baseline against Müller's mean-pressure form.

``lattice_correction = true`` divides a_i by the operator's value on the initial lattice for a pressure
of unit gradient (``lattice_gradient``). On the perfect lattice at rest (rho = rho0, V_j = m / rho0 =
1 / sum_j W_ij of the density kernel) the sum above is -kappa grad p / rho0 with
kappa = V sum_j (x_j - x_i) (d/dx) W_ij, which is 1 in the continuum but not at a fixed support / dx
(Wendland C2: 0.9980 at 4 dx and 0.9923 at 3 dx in 2D, 0.9989 at 4 dx in 3D). A column at rest balances
kappa dp/dy = -rho g, so its pressure is rho0 g (H - y) / kappa: 0.2 % too high at the floor at every
resolution, part of the floor of the hydrostatic column's error.
The same calibration as the mass normalisation of the density and viscosity_morris1997's
lattice_correction; nothing is fitted to a flow. Müller's mean-pressure form (its parent) has no such
option: its factor-two error is the published form's (see pressure_mueller2003).
"""

from __future__ import annotations

import numpy as np

from ..params import Param
from ..smoothing_kernels import lattice_neighbours, lattice_sum, make_kernel
from .pressure_mueller2003 import PressureMueller2003


def lattice_gradient(kernel, density_kernel, spacing: float, dim: int) -> float:
    """kappa: the symmetric pressure operator's value on the perfect lattice (spacing dx) at rest, for
    p = x (unit gradient), with the particle volume V = 1 / lattice_sum(density_kernel) of the mass
    normalisation: V sum_j (x_j - x_i) dW_ij/dx_i (dimensionless; 1 in the continuum)."""
    x_ij, _, grad = lattice_neighbours(kernel, spacing, dim)  # particle i at the origin
    return float(np.sum(-x_ij[:, 0] * grad[:, 0]) / lattice_sum(density_kernel, spacing))


class PressureMonaghan1992(PressureMueller2003):
    name = "pressure_monaghan1992"
    parameters = {
        **PressureMueller2003.parameters,
        "lattice_correction": Param("bool", False, doc="divide the force by the operator's value for a unit "
                                    "pressure gradient on the initial lattice (see the module docstring)"),
    }

    def __init__(self, params, info):
        super().__init__(params, info)
        self.lattice_factor = 1.0
        if params["lattice_correction"]:
            density_kernel = make_kernel(info.density_kernel, info.support_radius, info.dim)
            self.lattice_factor = lattice_gradient(self.kernel, density_kernel, info.spacing, info.dim)

    def pair_coefficient(self, ctx, i, j):
        rho, p = ctx.density, ctx.pressure
        return (p[i] / rho[i] ** 2 + p[j] / rho[j] ** 2) / self.lattice_factor
