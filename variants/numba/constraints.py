"""Compiled twin of reference.constraints.DomainBox (same rule, one pass over the particles):
periodic axes wrap every particle into [lower, upper); on bounded axes a fluid particle outside the box
is put back on the face it crossed, its velocity set to zero and it is counted as having left."""

from __future__ import annotations

import numpy as np

from reference.constraints import DomainBox

from .jit import njit_parallel, prange


@njit_parallel
def _domain_box(x, v, fluid, lower, upper, periodic, lengths, left):
    n, d = x.shape
    for i in prange(n):
        out = False
        for k in range(d):
            if periodic[k]:
                x[i, k] = lower[k] + np.mod(x[i, k] - lower[k], lengths[k])
            elif fluid[i]:
                if x[i, k] < lower[k]:
                    x[i, k] = lower[k]
                    out = True
                elif x[i, k] > upper[k]:
                    x[i, k] = upper[k]
                    out = True
        if out:
            left[i] = True
            for k in range(d):
                v[i, k] = 0.0


class DomainBoxNumba(DomainBox):
    def apply(self, state) -> None:
        if self.left is None:
            self.left = np.zeros(state.n, dtype=bool)
        _domain_box(state.position, state.velocity, state.fluid, self.lower, self.upper, self.periodic,
                    self.lengths, self.left)


def adapt_constraints(constraints: list) -> list:
    """The constraints with compiled twins swapped in (same parameters and state)."""
    out = []
    for c in constraints:
        if type(c) is DomainBox:
            twin = DomainBoxNumba(c.lower, c.upper, c.periodic)
            twin.left = c.left  # the particles that left so far (a resumed run's)
            c = twin
        out.append(c)
    return out
