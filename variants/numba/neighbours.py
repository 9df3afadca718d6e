"""Neighbour search: a cell-linked list with a counting sort, giving CSR neighbour lists.

Particles are binned into cells at least one support radius wide (a counting sort: cell counts, their
prefix sums, then one scatter), so every neighbour of a particle lies in its own or an adjacent cell
(3^d cells). Two passes over the particles (prange): count the neighbours of each, then, from the prefix
sums of the counts, write them. Row i of the CSR lists (``offsets[i]:offsets[i+1]``) holds j, r_ij and
|r_ij| for every j != i with |r_ij| < H, in cell order. Periodic axes wrap (minimum image, as the
reference); a periodic axis shorter than three cells visits each of its cells once. Pairs of two
inactive particles (wall-wall) are left out, as in reference.neighbours.find_pairs.

The rows are in the reference particle order (the state is never permuted), so the variant takes and
returns the reference state unchanged; ``to_pairs`` gives the reference's Pairs of the same set.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from reference.neighbours import Pairs

from .jit import REAL, njit, njit_parallel, prange


@dataclass
class CSR:
    offsets: np.ndarray   # (n + 1,) int64
    j: np.ndarray         # (m,) int64
    r_ij: np.ndarray      # (m, d) m
    distance: np.ndarray  # (m,) m

    def to_pairs(self) -> Pairs:
        n = len(self.offsets) - 1
        i = np.repeat(np.arange(n, dtype=np.int64), np.diff(self.offsets))
        return Pairs(i=i, j=self.j, r_ij=self.r_ij.astype(np.float64, copy=False),
                     distance=self.distance.astype(np.float64, copy=False), n=n)


@njit
def _bin(position, lower, cell, ncell, periodic, length):
    """Cell of each particle (linear index) and the counting sort: start of each cell, particles by cell."""
    n, d = position.shape
    cells = np.empty(n, np.int64)
    for p in range(n):
        c = 0
        stride = 1
        for k in range(d):
            x = position[p, k] - lower[k]
            if periodic[k]:
                x = x - length[k] * np.floor(x / length[k])
            ck = int(x / cell[k])
            if ck >= ncell[k]:
                ck = ncell[k] - 1
            if ck < 0:
                ck = 0
            c += ck * stride
            stride *= ncell[k]
        cells[p] = c
    total = 1
    for k in range(d):
        total *= ncell[k]
    start = np.zeros(total + 1, np.int64)
    for p in range(n):
        start[cells[p] + 1] += 1
    for c in range(total):
        start[c + 1] += start[c]
    fill = start[:-1].copy()
    order = np.empty(n, np.int64)
    for p in range(n):
        order[fill[cells[p]]] = p
        fill[cells[p]] += 1
    return cells, start, order


@njit
def _axis_range(c, nc, periodic):
    """Cell offsets to visit along one axis: -1..1, or every cell once on a periodic axis of < 3 cells."""
    if periodic and nc < 3:
        return -c, nc - 1 - c
    return -1, 1


@njit
def _visit(i, position, support2, ncell, periodic, length, cells, start, order, active, out_j, out_r, out_d, base,
           write):
    """Count (write = False) or write the neighbours of particle i; returns the count."""
    d = position.shape[1]
    n0 = ncell[0]
    n1 = ncell[1]
    n2 = ncell[2] if d == 3 else 1
    rem = cells[i]
    c0 = rem % n0
    rem //= n0
    c1 = rem % n1
    c2 = rem // n1 if d == 3 else 0
    p0, p1 = periodic[0], periodic[1]
    p2 = periodic[2] if d == 3 else False
    lo0, hi0 = _axis_range(c0, n0, p0)
    lo1, hi1 = _axis_range(c1, n1, p1)
    lo2, hi2 = _axis_range(c2, n2, p2) if d == 3 else (0, 0)
    xi0 = position[i, 0]
    xi1 = position[i, 1]
    xi2 = position[i, 2] if d == 3 else 0.0
    L0, L1 = length[0], length[1]
    L2 = length[2] if d == 3 else 0.0
    act_i = active[i]
    count = 0
    for o2 in range(lo2, hi2 + 1):
        k2 = c2 + o2
        if p2:
            k2 %= n2
        elif k2 < 0 or k2 >= n2:
            continue
        for o1 in range(lo1, hi1 + 1):
            k1 = c1 + o1
            if p1:
                k1 %= n1
            elif k1 < 0 or k1 >= n1:
                continue
            for o0 in range(lo0, hi0 + 1):
                k0 = c0 + o0
                if p0:
                    k0 %= n0
                elif k0 < 0 or k0 >= n0:
                    continue
                c = k0 + n0 * (k1 + n1 * k2)
                for s in range(start[c], start[c + 1]):
                    j = order[s]
                    if j == i or not (act_i or active[j]):
                        continue
                    r0 = xi0 - position[j, 0]
                    if p0:
                        r0 -= L0 * np.round(r0 / L0)
                    r1 = xi1 - position[j, 1]
                    if p1:
                        r1 -= L1 * np.round(r1 / L1)
                    r2 = 0.0
                    if d == 3:
                        r2 = xi2 - position[j, 2]
                        if p2:
                            r2 -= L2 * np.round(r2 / L2)
                    dist2 = r0 * r0 + r1 * r1 + r2 * r2
                    if dist2 < support2:
                        if write:
                            q = base + count
                            out_j[q] = j
                            out_r[q, 0] = r0
                            out_r[q, 1] = r1
                            if d == 3:
                                out_r[q, 2] = r2
                            out_d[q] = np.sqrt(dist2)
                        count += 1
    return count


@njit_parallel
def _search(position, support, ncell, periodic, length, cells, start, order, active):
    """Two passes in cell order (neighbouring particles are processed together): count, then write."""
    n, d = position.shape
    support2 = support * support
    counts = np.zeros(n, np.int64)
    dummy_j = np.zeros(0, np.int64)
    dummy_r = np.zeros((0, d), position.dtype)
    dummy_d = np.zeros(0, position.dtype)
    for s in prange(n):
        i = order[s]
        counts[i] = _visit(i, position, support2, ncell, periodic, length, cells, start, order, active,
                           dummy_j, dummy_r, dummy_d, 0, False)
    offsets = np.zeros(n + 1, np.int64)
    for i in range(n):
        offsets[i + 1] = offsets[i] + counts[i]
    m = offsets[n]
    out_j = np.empty(m, np.int64)
    out_r = np.empty((m, d), position.dtype)  # float32 lists in the numba_float32 variant
    out_d = np.empty(m, position.dtype)
    for s in prange(n):
        i = order[s]
        _visit(i, position, support2, ncell, periodic, length, cells, start, order, active,
               out_j, out_r, out_d, offsets[i], True)
    return offsets, out_j, out_r, out_d


def find_neighbours(position: np.ndarray, support_radius: float, periodic_lengths: np.ndarray | None = None,
                    periodic_lower: np.ndarray | None = None, active: np.ndarray | None = None) -> CSR:
    """CSR neighbour lists with the arguments of reference.neighbours.find_pairs."""
    position = np.ascontiguousarray(position, dtype=REAL)
    n, d = position.shape
    lengths = np.zeros(d) if periodic_lengths is None else np.asarray(periodic_lengths, dtype=np.float64)
    periodic = lengths > 0
    lower = np.where(periodic, 0.0 if periodic_lower is None else np.asarray(periodic_lower, float),
                     position.min(axis=0) if n else 0.0)
    ncell = np.empty(d, np.int64)
    cell = np.empty(d)
    for k in range(d):
        if periodic[k]:
            ncell[k] = max(1, int(np.floor(lengths[k] / support_radius)))
            cell[k] = lengths[k] / ncell[k]
        else:
            extent = (position[:, k].max() - lower[k]) if n else 0.0
            ncell[k] = max(1, int(np.floor(extent / support_radius)) + 1)
            cell[k] = support_radius
    act = np.ones(n, dtype=np.bool_) if active is None else np.ascontiguousarray(active, dtype=np.bool_)
    cells, start, order = _bin(position, lower, cell, ncell, periodic, lengths)
    offsets, j, r, dist = _search(position, float(support_radius), ncell, periodic, lengths, cells, start, order, act)
    return CSR(offsets, j, r, dist)


@njit_parallel
def _filter(position, support, periodic, length, cand_offsets, cand_j):
    """The exact lists (|r_ij| < H) from candidate lists: count, prefix sums, write; rows keep their order."""
    n, d = position.shape
    support2 = support * support
    counts = np.zeros(n, np.int64)
    for i in prange(n):
        c = 0
        for q in range(cand_offsets[i], cand_offsets[i + 1]):
            j = cand_j[q]
            dist2 = 0.0
            for k in range(d):
                r = position[i, k] - position[j, k]
                if periodic[k]:
                    r -= length[k] * np.round(r / length[k])
                dist2 += r * r
            if dist2 < support2:
                c += 1
        counts[i] = c
    offsets = np.zeros(n + 1, np.int64)
    for i in range(n):
        offsets[i + 1] = offsets[i] + counts[i]
    m = offsets[n]
    out_j = np.empty(m, np.int64)
    out_r = np.empty((m, d), position.dtype)
    out_d = np.empty(m, position.dtype)
    for i in prange(n):
        w = offsets[i]
        r = np.empty(3, position.dtype)  # this row's offset, written only for an accepted pair (rows are written in parallel)
        for q in range(cand_offsets[i], cand_offsets[i + 1]):
            j = cand_j[q]
            dist2 = 0.0
            for k in range(d):
                rk = position[i, k] - position[j, k]
                if periodic[k]:
                    rk -= length[k] * np.round(rk / length[k])
                r[k] = rk
                dist2 += rk * rk
            if dist2 < support2:
                out_j[w] = j
                for k in range(d):
                    out_r[w, k] = r[k]
                out_d[w] = np.sqrt(dist2)
                w += 1
    return offsets, out_j, out_r, out_d


@njit_parallel
def _max_displacement(position, reference, periodic, length):
    n, d = position.shape
    worst = np.zeros(n)
    for i in prange(n):
        s = 0.0
        for k in range(d):
            r = position[i, k] - reference[i, k]
            if periodic[k]:
                r -= length[k] * np.round(r / length[k])
            s += r * r
        worst[i] = s
    return np.sqrt(worst.max()) if n else 0.0


class VerletLists:
    """Candidate lists within H (1 + skin), rebuilt by the cell list only when some particle has moved
    more than skin H / 2 since the last build (then no pair can have entered the support unseen); each
    step filters them to the exact |r_ij| < H lists. The pair set equals a fresh search's every step."""

    def __init__(self, skin: float = 0.15):
        self.skin = skin
        self.built_at = None
        self.active = None
        self.candidates = None
        self.builds = 0
        self.steps = 0

    def find(self, position, support_radius, periodic_lengths, periodic_lower, active) -> CSR:
        position = np.ascontiguousarray(position, dtype=REAL)
        n, d = position.shape
        lengths = np.zeros(d) if periodic_lengths is None else np.asarray(periodic_lengths, dtype=np.float64)
        periodic = lengths > 0
        self.steps += 1
        same_active = (self.active is None and active is None) or (
            self.active is not None and active is not None and np.array_equal(self.active, active))
        stale = (self.built_at is None or self.built_at.shape != position.shape or not same_active
                 or _max_displacement(position, self.built_at, periodic, lengths) > 0.5 * self.skin * support_radius)
        if stale:
            self.candidates = find_neighbours(position, support_radius * (1.0 + self.skin), periodic_lengths,
                                              periodic_lower, active)
            self.built_at = position.copy()
            self.active = None if active is None else active.copy()
            self.builds += 1
        c = self.candidates
        return CSR(*_filter(position, float(support_radius), periodic, lengths, c.offsets, c.j))
