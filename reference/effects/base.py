"""The effect contract: a named physical term that returns an acceleration.

An effect never zeroes or owns a shared accumulator: ``advance()`` sums ``acceleration(ctx)`` over the
effects a case declares. Shared intermediates come from the StepContext. ``time_step_limits`` returns
the stability limits this effect imposes (seconds), which ``reference.timestep`` combines.
"""

from __future__ import annotations

import numpy as np

from ..params import Param


class Effect:
    name: str = "effect"
    parameters: dict[str, Param] = {}

    def __init__(self, params: dict, sim):
        """``params``: resolved parameters (see ``parameters``); ``sim``: a SimulationInfo with dim,
        rest_density, support_radius and the settings the effect may need."""
        self.params = params
        self.dim = sim.dim

    def acceleration(self, ctx) -> np.ndarray:
        raise NotImplementedError

    def time_step_limits(self, ctx, coefficients) -> dict[str, float]:
        return {}

    def __repr__(self):
        return f"{type(self).__name__}({self.params})"
