"""Steppers: how a simulation advances one step, one class per pressure solver, behind one protocol.

A case's ``[pressure_solver] type`` names its stepper in ``STEPPERS``:

  weakly_compressible  the equation of state and a pressure effect, an explicit integrator
                       (reference.steppers.weakly_compressible)
  dfsph                the divergence-free solver of Bender & Koschier (reference.steppers.dfsph)

A stepper is built from the case's pressure_solver table, the rest density (kg/m^3), the spacing (m),
the density kernel, the dimension, the time integrator's name and the parts a variant compiles for it
(``Variant.stepper_parts``: DFSPH's operators, reference.steppers.dfsph_operators), and then only asked
for what ``Stepper`` declares (after SPlisHSPlasH's TimeStep subclasses, one per pressure solver).
"""

from __future__ import annotations

from typing import Protocol, runtime_checkable

from .dfsph import DivergenceFreeSPH
from .dfsph_operators import DFSPHOperators
from .weakly_compressible import WeaklyCompressible


@runtime_checkable
class Stepper(Protocol):
    name: str
    incompressible: bool  # True: the pressure is solved for (no equation-of-state pressure effect)

    def step(self, sim, t_limit: float) -> float:
        """Advance ``sim`` by one step, never past ``t_limit`` (s); return the step taken (s)."""

    def state_dict(self) -> dict:
        """What the next steps depend on beyond the simulation's own state (checkpoints)."""

    def load_state_dict(self, d: dict) -> None:
        """Put back what ``state_dict`` saved."""

    def summary(self) -> dict | None:
        """The stepper's figures for metrics.json (iterations, errors), or None."""


STEPPERS: dict[str, type] = {cls.name: cls for cls in (WeaklyCompressible, DivergenceFreeSPH)}

__all__ = ["STEPPERS", "Stepper", "DFSPHOperators", "DivergenceFreeSPH", "WeaklyCompressible"]
