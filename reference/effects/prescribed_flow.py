"""A prescribed (kinematic) velocity field u(x, t): the particles are carried by it and nothing else.

Used with the ``kinematic_rk4`` integrator for advection tests (the particles carry a passive scalar,
the smoke density; the grid side solves dc/dt = -div(u c) with the same field, skelsph.eulerian):

* ``solid_body_rotation``: u = (2 pi / T) (-(y - y_c), x - x_c): one full turn in T.
* ``reversing_vortex`` (LeVeque 1996, the deformational flow on the unit square):
  u =  sin^2(pi x) sin(2 pi y) cos(pi t / T),  v = -sin^2(pi y) sin(2 pi x) cos(pi t / T);
  it shears a blob into a thin filament until T/2 and brings it back exactly at T.

Both are divergence-free, so the exact transported field at T equals the initial one. ``expressions``
gives the same fields as py-pde expressions in x, y and t.
"""

from __future__ import annotations

import math

import numpy as np

from ..params import Param, positive
from .base import Effect


class PrescribedFlow(Effect):
    name = "prescribed_flow"
    prescribes_velocity = True
    parameters = {
        "field": Param("str", doc="solid_body_rotation or reversing_vortex", choices=("solid_body_rotation", "reversing_vortex")),
        "period": Param("float", unit="s", doc="T: one turn, or the reversal time", check=positive),
        "center": Param("vector", None, "m", "rotation centre (solid_body_rotation)"),
    }

    def __init__(self, params, info):
        super().__init__(params, info)
        if info.dim != 2:
            raise ValueError("prescribed_flow fields are 2D")
        self.T = params["period"]
        self.field = params["field"]
        self.center = np.zeros(2) if params["center"] is None else np.asarray(params["center"], float)

    def velocity(self, x: np.ndarray, t: float) -> np.ndarray:
        u = np.empty_like(x)
        if self.field == "solid_body_rotation":
            w = 2.0 * math.pi / self.T
            u[:, 0] = -w * (x[:, 1] - self.center[1])
            u[:, 1] = w * (x[:, 0] - self.center[0])
        else:
            s = math.cos(math.pi * t / self.T)
            u[:, 0] = np.sin(math.pi * x[:, 0]) ** 2 * np.sin(2 * math.pi * x[:, 1]) * s
            u[:, 1] = -np.sin(math.pi * x[:, 1]) ** 2 * np.sin(2 * math.pi * x[:, 0]) * s
        return u

    def expressions(self) -> tuple[str, str]:
        if self.field == "solid_body_rotation":
            w = 2.0 * math.pi / self.T
            xc, yc = float(self.center[0]), float(self.center[1])
            return f"-{w!r} * (y - {yc!r})", f"{w!r} * (x - {xc!r})"
        return (f"sin(pi * x)**2 * sin(2 * pi * y) * cos(pi * t / {self.T!r})",
                f"-sin(pi * y)**2 * sin(2 * pi * x) * cos(pi * t / {self.T!r})")

    def speed_bound(self, length: float) -> float:
        if self.field == "solid_body_rotation":
            return 2.0 * math.pi / self.T * length / math.sqrt(2.0)
        return 1.0

    def acceleration(self, ctx):
        return np.zeros_like(ctx.state.position)
