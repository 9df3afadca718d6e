"""Neighbour pairs within the support radius, found with scipy's cKDTree.

Returns a *full*, directed pair list: every unordered pair {i, j} with 0 < |x_i - x_j| < support_radius
appears twice, as (i, j) and (j, i), so a sum over neighbours j of particle i is one ``bincount`` on ``i``.

Self pairs are handled here, once: they are **excluded** from the list (force sums exclude j = i and
grad W(0) = 0 for every kernel used), and :meth:`Pairs.sum` adds a per-particle self term for the
sums that include j = i (density, colour field, Shepard averages; equations.md §0).

Periodic axes use the minimum-image convention; cKDTree's ``boxsize`` gives the periodic search.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree


@dataclass(frozen=True)
class Pairs:
    """Directed neighbour pairs (self pairs excluded).

    i, j : (m,) int64 arrays of particle indices
    r_ij : (m, d) float64 array, x_i - x_j with the minimum image on periodic axes, m
    distance : (m,) float64 array, |r_ij|, m
    n : number of particles in the state the pairs were built for
    """

    i: np.ndarray
    j: np.ndarray
    r_ij: np.ndarray
    distance: np.ndarray
    n: int

    def sum(self, pair_values: np.ndarray, self_values: np.ndarray | None = None) -> np.ndarray:
        """sum_j pair_values[(i, j)] for every particle i, plus ``self_values[i]`` for the j = i term.

        ``pair_values`` is (m,) or (m, d); the result is (n,) or (n, d).
        """
        pair_values = np.asarray(pair_values)
        if pair_values.ndim == 1:
            out = np.bincount(self.i, weights=pair_values, minlength=self.n)
        else:
            out = np.stack(
                [np.bincount(self.i, weights=pair_values[:, k], minlength=self.n) for k in range(pair_values.shape[1])],
                axis=1,
            )
        if self_values is not None:
            out = out + self_values
        return out

    @property
    def count(self) -> int:
        return len(self.i)


def find_pairs(
    position: np.ndarray,
    support_radius: float,
    periodic_lengths: np.ndarray | None = None,
    periodic_lower: np.ndarray | None = None,
    active: np.ndarray | None = None,
) -> Pairs:
    """All directed pairs (i, j), i != j, with |x_i - x_j| < support_radius.

    periodic_lengths : (d,) array; entry > 0 marks a periodic axis of that period (m), 0 a bounded axis.
    periodic_lower : (d,) lower corner of the periodic box (m); positions must be wrapped into it.
    active : optional (n,) boolean mask; pairs of two inactive particles are dropped (the StepContext
        passes the fluid mask: no quantity is ever built from a wall-wall pair).
    """
    position = np.asarray(position, dtype=np.float64)
    n, d = position.shape
    periodic = periodic_lengths is not None and np.any(np.asarray(periodic_lengths) > 0)
    if periodic:
        lengths = np.asarray(periodic_lengths, dtype=np.float64)
        lower = np.zeros(d) if periodic_lower is None else np.asarray(periodic_lower, dtype=np.float64)
        shifted = position - lower
        lo = shifted.min(axis=0)
        boxsize = np.empty(d)
        for k in range(d):
            if lengths[k] > 0:
                boxsize[k] = lengths[k]
                shifted[:, k] = np.mod(shifted[:, k], lengths[k])
            else:
                # a bounded axis: a box so large that nothing wraps around it
                shifted[:, k] -= lo[k]
                boxsize[k] = shifted[:, k].max() + 2.0 * support_radius + 1.0
        # cKDTree needs data in [0, L): guard against mod returning exactly L by rounding
        shifted = np.where(shifted >= boxsize, 0.0, shifted)
        tree = cKDTree(shifted, boxsize=boxsize)
    else:
        tree = cKDTree(position)
    half = tree.query_pairs(support_radius, output_type="ndarray")
    a, b = half[:, 0].astype(np.int64), half[:, 1].astype(np.int64)
    if active is not None:
        used = active[a] | active[b]
        a, b = a[used], b[used]
    r_ab = position[a] - position[b]
    if periodic:
        for k in range(d):
            if lengths[k] > 0:
                r_ab[:, k] -= lengths[k] * np.round(r_ab[:, k] / lengths[k])
    dist_ab = np.sqrt(np.einsum("ij,ij->i", r_ab, r_ab))
    keep = dist_ab < support_radius  # query_pairs includes r == support_radius, where W = 0 anyway
    if not np.all(keep):
        a, b, r_ab, dist_ab = a[keep], b[keep], r_ab[keep], dist_ab[keep]
    # the mirrored pair (b, a) has r_ba = -r_ab and the same distance
    return Pairs(
        i=np.concatenate([a, b]),
        j=np.concatenate([b, a]),
        r_ij=np.concatenate([r_ab, -r_ab]),
        distance=np.concatenate([dist_ab, dist_ab]),
        n=n,
    )
