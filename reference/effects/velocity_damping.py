"""Damped relaxation: a_i = -zeta v_i for t < release_time, 0 afterwards.

Used to settle an initial condition (e.g. a hydrostatic column leaving its square start lattice)
before the physics is measured; Monaghan 1994 (JCP 110:399, §5) relaxes initial states this way.
A case that declares it must measure after ``release_time``, when the term is off.
Parameters: zeta in 1/s, release_time in s. Needs no neighbours.
"""

from __future__ import annotations

import numpy as np

from ..params import Param, non_negative, positive
from .base import Effect


class VelocityDamping(Effect):
    name = "velocity_damping"
    parameters = {
        "rate": Param("float", unit="1/s", doc="zeta", check=positive),
        "release_time": Param("float", unit="s", doc="damping acts only before this time", check=non_negative),
    }

    def __init__(self, params, info):
        super().__init__(params, info)
        self.rate = params["rate"]
        self.release_time = params["release_time"]

    def acceleration(self, ctx):
        if ctx.state.time >= self.release_time:
            return np.zeros_like(ctx.state.velocity)
        return -self.rate * ctx.state.velocity

    def time_step_limits(self, ctx, coefficients):
        # explicit damping is stable for dt * zeta < 1 (keep it well below)
        return {"damping": 0.5 / self.rate} if ctx.state.time < self.release_time else {}
