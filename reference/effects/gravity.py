"""Uniform gravity: a_i = g (paper S4, Müller 2003 §3.4 'external forces').

Optional linear ramp over ``ramp_time`` (a_i = g min(1, (t - start_time)/ramp_time)), a standard way
to start a resting column without an acoustic shock (Adami et al. 2012 §4), and an optional
``start_time`` before which gravity is off (e.g. while a control holds a shape). Needs no neighbours.
"""

from __future__ import annotations

import numpy as np

from ..params import Param, non_negative
from .base import Effect


class Gravity(Effect):
    name = "gravity"
    parameters = {
        "acceleration": Param("vector", unit="m/s^2", doc="gravitational acceleration g"),
        "ramp_time": Param("float", 0.0, "s", "time over which g ramps linearly from 0", check=non_negative),
        "start_time": Param("float", 0.0, "s", "gravity acts from this time on", check=non_negative),
    }

    def __init__(self, params, info):
        super().__init__(params, info)
        self.g = np.asarray(params["acceleration"], dtype=np.float64)
        self.ramp_time = params["ramp_time"]
        self.start_time = params["start_time"]

    def factor(self, time: float) -> float:
        if time < self.start_time:
            return 0.0
        if self.ramp_time <= 0.0:
            return 1.0
        return min(1.0, (time - self.start_time) / self.ramp_time)

    def acceleration(self, ctx):
        return np.broadcast_to(self.g * self.factor(ctx.state.time), ctx.state.position.shape)
