"""Particle shifting (Lind, Xu, Stansby & Rogers 2012; the coefficient of Sun, Colagrossi, Marrone &
Zhang 2017, the delta+-SPH).

Particles in a shear flow string out along streamlines; the disorder adds numerical dissipation (the
Taylor-Green vortex decays far too fast with plain WCSPH). Shifting moves each fluid particle a small
distance down its concentration gradient after every step, back towards a uniform distribution:

  grad C_i = sum_j V_j [1 + R (W_ij / W(dx))^n] grad_i W_ij          (Lind 2012 eq. 8, the tensile term R, n)
  dr_i    = -C_s Ma (2 h^)^2 grad C_i,   Ma = U_ref / c              (Sun 2017: C_s = the CFL number, 0.2)

with V_j = m_j / rho_j, h^ the smoothing length, W the density kernel, R = 0.2 and n = 4, and the shift
capped at ``max_shift`` x dx (Sun 2017: 0.2 dx). The shift is applied after the drift (it is not an
acceleration: ``acceleration`` is zero) from the step's own neighbour pairs. With ``correct_velocity``
the velocity is carried to the shifted position by the first-order Taylor step of Lind 2012 (§3.2),

  u_i <- u_i + (dr_i . grad) u_i,   (dr_i . grad) u_i = sum_j V_j (u_j - u_i) (grad_i W_ij . dr_i),

without it a shifted particle keeps the velocity of the place it left, which in a shear flow is noise.
No free-surface treatment: the declared cases are fully periodic.
"""

from __future__ import annotations

import numpy as np

from ..params import Param, positive
from .base import Effect


class ParticleShiftingSun2017(Effect):
    name = "particle_shifting_sun2017"
    parameters = {
        "reference_speed": Param("float", unit="m/s", doc="U_ref of the Mach number U_ref / c", check=positive),
        "coefficient": Param("float", 0.2, doc="C_s", check=positive),
        "tensile_r": Param("float", 0.2, doc="R of the tensile term"),
        "tensile_n": Param("float", 4.0, doc="n of the tensile term"),
        "max_shift": Param("float", 0.2, doc="cap on |dr| in spacings", check=positive),
        "correct_velocity": Param("bool", True, doc="Taylor-correct u to the shifted position (Lind 2012)"),
    }

    def __init__(self, params, info):
        super().__init__(params, info)
        self.spacing = info.spacing
        self.smoothing_length = 0.5 * info.support_radius

    def acceleration(self, ctx):
        return np.zeros_like(ctx.state.position)

    def shift(self, ctx, velocity: np.ndarray) -> np.ndarray:
        """dr (n, d) in m from the pairs of this step; zero on walls. With ``correct_velocity`` the
        integrator's current ``velocity`` (n, d) is Taylor-corrected to the shifted positions in place."""
        st = ctx.state
        pairs = ctx.fluid_pairs
        kernel = ctx.density_kernel
        grad = ctx.kernel_gradient(kernel)
        volume = st.mass / ctx.density
        w = kernel.value(pairs.distance)
        w_dx = float(kernel.value(np.array([self.spacing]))[0])
        p = self.params
        factor = 1.0 + p["tensile_r"] * (w / w_dx) ** p["tensile_n"]
        grad_c = pairs.sum((volume[pairs.j] * factor)[:, None] * grad)
        c = float(ctx.eos.sound_speed)
        mach = p["reference_speed"] / c
        dr = -p["coefficient"] * mach * (2.0 * self.smoothing_length) ** 2 * grad_c
        cap = p["max_shift"] * self.spacing
        norm = np.sqrt((dr**2).sum(axis=1))
        over = norm > cap
        dr[over] *= (cap / norm[over])[:, None]
        dr[~st.fluid] = 0.0
        if p["correct_velocity"]:
            # the pairs are those of x^n; the velocity is the step's new one (the kick came first)
            dots = np.einsum("md,md->m", grad, dr[pairs.i])
            du = pairs.sum((volume[pairs.j] * dots)[:, None] * (velocity[pairs.j] - velocity[pairs.i]))
            du[~st.fluid] = 0.0
            velocity += du
        return dr
