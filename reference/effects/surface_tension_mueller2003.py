"""Surface tension from the colour field, Müller, Charypar & Gross 2003 §3.3 (eqs. 15-19).

c_S = sum_j V_j W_poly6,  n = grad c_S,  kappa = -lap c_S / |n|,
f_i = sigma kappa n / |n| = -sigma lap c_S n / |n|   where |n_i| > l~ / h (surface particles only),
a_i = f_i / rho_i.

``curvature = "normalised_normal"`` (equations.md §4, the optional geometric curvature) replaces kappa by
kappa_i = -div(n^)_i over the neighbours j with a reliable normal (|n_j| > l~ / h), and uses
f_i = sigma kappa_i n_i. Mueller's kappa = -lap c_S / |n| is only the curvature when the kernel is small
against the radius of curvature; with few particles per radius it is not (the droplet case). The divergence
is taken over a band of surface particles about a kernel wide, a support truncated on both sides, so it
needs a correction (``divergence``):

* ``"kernel_mass"`` (Morris 2000 eqs. 30-34): kappa_i = -sum_j V_j (n^_j - n^_i) . grad_i W_ij, times the
  kernel mass of all fluid neighbours over that of the band's. On a disk of concentric rings (support
  2.5 dx, threshold 0.1, the droplet case's) it gives 0.915, 0.887, 0.876 of 1/R at R/dx = 8, 16, 32
  (tests/reference/test_forces.py, as the figures below): it does not converge.
* ``"tangential"`` (default): the surface divergence from the renormalised gradient (Randles & Libersky
  1996; Bonet & Lok 1999) restricted to the tangent plane, where the band is well sampled:
  G_i = sum_j V_j (n^_j - n^_i) (x) grad_i W_ij,  M_i = sum_j V_j (x_j - x_i) (x) grad_i W_ij,
  kappa_i = -tr[(P M_i P)^+ (P G_i P)],  P = I - n^_i (x) n^_i  (the projector on the tangent plane;
  P M P has rank d - 1, so ^+ is its pseudo-inverse). For a linear n^ = A x, G = A M exactly, so it gives
  tr(P A P) wherever M does not mix the normal and tangent directions (a band symmetric about its tangent
  plane). On the same disks it gives 1.067, 1.032, 1.016 of 1/R (the band's inner particles lie at
  r < R, where the curvature of the colour field's level set is 1/r > 1/R). On balls of Fibonacci shells
  at R/dx = 8, 12, 16 it gives 0.967, 0.947, 0.996 of 2/R, where the kernel-mass correction gives 1.44,
  1.63, 1.27.

``normalise_delta = true``: the surface delta |n| must integrate to 1 across the interface (c_S goes from
1 to 0), but a free surface has no particles outside it, so c_S at the outermost particles is still about
one half and the thresholded band integrates to less. The force is divided by that integral,
D = sum_k |n(z_k)| dx over the rows z_k of a flat lattice half-space with |n| above the threshold
(computed once from the kernel, like the particle mass; ``delta_integral`` in the run's effect info).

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
        "curvature": Param("str", "mueller2003", doc="mueller2003 (-lap c / |n|) or normalised_normal (-div n^)",
                           choices=("mueller2003", "normalised_normal")),
        "divergence": Param("str", "tangential", doc="normalised_normal's correction for the band's truncated support",
                            choices=("tangential", "kernel_mass")),
        "normalise_delta": Param("bool", False, doc="divide by the lattice integral of the surface delta"),
    }

    def __init__(self, params, info):
        super().__init__(params, info)
        self.sigma = params["surface_tension"]
        self.threshold = params["threshold"] / info.support_radius  # 1/m
        self.rest_density = info.rest_density
        self.geometric = params["curvature"] == "normalised_normal"
        self.tangential = params["divergence"] == "tangential"
        self.delta_integral = self.lattice_delta_integral(info) if params["normalise_delta"] else 1.0

    def lattice_delta_integral(self, sim) -> float:
        """D = sum over rows k of |n_k| dx on a flat lattice half-space (z < 0, cell centres), volumes dx^d."""
        from ..smoothing_kernels import make_kernel

        dx, h, dim = sim.spacing, sim.support_radius, sim.dim
        kernel = make_kernel("poly6", h, dim)
        reach = int(np.ceil(h / dx)) + 1
        lateral = np.arange(-reach, reach + 1) * dx
        depth = -(np.arange(2 * reach + 2) + 0.5) * dx
        axes = [lateral] * (dim - 1) + [depth]
        grid = np.stack([g.ravel() for g in np.meshgrid(*axes, indexing="ij")], axis=1)
        total = 0.0
        for z in depth[: reach + 1]:
            probe = np.zeros(dim)
            probe[-1] = z
            r = probe - grid
            dist = np.sqrt((r**2).sum(axis=1))
            near = (dist < h) & (dist > 0)
            n = (dx**dim * kernel.gradient(r[near], dist[near])).sum(axis=0)
            norm = float(np.sqrt((n**2).sum()))
            if norm > self.threshold:
                total += norm * dx
        return total

    def info(self, fluid_mass: float) -> dict:
        info = {"delta_integral": self.delta_integral, "curvature": self.params["curvature"]}
        if self.geometric:
            info["divergence"] = self.params["divergence"]
        return info

    def acceleration(self, ctx):
        _, n, lap = ctx.colour_field
        norm = np.sqrt((n**2).sum(axis=1))
        surface = ctx.state.fluid & (norm > self.threshold)
        a = np.zeros_like(n)
        if self.geometric:
            kappa = self._geometric_curvature(ctx, n, norm, surface)
            a[surface] = self.sigma * kappa[surface, None] * n[surface] / (ctx.density[surface, None] * self.delta_integral)
            return a
        a[surface] = -self.sigma * lap[surface, None] * n[surface] / (norm[surface, None] * ctx.density[surface, None]
                                                                      * self.delta_integral)
        return a

    def _geometric_curvature(self, ctx, n, norm, surface):
        st = ctx.state
        pairs = ctx.fluid_pairs
        kernel = ctx.settings.colour_kernel
        nhat = np.zeros_like(n)
        nhat[surface] = n[surface] / norm[surface, None]
        volume = st.mass / ctx.density
        i, j = pairs.i, pairs.j
        use = surface[j]
        Vj = np.where(use, volume[j], 0.0)
        grad = kernel.gradient(pairs.r_ij, pairs.distance)
        if self.tangential:
            return self._tangential_curvature(pairs, Vj, nhat, grad, surface)
        div = pairs.sum(Vj * np.einsum("ij,ij->i", nhat[j] - nhat[i], grad))
        w0 = kernel.value(np.zeros(1))[0]
        w = kernel.value(pairs.distance)
        fluid_j = st.fluid[j]
        full = pairs.sum(np.where(fluid_j, volume[j], 0.0) * w, volume * w0)
        part = pairs.sum(Vj * w, volume * w0)
        return -div * np.divide(full, part, out=np.ones_like(full), where=part > 0)

    @staticmethod
    def _tangential_curvature(pairs, Vj, nhat, grad, surface):
        """kappa_i = -tr[(P M_i P)^+ (P G_i P)] (module docstring), 1/m, on the surface rows (0 elsewhere)."""
        i, j = pairs.i, pairs.j
        dim = nhat.shape[1]
        G = pairs.sum((Vj[:, None, None] * (nhat[j] - nhat[i])[:, :, None] * grad[:, None, :]).reshape(-1, dim * dim))
        M = pairs.sum((Vj[:, None, None] * (-pairs.r_ij)[:, :, None] * grad[:, None, :]).reshape(-1, dim * dim))
        G = G.reshape(-1, dim, dim)[surface]
        M = M.reshape(-1, dim, dim)[surface]
        P = np.eye(dim) - nhat[surface, :, None] * nhat[surface, None, :]
        # the tangent block's pseudo-inverse: P M P is singular along n^ by construction (and entirely where
        # i has no band neighbour), so the cut-off (relative; M is dimensionless, about I) drops that
        # direction, not a physical one
        Minv = np.linalg.pinv(P @ M @ P, rcond=1e-8)
        kappa = np.zeros(len(nhat))
        kappa[surface] = -np.einsum("nab,nba->n", Minv, P @ G @ P)
        return kappa

    def time_step_limits(self, ctx, coefficients):
        if self.sigma <= 0:
            return {}
        h = ctx.smoothing_length
        return {"capillary": float(np.sqrt(self.rest_density * h**3 / (2.0 * np.pi * self.sigma)))}
