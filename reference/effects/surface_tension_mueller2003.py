"""Surface tension from the colour field, Müller, Charypar & Gross 2003 §3.3 (eqs. 15-19).

c_S = sum_j V_j W_poly6,  n = grad c_S,  kappa = -lap c_S / |n|,
f_i = sigma kappa n / |n| = -sigma lap c_S n / |n|   where |n_i| > l~ / h (surface particles only),
a_i = f_i / rho_i.

sigma is the surface tension coefficient (N/m); l~ the dimensionless threshold (equations.md A8,
default 0.3; |n| ~ 1/h at a free surface). Capillary limit dt <= sqrt(rho0 h^3 / (2 pi sigma))
(Brackbill, Kothe & Zemach 1992).
"""

from __future__ import annotations

import numpy as np

from ..params import Param, non_negative, positive
from .base import Effect


class SurfaceTensionMueller2003(Effect):
    name = "surface_tension_mueller2003"
    parameters = {
        "surface_tension": Param("float", unit="N/m", doc="sigma", check=non_negative),
        "threshold": Param("float", 0.3, doc="l~: surface where |n| > l~ / support_radius", check=positive),
    }

    def __init__(self, params, sim):
        super().__init__(params, sim)
        self.sigma = params["surface_tension"]
        self.threshold = params["threshold"] / sim.support_radius  # 1/m
        self.rest_density = sim.rest_density

    def acceleration(self, ctx):
        _, n, lap = ctx.colour_field
        norm = np.sqrt((n**2).sum(axis=1))
        surface = ctx.state.fluid & (norm > self.threshold)
        a = np.zeros_like(n)
        a[surface] = -self.sigma * lap[surface, None] * n[surface] / (norm[surface, None] * ctx.density[surface, None])
        return a

    def time_step_limits(self, ctx, coefficients):
        if self.sigma <= 0:
            return {}
        h = ctx.smoothing_length
        return {"capillary": float(np.sqrt(self.rest_density * h**3 / (2.0 * np.pi * self.sigma)))}
