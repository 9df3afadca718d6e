"""One time step: the algorithm in one screen.

    ctx   = StepContext(state)                     # pairs, density, pressure ... built on demand
    a     = sum(effect.acceleration(ctx))           # effects never share an accumulator
    dt    = min(time-step limits)                   # reference.timestep
    v, x  <- integrator(v, x, a, dt)                # fluid only; walls move with their velocity
    state <- constraints(state)                     # domain box

Integrators (equations.md §8):
* symplectic_euler: v <- v + dt a(x^n, v^n); [rho <- rho + dt drho/dt(x^n, v^{n+1})]; x <- x + dt v
  (SPlisHSPlasH WCSPH; the bracket only with the continuity density form)
* leapfrog_kdk: v^{n+1/2} = v^n + dt/2 a^n; x^{n+1} = x^n + dt v^{n+1/2};
  a^{n+1} = a(x^{n+1}, v* = v^{n+1/2} + dt/2 a^n); v^{n+1} = v^{n+1/2} + dt/2 a^{n+1}.
  It reuses a^{n+1} as the next step's a^n: one force evaluation per step; exact for constant a.
"""

from __future__ import annotations

import numpy as np

from .context import StepContext
from .timestep import choose_time_step


def evaluate_accelerations(sim, state) -> tuple[np.ndarray, StepContext]:
    """Sum of all declared effects' accelerations; zero on walls. Records density/pressure on state.
    With the continuity density form the integrator asks ``ctx.density_rate`` itself, at the velocity
    its scheme needs (the pairs stay those of this evaluation)."""
    ctx = StepContext(state, sim.settings)
    a = np.zeros_like(state.position)
    for effect in sim.effects:
        a += effect.acceleration(ctx)
    a[~state.fluid] = 0.0
    sim.stats.record(ctx)
    if "density" in ctx.computed:
        state.density = ctx.density
        state.pressure = ctx.pressure
    return a, ctx


def _continuity(sim, ctx) -> bool:
    return sim.settings.density_form == "continuity"


def step_symplectic_euler(sim, t_limit: float) -> float:
    state = sim.state
    a, ctx = evaluate_accelerations(sim, state)
    dt, sim.stats.limit = choose_time_step(ctx, sim.effects, a, sim.time_settings)
    sim.stats.dt_chosen = dt
    dt = min(dt, t_limit - state.time) if t_limit > state.time else dt
    f = state.fluid
    state.velocity[f] += dt * a[f]
    if _continuity(sim, ctx):
        # d rho/dt with the new velocities v^{n+1} on the pairs of x^n: the symplectic partner of the
        # kick (with v^n it would be forward Euler on the acoustic oscillator, which is unstable)
        state.density[f] += dt * ctx.density_rate[f]
    state.position += dt * state.velocity  # walls move with their prescribed velocity
    state.time += dt
    return dt


def step_leapfrog_kdk(sim, t_limit: float) -> float:
    state = sim.state
    if sim.previous_acceleration is None:
        sim.previous_acceleration, sim.previous_context = evaluate_accelerations(sim, state)
    a0, ctx0 = sim.previous_acceleration, sim.previous_context
    continuity = _continuity(sim, ctx0)
    rate0 = ctx0.density_rate if continuity else None  # at (x^n, v^n) before anything moves
    dt, sim.stats.limit = choose_time_step(ctx0, sim.effects, a0, sim.time_settings)
    sim.stats.dt_chosen = dt
    dt = min(dt, t_limit - state.time) if t_limit > state.time else dt
    f = state.fluid
    v_half = state.velocity.copy()
    v_half[f] += 0.5 * dt * a0[f]
    state.position += dt * v_half
    state.time += dt
    state.velocity = v_half.copy()
    state.velocity[f] += 0.5 * dt * a0[f]  # predictor v* for velocity-dependent forces
    if continuity:
        rho_half = state.density.copy()
        rho_half[f] += 0.5 * dt * rate0[f]
        state.density = rho_half.copy()
        state.density[f] += 0.5 * dt * rate0[f]  # predictor rho*
    a1, ctx1 = evaluate_accelerations(sim, state)
    if continuity:
        rho_half[f] += 0.5 * dt * ctx1.density_rate[f]  # at (x^{n+1}, v*), cached for the next step
        state.density = rho_half
    v_half[f] += 0.5 * dt * a1[f]
    state.velocity = v_half
    sim.previous_acceleration, sim.previous_context = a1, ctx1
    return dt


INTEGRATORS = {"symplectic_euler": step_symplectic_euler, "leapfrog_kdk": step_leapfrog_kdk}
