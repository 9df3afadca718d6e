"""Constraints: maps state -> state applied after each step (they never add accelerations).

DomainBox: periodic axes wrap positions into [lower, upper); on bounded axes a fluid particle that
leaves the box is put back on its face with zero velocity and counted as having left the domain
(so mass is conserved and the count is reported in metrics.json).
"""

from __future__ import annotations

import numpy as np


class DomainBox:
    name = "domain_box"

    def __init__(self, lower, upper, periodic):
        self.lower = np.asarray(lower, dtype=np.float64)
        self.upper = np.asarray(upper, dtype=np.float64)
        self.periodic = np.asarray(periodic, dtype=bool)
        self.lengths = np.where(self.periodic, self.upper - self.lower, 0.0)
        self.left: np.ndarray | None = None  # particles that ever left (boolean mask)

    def apply(self, state) -> None:
        x, v = state.position, state.velocity
        if self.left is None:
            self.left = np.zeros(state.n, dtype=bool)
        for k in np.flatnonzero(self.periodic):
            x[:, k] = self.lower[k] + np.mod(x[:, k] - self.lower[k], self.lengths[k])
        bounded = ~self.periodic
        below = (x < self.lower) & bounded
        above = (x > self.upper) & bounded
        out = (below | above).any(axis=1) & state.fluid
        if np.any(out):
            self.left |= out
            x[:] = np.where(below & state.fluid[:, None], self.lower, x)
            x[:] = np.where(above & state.fluid[:, None], self.upper, x)
            v[out] = 0.0

    @property
    def n_left(self) -> int:
        return 0 if self.left is None else int(self.left.sum())
