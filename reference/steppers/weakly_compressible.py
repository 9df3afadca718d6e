"""The weakly compressible stepper: the pressure from an equation of state and a declared pressure effect,
the step by one of the explicit integrators of reference.integrate (symplectic Euler, leapfrog KDK).

It holds nothing between steps that the simulation does not (leapfrog's a^n lives on the simulation, in
its checkpoints), so its own state is empty.
"""

from __future__ import annotations

from ..integrate import INTEGRATORS


class WeaklyCompressible:
    """One step of ``integrator`` (a key of reference.integrate.INTEGRATORS)."""

    name = "weakly_compressible"
    incompressible = False

    def __init__(self, params: dict, rest_density: float, spacing: float, density_kernel, dim: int,
                 integrator: str = "symplectic_euler", parts: dict | None = None):
        self.integrator = integrator
        self._step = INTEGRATORS[integrator]

    def step(self, sim, t_limit: float) -> float:
        return self._step(sim, t_limit)

    def state_dict(self) -> dict:
        return {}

    def load_state_dict(self, d: dict) -> None:
        pass

    def summary(self) -> dict | None:
        return None
