"""Validator: Gravity only: every particle follows x0 + v0 t + g t^2/2 (analytic.free_fall)."""

from __future__ import annotations


import numpy as np

from reference.params import Param
from skelsph import analytic

from .base import Validator, register


@register
class FreeFallExact(Validator):
    """Gravity only: every particle follows x0 + v0 t + g t^2/2 (analytic.free_fall)."""

    name = "free_fall_exact"
    parameters = {"gravity": Param("vector", None, "m/s^2", "g of the exact solution, stated apart from the "
                                   "gravity effect so a wrong g in the effect is caught (default: the effect's)")}
    metrics = ("position_rel_error", "velocity_rel_error", "neighbour_searches")

    def __init__(self, params, case):
        super().__init__(params, case)
        self.initial = None

    def observe(self, sim):
        if self.initial is None:
            self.initial = (sim.state.position.copy(), sim.state.velocity.copy(), sim.state.time)
        return {"t": sim.state.time}

    def evaluate(self, sim, history, companions):
        x0, v0, t0 = self.initial
        g = np.asarray(self.params["gravity"]) if self.params["gravity"] is not None else \
            sim.effect("gravity").g
        t = sim.state.time - t0
        x, v = analytic.free_fall(x0, v0, g, t)
        f = sim.state.fluid
        dx = np.abs(sim.state.position[f] - x[f]).max() / np.abs(x[f]).max()
        dv = np.abs(sim.state.velocity[f] - v[f]).max() / np.abs(v[f]).max()
        return {"position_rel_error": float(dx), "velocity_rel_error": float(dv),
                "neighbour_searches": float(sim.stats.neighbour_searches)}
