"""Wall boundaries: how wall particles get the density, pressure and velocity that fluid forces see.

Walls are represented once, as particles of kind WALL in the state and hence in the neighbour pairs;
every force then treats a wall neighbour like a fluid neighbour. This module decides the wall
particles' field values.

Chosen model: **Adami, Hu & Adams 2012** (JCP 231:7057), generalised wall boundary condition.
Why Adami rather than Akinci 2012: the extrapolated wall pressure balances the hydrostatic pressure
gradient (including gravity, eq. 27), which is what the hydrostatic-column and viscous-channel
validations measure; the same dummy particles give a no-slip condition for the viscous terms (needed
for Poiseuille/Couette) and work with any pressure-force form and either EOS. Akinci's mirrored
pressure is designed for rigid-fluid coupling in graphics and under-resolves the wall pressure.

Formulas (equations.md §9.3), with r_wf = x_w - x_f and W the density kernel:

* p_w = [sum_f p_f W_wf + (g - a_w) . sum_f rho_f r_wf W_wf] / sum_f W_wf         (Adami eq. 27)
* rho_w = EOS^-1(p_w)                                                             (Adami eq. 28)
* no-slip velocity for the viscous terms only: v~_w = 2 v_w - v^_w,
  v^_w = sum_f v_f W_wf / sum_f W_wf                                              (Adami eqs. 22-23)

A wall particle with no fluid neighbour keeps p_w = 0, rho_w = rho0 and v~_w = v_w.
"""

from __future__ import annotations

import numpy as np

from .state import ParticleKind


class BoundaryAdami2012:
    name = "adami2012"

    def __init__(self, body_acceleration, no_slip: bool = True):
        """body_acceleration(time) -> g (m/s^2), the body force the wall pressure must balance."""
        self.body_acceleration = body_acceleration
        self.no_slip = bool(no_slip)

    @staticmethod
    def _wall_fluid_pairs(ctx):
        pairs = ctx.pairs
        kind = ctx.state.kind
        sel = (kind[pairs.i] == ParticleKind.WALL) & (kind[pairs.j] == ParticleKind.FLUID)
        return pairs.i[sel], pairs.j[sel], pairs.r_ij[sel], pairs.distance[sel]

    def wall_pressure(self, ctx, fluid_density, fluid_pressure, body_force: bool = True):
        """A copy of ``fluid_pressure`` (Pa) with the wall entries of Adami eq. 27 (0 without a fluid
        neighbour); ``body_force = False`` drops the (g - a_w) term (a pressure that balances no body force,
        as the divergence pressure of reference.steppers.dfsph)."""
        w, f, r_wf, dist = self._wall_fluid_pairs(ctx)
        n = ctx.state.n
        W = ctx.density_kernel.value(dist)
        sum_w = np.bincount(w, weights=W, minlength=n)
        sum_p = np.bincount(w, weights=fluid_pressure[f] * W, minlength=n)
        if body_force:  # (g - a_w) . r_wf rho_f W ; walls are not accelerated here (a_w = 0)
            g_dot_r = r_wf @ self.body_acceleration(ctx.state.time)
            sum_p = sum_p + np.bincount(w, weights=fluid_density[f] * g_dot_r * W, minlength=n)
        wall = ~ctx.state.fluid
        has = wall & (sum_w > 0.0)
        p = fluid_pressure.copy()
        p[wall] = 0.0
        p[has] = sum_p[has] / sum_w[has]
        return p

    def wall_pressure_density(self, ctx, fluid_density, fluid_pressure):
        """Fill wall entries of (density, pressure) arrays in place; fluid entries are left as given."""
        p = self.wall_pressure(ctx, fluid_density, fluid_pressure)
        wall = ~ctx.state.fluid
        rho = fluid_density.copy()
        if ctx.eos.clamp_negative:
            p[wall] = np.maximum(p[wall], 0.0)
        rho[wall] = ctx.eos.density(p[wall])
        return rho, p

    def viscous_velocity(self, ctx):
        """Velocity seen by the viscous terms: fluid as is, walls 2 v_w - v^_w (no-slip) or v_w."""
        v = ctx.state.velocity
        if not self.no_slip:
            return v
        w, f, _, dist = self._wall_fluid_pairs(ctx)
        n = ctx.state.n
        W = ctx.density_kernel.value(dist)
        sum_w = np.bincount(w, weights=W, minlength=n)
        v_hat = np.stack([np.bincount(w, weights=v[f, k] * W, minlength=n) for k in range(v.shape[1])], axis=1)
        out = v.copy()
        has = (~ctx.state.fluid) & (sum_w > 0.0)
        out[has] = 2.0 * v[has] - v_hat[has] / sum_w[has, None]
        return out


BOUNDARIES = {"adami2012": BoundaryAdami2012}
