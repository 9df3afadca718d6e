"""Particle state: positions, velocities, masses and kinds of all SPH particles.

Fluid and wall (boundary) particles share one state so that boundaries enter the neighbour pairs once
(architecture: "Boundaries are represented once"). Skeletal control particles are *not* part of it.

Units: position m, velocity m/s, mass kg, time s.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from enum import IntEnum

import numpy as np


class ParticleKind(IntEnum):
    """Kind of an SPH particle, stored as a small integer in ``ParticleState.kind``."""

    FLUID = 0
    WALL = 1


@dataclass
class ParticleState:
    """All SPH particles at one instant.

    Attributes
    ----------
    position : (n, d) float64 array, m
    velocity : (n, d) float64 array, m/s (walls: their prescribed velocity)
    mass : (n,) float64 array, kg
    kind : (n,) int8 array of :class:`ParticleKind` values
    time : float, s
    density : (n,) float64 array, kg/m^3, last computed density (diagnostic, written to output)
    pressure : (n,) float64 array, Pa, last computed pressure (diagnostic, written to output)
    scalar : (n,) float64 array, a passive scalar carried by the particles (temperature, smoke
        concentration; its unit is the case's), changed only by effects with a ``scalar_rate``
    """

    position: np.ndarray
    velocity: np.ndarray
    mass: np.ndarray
    kind: np.ndarray
    time: float = 0.0
    density: np.ndarray = field(default=None)  # type: ignore[assignment]
    pressure: np.ndarray = field(default=None)  # type: ignore[assignment]
    scalar: np.ndarray = field(default=None)  # type: ignore[assignment]

    def __post_init__(self) -> None:
        self.position = np.ascontiguousarray(self.position, dtype=np.float64)
        self.velocity = np.ascontiguousarray(self.velocity, dtype=np.float64)
        self.mass = np.ascontiguousarray(self.mass, dtype=np.float64)
        self.kind = np.ascontiguousarray(self.kind, dtype=np.int8)
        n = len(self.position)
        if self.position.ndim != 2 or self.position.shape[1] not in (2, 3):
            raise ValueError(f"position must be (n, 2) or (n, 3), got {self.position.shape}")
        for name in ("velocity",):
            if getattr(self, name).shape != self.position.shape:
                raise ValueError(f"{name} shape {getattr(self, name).shape} != position shape")
        for name in ("mass", "kind"):
            if getattr(self, name).shape != (n,):
                raise ValueError(f"{name} must have shape ({n},)")
        if self.density is None:
            self.density = np.zeros(n)
        if self.pressure is None:
            self.pressure = np.zeros(n)
        if self.scalar is None:
            self.scalar = np.zeros(n)

    @property
    def n(self) -> int:
        return len(self.position)

    @property
    def dim(self) -> int:
        return self.position.shape[1]

    @property
    def fluid(self) -> np.ndarray:
        """Boolean mask of fluid particles."""
        return self.kind == ParticleKind.FLUID

    @property
    def n_fluid(self) -> int:
        return int(np.count_nonzero(self.fluid))

    def copy(self) -> "ParticleState":
        return ParticleState(
            self.position.copy(), self.velocity.copy(), self.mass.copy(), self.kind.copy(),
            float(self.time), self.density.copy(), self.pressure.copy(), self.scalar.copy(),
        )
