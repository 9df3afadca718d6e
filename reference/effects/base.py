"""The effect contract: a named physical term that returns an acceleration.

An effect never zeroes or owns a shared accumulator: the integrator sums ``acceleration(ctx)`` over the
effects a case declares. Shared intermediates come from the StepContext. Every other hook an effect may
have is declared here with a default that does nothing, so the integrator, the run loop and the suite
call them without asking what an effect is:

  time_step_limits(ctx, coefficients)  stability limits this effect imposes (s; reference.timestep)
  scalar_rate(ctx)                     d(scalar)/dt per particle, or None (heat conduction)
  shift(ctx, velocity)                 displacement after the drift (m), or None (particle shifting)
  prescribes_velocity, velocity(x, t)  a kinematic velocity field u(x, t) (m/s; the kinematic integrator)
  info(fluid_mass)                     a dict for metrics.json (effects_info), or None
  state_dict(), load_state_dict(d)     the effect's own mutable state, for checkpoints
  warm(dim)                            prepare before the run whatever the first step would (a compiled
                                       variant compiles its loops here, so compilation is not step time)
"""

from __future__ import annotations

import numpy as np

from ..params import Param


class Effect:
    name: str = "effect"
    parameters: dict[str, Param] = {}
    prescribes_velocity: bool = False  # True: velocity(x, t) is a kinematic field (prescribed_flow)

    def __init__(self, params: dict, info):
        """``params``: resolved parameters (see ``parameters``); ``info``: a SimulationInfo with dim,
        rest_density, support_radius and the settings the effect may need."""
        self.params = params
        self.dim = info.dim

    def acceleration(self, ctx) -> np.ndarray:
        raise NotImplementedError

    def time_step_limits(self, ctx, coefficients) -> dict[str, float]:
        return {}

    def scalar_rate(self, ctx) -> np.ndarray | None:
        return None

    def shift(self, ctx, velocity: np.ndarray) -> np.ndarray | None:
        return None

    def velocity(self, x: np.ndarray, t: float) -> np.ndarray:
        raise NotImplementedError(f"{self.name} prescribes no velocity field")

    def info(self, fluid_mass: float) -> dict | None:
        return None

    def state_dict(self) -> dict:
        return {}

    def warm(self, dim: int) -> None:
        pass

    def load_state_dict(self, d: dict) -> None:
        pass

    def __repr__(self):
        return f"{type(self).__name__}({self.params})"
