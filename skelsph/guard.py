"""Run-time guard: a run that goes wrong stops at once, saying where, instead of writing garbage.

Every run (not only the tests) checks the state every ``guard.interval`` steps:

* every position, velocity, density and pressure is finite;
* no fluid particle moved more than ``max_displacement`` support radii in the last step
  (|v_i| dt; the acoustic CFL limit keeps it near 0.125 for C_cfl = 0.25, so 0.5 means the step has
  outrun the physics: a fixed dt above the CFL limit blows up exactly this way);
* rho_i / rho0 < ``max_density_ratio`` and rho_i > 0 on fluid particles;

and on every step that the adaptive time step does not collapse below ``min_dt`` (default: 1e-4 times
the first step; the last step, shortened to land on the end time, is exempt).

A failed check raises :class:`SimulationError` naming the step, time, quantity, particle and value.
The state of the last passed check is kept (``last_good``) so the run can write it before exiting.
The cost is a few vectorised passes over the particle arrays per check (benchmarks/test_guard_cost.py).
"""

from __future__ import annotations

import math

import numpy as np

from reference.params import Param, non_negative, positive

GUARD_SCHEMA = {
    "interval": Param("int", 10, doc="steps between state checks", check=positive),
    "max_displacement": Param("float", 0.5, doc="largest |v| dt in one step, in support radii (0: off)",
                              check=non_negative),
    "max_density_ratio": Param("float", 10.0, doc="fluid rho / rho0 must stay below this (0: off)",
                               check=non_negative),
    "min_dt": Param("float", 0.0, "s", "smallest accepted adaptive step (0: 1e-4 x the first step)",
                    check=non_negative),
}

AUTO_MIN_DT_FRACTION = 1e-4  # of the first step: a collapse by four orders of magnitude is a failure


class SimulationError(RuntimeError):
    """The run went wrong: ``step``, ``time`` (s), ``quantity``, ``particle`` (index or -1), ``value``."""

    def __init__(self, step: int, time: float, quantity: str, particle: int, value: float, reason: str):
        self.step, self.time, self.quantity, self.particle, self.value = step, time, quantity, particle, value
        self.reason = reason
        who = f"particle {particle}" if particle >= 0 else "the run"
        super().__init__(f"step {step}, t = {time:.6g} s: {quantity} of {who} = {value:.6g}: {reason}")

    def __reduce__(self):
        """Picklable with its fields, so a run that fails in a worker process reaches the caller as itself
        (not as a broken process pool)."""
        return (SimulationError, (self.step, self.time, self.quantity, self.particle, self.value, self.reason))

    def as_dict(self) -> dict:
        return {"step": self.step, "time": self.time, "quantity": self.quantity, "particle": self.particle,
                "value": self.value if math.isfinite(self.value) else str(self.value), "message": str(self)}


class RunGuard:
    def __init__(self, params: dict, sim):
        self.interval = params["interval"]
        self.max_displacement = params["max_displacement"] * sim.settings.support_radius  # m
        self.rest_density = sim.settings.eos.rest_density  # kg/m^3
        self.max_density = params["max_density_ratio"] * self.rest_density  # kg/m^3
        self.min_dt = params["min_dt"]
        self.fixed = sim.time_settings["step"] == "fixed"
        self.last_good = sim.state.copy()
        self.last_good_step = 0
        self.smallest_dt = math.inf

    def after_step(self, sim, dt: float, dt_chosen: float) -> None:
        """``dt`` the step taken, ``dt_chosen`` the one the time-step rule chose (before landing on t_end)."""
        if not self.fixed:
            if self.min_dt == 0.0:
                self.min_dt = AUTO_MIN_DT_FRACTION * dt_chosen
            self.smallest_dt = min(self.smallest_dt, dt_chosen)
            if dt_chosen < self.min_dt or not math.isfinite(dt_chosen):
                raise SimulationError(sim.n_steps, sim.state.time, "time step", -1, dt_chosen,
                                      f"collapsed below the floor {self.min_dt:.3g} s (governed by {sim.stats.limit})")
        if sim.n_steps % self.interval == 0:
            self.check(sim, dt)

    def check(self, sim, dt: float) -> None:
        st = sim.state
        for name in ("position", "velocity", "density", "pressure"):
            arr = getattr(st, name)
            if not np.isfinite(arr).all():
                bad = ~np.isfinite(arr.reshape(len(arr), -1)).all(axis=1)
                i = int(np.flatnonzero(bad)[0])
                value = float(np.ravel(arr[i])[~np.isfinite(np.ravel(arr[i]))][0])
                raise SimulationError(sim.n_steps, st.time, name, i, value, "is not finite")
        f = st.fluid
        v = st.velocity
        if self.max_displacement > 0 and dt > 0:
            speed2 = v[:, 0] ** 2
            for k in range(1, st.dim):
                speed2 += v[:, k] ** 2
            speed2[~f] = 0.0
            i = int(np.argmax(speed2))
            moved = math.sqrt(speed2[i]) * dt
            if moved > self.max_displacement:
                raise SimulationError(sim.n_steps, st.time, "displacement |v| dt", i, moved,
                                      f"exceeds {self.max_displacement:.3g} m (the step outran the CFL limit?)")
        if self.max_density > 0 and np.any(f):
            rho = np.where(f, st.density, self.rest_density)
            i = int(np.argmax(rho))
            if rho[i] >= self.max_density:
                raise SimulationError(sim.n_steps, st.time, "density", i, float(rho[i]),
                                      f"reached {rho[i] / self.rest_density:.3g} rho0 (limit {self.max_density:.3g} kg/m^3)")
            i = int(np.argmin(rho))
            if rho[i] <= 0.0:
                raise SimulationError(sim.n_steps, st.time, "density", i, float(rho[i]), "is not positive")
        self.last_good = st.copy()
        self.last_good_step = sim.n_steps

    def state_dict(self) -> dict:
        return {"min_dt": self.min_dt, "smallest_dt": self.smallest_dt, "last_good_step": self.last_good_step}

    def load_state_dict(self, d: dict, sim) -> None:
        self.min_dt, self.smallest_dt, self.last_good_step = d["min_dt"], d["smallest_dt"], d["last_good_step"]
        self.last_good = sim.state.copy()  # the checkpointed state passed the guard when it was written
