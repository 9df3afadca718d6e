"""Pressure force in the symmetric form of Monaghan 1992 (ARA&A 30:543, eq. 3.3; Becker & Teschner 2007):

a_i = -sum_{j != i} m_j (p_i / rho_i^2 + p_j / rho_j^2) grad W(x_i - x_j, h)

Conserves linear momentum exactly; the standard WCSPH baseline against Müller's mean-pressure form.
"""

from __future__ import annotations

from .pressure_mueller2003 import PressureMueller2003


class PressureMonaghan1992(PressureMueller2003):
    name = "pressure_monaghan1992"

    def pair_coefficient(self, ctx, i, j):
        rho, p = ctx.density, ctx.pressure
        return p[i] / rho[i] ** 2 + p[j] / rho[j] ** 2
