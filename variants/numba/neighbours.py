"""Neighbour search: a cell-linked list with a counting sort, giving CSR neighbour lists.

Particles are binned into cells at least one support radius wide (a counting sort: cell counts, their
prefix sums, then one scatter), so every neighbour of a particle lies in its own or an adjacent cell
(3^d cells). Two passes over the particles (prange): count the neighbours of each, then, from the prefix
sums of the counts, write them. Row i of the CSR lists (``offsets[i]:offsets[i+1]``) holds j, r_ij and
|r_ij| for every j != i with |r_ij| < H, in cell order. Periodic axes wrap (minimum image, as the
reference); a periodic axis shorter than three cells visits each of its cells once. Pairs of two
inactive particles (wall-wall) are left out, as in reference.neighbours.find_pairs.

``PairLists`` are what the compiled loops read: the Verlet candidate rows (every pair within
H (1 + skin)) and the positions; each loop computes r_ij = x_i - x_j (``pair_offset``) and skips the
candidates with |r_ij| >= H, so no exact list is written in a step (writing j, r_ij and |r_ij| of every
pair cost a third of a step at 100k particles). The exact CSR lists are built from them only when a
reference effect needs the reference's Pairs (fallback).

The rows are in the reference particle order (the state is never permuted), so the variant takes and
returns the reference state unchanged; ``to_pairs`` gives the reference's Pairs of the same set.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from reference.neighbours import Pairs

from .jit import REAL, njit, njit_inline, njit_parallel, prange


@dataclass
class CSR:
    offsets: np.ndarray   # (n + 1,) int64
    j: np.ndarray         # (m,) int64
    r_ij: np.ndarray      # (m, d) m
    distance: np.ndarray  # (m,) m
    longest: int = 0      # the longest row (find_neighbours)
    half: tuple | None = None  # (offsets, j) of the half lists (PairLists.half_args)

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


@njit_inline
def minimum_image(r, L):
    """r - L round(r / L) (reference.neighbours) for |r| < 3 L / 2, as a branch: a positions' difference on an
    axis wrapped into [lower, lower + L) is below L. The same floating-point result (r - L * (+-1.0) is r -+ L
    exactly, r - L * 0.0 is r), except at |r| = L / 2, where both images are equally near and rounding picks
    one; without the division and the rounding call it took a third less time in the 3D dam break's search
    (periodic depth)."""
    if r > 0.5 * L:
        return r - L
    if r < -0.5 * L:
        return r + L
    return r


@njit_inline
def _cell_index(cell, ncell, length):
    """The grid's cell counts and the cell's index on each axis (n2 = 1, c2 = 0 in 2D) from its linear index
    c0 + n0 (c1 + n1 c2); ``length`` only gives the dimension at compile time."""
    d = len(length)
    n0, n1 = ncell[0], ncell[1]
    n2 = ncell[2] if d == 3 else 1
    c0 = cell % n0
    rest = cell // n0
    c1 = rest % n1
    c2 = rest // n1 if d == 3 else 0
    return n0, n1, n2, c0, c1, c2


@njit
def _axis_range(c, nc, periodic):
    """Cells to visit along one axis, as offsets from c: -1..1 clipped to the grid on a bounded axis;
    -1..1 wrapped on a periodic one, or every cell once on a periodic axis of < 3 cells."""
    if periodic:
        if nc < 3:
            return -c, nc - 1 - c
        return -1, 1
    return max(-1, -c), min(1, nc - 1 - c)


COUNT, EXACT = 0, 1  # what _visit does with the neighbours it finds (the buffered rebuild: _visit_buffer)


@njit
def _visit(s, i, xs, support2, ncell, periodic, length, cells, start, order, acts, cell_active, out_j, out_r, out_d,
           base, mode):
    """The neighbours of particle i (= order[s]): COUNT them, or write j (and r_ij, |r_ij| if out_d is not
    empty) at ``base`` (EXACT). Returns the whole count. ``xs`` and ``acts`` are the positions and activity
    in cell order, so each cell's particles are contiguous in memory; an inactive (wall) particle skips the
    cells without active particles, since it pairs only with those. ``length`` is a tuple (the dimension a
    compile-time constant, as in pair_offset)."""
    d = len(length)
    n0, n1, n2, c0, c1, c2 = _cell_index(cells[i], ncell, length)
    p0, p1 = periodic[0], periodic[1]
    p2 = periodic[2] if d == 3 else False
    wrap = p0 or p1 or p2
    lo0, hi0 = _axis_range(c0, n0, p0)
    lo1, hi1 = _axis_range(c1, n1, p1)
    lo2, hi2 = _axis_range(c2, n2, p2) if d == 3 else (0, 0)
    xi0 = xs[s, 0]
    xi1 = xs[s, 1]
    xi2 = xs[s, 2] if d == 3 else 0.0
    L0, L1 = length[0], length[1]
    L2 = length[d - 1] if d == 3 else 0.0
    act_i = acts[s]
    count = 0
    for o2 in range(lo2, hi2 + 1):
        k2 = (c2 + o2) % n2 if p2 else c2 + o2
        for o1 in range(lo1, hi1 + 1):
            k1 = (c1 + o1) % n1 if p1 else c1 + o1
            for o0 in range(lo0, hi0 + 1):
                k0 = (c0 + o0) % n0 if p0 else c0 + o0
                c = k0 + n0 * (k1 + n1 * k2)
                if not act_i and cell_active[c] == 0:
                    continue
                for t in range(start[c], start[c + 1]):
                    r0 = xi0 - xs[t, 0]
                    r1 = xi1 - xs[t, 1]
                    r2 = xi2 - xs[t, 2] if d == 3 else 0.0
                    if wrap:
                        if p0:
                            r0 = minimum_image(r0, L0)
                        if p1:
                            r1 = minimum_image(r1, L1)
                        if p2:
                            r2 = minimum_image(r2, L2)
                    dist2 = r0 * r0 + r1 * r1 + r2 * r2
                    # self excluded, and pairs of two inactive particles
                    keep = (dist2 < support2) & (t != s) & (act_i | acts[t])
                    if mode == EXACT and keep:
                        q = base + count
                        out_j[q] = order[t]
                        if out_d.shape[0] > 0:  # (candidate lists keep j only)
                            out_r[q, 0] = r0
                            out_r[q, 1] = r1
                            if d == 3:
                                out_r[q, 2] = r2
                            out_d[q] = np.sqrt(dist2)
                    count += 1 if keep else 0
    return count


@njit_inline
def _scan(t0, t1, s, xi0, xi1, xi2, xs, support2, sh0, sh1, sh2, shifted, m0, m1, m2, L0, L1, L2, act_i, acts, buf,
          base, count, room, slots, length):
    """_visit_buffer's inner loop over the sorted particles t0..t1-1: every candidate's t written at base +
    count, count advanced only where it is kept (|r| < H, not s itself, and for an inactive s only active
    t). r = (x_s - x_t) + sh on the axes whose image this range fixes (``shifted``: sh is -L, 0 or L for
    the whole range), the minimum image pair by pair on the periodic axes m0..m2 it does not. ``room``:
    count + (t1 - t0) fits the row, so no slot is clamped; without it a candidate goes to slot
    min(count, slots - 1), the row's last one (the search then starts again: the row was too long). The
    common cases (an active row with room, no per-pair image) have loops of their own without branches:
    numba does not unswitch loops."""
    d = len(length)
    mi = m0 or m1 or m2
    if act_i and room and not mi:
        if shifted:
            for t in range(t0, t1):
                r0 = (xi0 - xs[t, 0]) + sh0
                r1 = (xi1 - xs[t, 1]) + sh1
                r2 = (xi2 - xs[t, 2]) + sh2 if d == 3 else 0.0
                buf[base + count] = t
                count += 1 if (r0 * r0 + r1 * r1 + r2 * r2 < support2) & (t != s) else 0
            return count
        for t in range(t0, t1):
            r0 = xi0 - xs[t, 0]
            r1 = xi1 - xs[t, 1]
            r2 = xi2 - xs[t, 2] if d == 3 else 0.0
            buf[base + count] = t
            count += 1 if (r0 * r0 + r1 * r1 + r2 * r2 < support2) & (t != s) else 0
        return count
    for t in range(t0, t1):
        r0 = (xi0 - xs[t, 0]) + sh0
        r1 = (xi1 - xs[t, 1]) + sh1
        r2 = (xi2 - xs[t, 2]) + sh2 if d == 3 else 0.0
        if mi:
            if m0:
                r0 = minimum_image(r0, L0)
            if m1:
                r1 = minimum_image(r1, L1)
            if m2:
                r2 = minimum_image(r2, L2)
        near = r0 * r0 + r1 * r1 + r2 * r2 < support2
        buf[base + (count if room else min(count, slots - 1))] = t
        if act_i:
            count += 1 if near and t != s else 0
        else:
            count += 1 if near and acts[t] else 0
    return count


@njit_inline
def _shift(raw, nc, L, on):
    """The image offset of the cells at raw index ``raw`` (before wrapping) on an axis whose image a cell
    fixes (``on``): L below the grid (those cells hold the particles near the far end), -L above it, else 0."""
    if not on:
        return 0.0
    if raw < 0:
        return L
    if raw >= nc:
        return -L
    return 0.0


@njit_inline
def _gaps(x, c, lower, width, untrimmed):
    """The distances (m) from coordinate x to the lower and upper faces of its cell c (of ``width``, the grid
    from ``lower``): how far the cells at offsets -1 and +1 on this axis lie from x. 0 and 0 (nothing
    skipped) where ``untrimmed``: a periodic axis whose cells fix no image (fewer than 3 cells, or positions
    not wrapped into the box), where a cell's box does not say how far its particles' images are."""
    if untrimmed:
        return 0.0, 0.0
    face = lower + c * width
    return max(0.0, x - face), max(0.0, face + width - x)


@njit
def _visit_buffer(s, xs, support2, ncell, periodic, shiftable, length, cells_sorted, start, acts, cell_active, buf,
                  base, slots, lower, cell, reach2):
    """The Verlet rebuild's one pass, written for speed (it is most of a rebuild): the kept candidates'
    indices t in the cell order (not the particles' own: the compaction maps them) at buf[base:base + count],
    the row of ``slots`` slots; returns the whole count (the row is right while count < slots). The cells
    c0 - 1 .. c0 + 1 of one row of cells are consecutive in the cell order unless axis 0 wraps there, so
    their particles are one range of the sorted particles: 3^(d-1) loops instead of 3^d. On a periodic axis
    of 3 or more cells whose positions all lie in [lower, lower + L) (``shiftable``), a neighbour cell
    reached across the boundary holds only particles whose minimum image is r + L (or r - L): the same
    floating-point r as minimum_image for every pair within the support (r + L is r - (-L)), without a
    test per pair. The particle-order lookup, the activity test and the clamped slot stay out of the loop
    (the test of acts[t] only for inactive rows, the clamp only where a range might not fit): with them
    per candidate the scan took twice as long (docs/notes/constants.md).
    A neighbour cell whose box lies at least the support from x_s holds no candidate, so it is not scanned:
    a row of cells whose gap to x_s across the other axes is that far (a corner row of cells, 1 - pi/4 of
    the time), or the first or last cell of a row's range (``_gaps``: the gaps to the particle's own cell's
    faces); on a uniform 3D lattice that leaves about 20.6 of the 27 cells. The test compares with
    ``reach2`` = (H (1 + 1e-4))^2, not H^2, so no float32 rounding of a position can drop a candidate; the
    lists are the same, in the same order (a skipped cell would have added none)."""
    d = len(length)
    n0, n1, n2, c0, c1, c2 = _cell_index(cells_sorted[s], ncell, length)
    p0, p1 = periodic[0], periodic[1]
    p2 = periodic[2] if d == 3 else False
    f0, f1 = shiftable[0], shiftable[1]
    f2 = shiftable[2] if d == 3 else False
    shifted = f0 or f1 or f2
    m0, m1, m2 = p0 and not f0, p1 and not f1, p2 and not f2
    lo0, hi0 = _axis_range(c0, n0, p0)
    lo1, hi1 = _axis_range(c1, n1, p1)
    lo2, hi2 = _axis_range(c2, n2, p2) if d == 3 else (0, 0)
    merged = c0 + lo0 >= 0 and c0 + hi0 <= n0 - 1
    passes = 1 if merged else hi0 - lo0 + 1
    xi0 = xs[s, 0]
    xi1 = xs[s, 1]
    xi2 = xs[s, 2] if d == 3 else 0.0
    L0, L1 = length[0], length[1]
    L2 = length[d - 1] if d == 3 else 0.0
    act_i = acts[s]
    b0m, b0p = _gaps(xi0, c0, lower[0], cell[0], p0 and not (f0 and n0 >= 3))
    b1m, b1p = _gaps(xi1, c1, lower[1], cell[1], p1 and not (f1 and n1 >= 3))
    b2m, b2p = _gaps(xi2, c2, lower[d - 1], cell[d - 1], p2 and not (f2 and n2 >= 3)) if d == 3 else (0.0, 0.0)
    count = 0
    for o2 in range(lo2, hi2 + 1):
        k2 = (c2 + o2) % n2 if p2 else c2 + o2
        sh2 = _shift(c2 + o2, n2, L2, f2)
        g2 = b2p if o2 == 1 else (b2m if o2 == -1 else 0.0)
        for o1 in range(lo1, hi1 + 1):
            g1 = b1p if o1 == 1 else (b1m if o1 == -1 else 0.0)
            g12 = g1 * g1 + g2 * g2
            if g12 >= reach2:
                continue  # the whole row of cells lies beyond the support
            k1 = (c1 + o1) % n1 if p1 else c1 + o1
            sh1 = _shift(c1 + o1, n1, L1, f1)
            row = n0 * (k1 + n1 * k2)
            for o0 in range(passes):
                if merged:
                    first, last = row + c0 + lo0, row + c0 + hi0
                    if lo0 == -1 and b0m * b0m + g12 >= reach2:
                        first += 1
                    if hi0 == 1 and b0p * b0p + g12 >= reach2:
                        last -= 1
                    sh0 = 0.0
                else:
                    raw0 = lo0 + o0
                    g0 = b0p if raw0 == 1 else (b0m if raw0 == -1 else 0.0)
                    if g0 * g0 + g12 >= reach2:
                        continue
                    first = row + (c0 + raw0) % n0
                    last = first
                    sh0 = _shift(c0 + raw0, n0, L0, f0)
                if not act_i:
                    some = 0
                    for c in range(first, last + 1):
                        some += cell_active[c]
                    if some == 0:
                        continue
                t0, t1 = start[first], start[last + 1]
                room = count + (t1 - t0) < slots
                count = _scan(t0, t1, s, xi0, xi1, xi2, xs, support2, sh0, sh1, sh2, shifted, m0, m1, m2, L0, L1, L2,
                              act_i, acts, buf, base, count, room, slots, length)
    return count


@njit_parallel
def _search(position, support, ncell, periodic, shiftable, length, cells, start, order, active, offsets_too,
            capacity, lower, cell):
    """The lists, in cell order (neighbouring particles are processed together). With ``capacity`` > 0
    (j only): one pass writing each row into a buffer of that many slots, then a compaction; a row that
    does not fit (the counts are still exact) sends it to the second pass of the general path: count, then
    write (j, and r_ij and |r_ij| when ``offsets_too``). Returns offsets, j, r_ij, |r_ij| and the longest row."""
    n, d = position.shape
    support2 = support * support
    counts = np.zeros(n, np.int64)
    dummy_j = np.zeros(0, np.int64)
    dummy_r = np.zeros((0, d), position.dtype)
    dummy_d = np.zeros(0, position.dtype)
    xs = np.empty_like(position)  # positions and activity in cell order
    acts = np.empty(n, np.bool_)
    for s in prange(n):
        o = order[s]
        for k in range(d):
            xs[s, k] = position[o, k]
        acts[s] = active[o]
    cell_active = np.zeros(len(start) - 1, np.int64)
    for s in range(n):
        if acts[s]:
            cell_active[cells[order[s]]] += 1
    counted = False
    # _visit(np.int64(s), ...): a prange index is typed uint64 inside the parallel region and int64 outside,
    # so passing s itself compiles each _visit specialisation twice
    if capacity > 0 and not offsets_too:
        # a row of capacity + the most particles of 3 consecutive cells: a range of candidates always fits
        # after a row of fewer than capacity kept ones (so _scan clamps no slot)
        most = 0
        for c in range(len(start) - 1):
            most = max(most, start[c + 1] - start[c])
        slots = capacity + 3 * most
        buf = np.empty(n * slots, np.int32)  # cell-order indices
        reach2 = (support * (1.0 + 1e-4)) ** 2  # the cells skipped lie beyond this (_visit_buffer)
        cells_sorted = np.empty(n, np.int64)
        for s in range(n):
            cells_sorted[s] = cells[order[s]]
        for s in prange(n):
            counts[order[s]] = _visit_buffer(np.int64(s), xs, support2, ncell, periodic, shiftable, length, cells_sorted,
                                             start, acts, cell_active, buf, s * slots, slots, lower, cell, reach2)
        counted = True
        longest = counts.max() if n else 0
        if longest < capacity:
            offsets = np.zeros(n + 1, np.int64)
            for i in range(n):
                offsets[i + 1] = offsets[i] + counts[i]
            out_j = np.empty(offsets[n], np.int64)
            for s in prange(n):
                i = order[s]
                b = s * slots
                for q in range(counts[i]):
                    out_j[offsets[i] + q] = order[buf[b + q]]
            return offsets, out_j, dummy_r, dummy_d, longest
    if not counted:
        for s in prange(n):
            i = order[s]
            counts[i] = _visit(np.int64(s), i, xs, support2, ncell, periodic, length, cells, start, order, acts, cell_active,
                               dummy_j, dummy_r, dummy_d, 0, COUNT)
    offsets = np.zeros(n + 1, np.int64)
    for i in range(n):
        offsets[i + 1] = offsets[i] + counts[i]
    m = offsets[n]
    out_j = np.empty(m, np.int64)
    mo = m if offsets_too else 0
    out_r = np.empty((mo, d), position.dtype)  # float32 lists in the numba_float32 variant
    out_d = np.empty(mo, position.dtype)
    for s in prange(n):
        i = order[s]
        _visit(np.int64(s), i, xs, support2, ncell, periodic, length, cells, start, order, acts, cell_active,
               out_j, out_r, out_d, offsets[i], EXACT)
    return offsets, out_j, out_r, out_d, counts.max() if n else 0


def find_neighbours(position: np.ndarray, support_radius: float, periodic_lengths: np.ndarray | None = None,
                    periodic_lower: np.ndarray | None = None, active: np.ndarray | None = None,
                    offsets_too: bool = True, capacity: int = 0) -> CSR:
    """CSR neighbour lists with the arguments of reference.neighbours.find_pairs (without ``offsets_too``
    only j: r_ij and distance are empty; ``capacity``: see _search). ``CSR.longest`` is the longest row."""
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
    # the periodic axes on which a neighbour cell fixes the image (_visit_buffer): 3 or more cells, and every
    # position wrapped into the box, as the domain constraint leaves them
    shiftable = np.array([bool(periodic[k] and ncell[k] >= 3 and n and position[:, k].min() >= lower[k]
                               and position[:, k].max() < lower[k] + lengths[k]) for k in range(d)], dtype=np.bool_)
    offsets, j, r, dist, longest = _search(position, float(support_radius), ncell, periodic, shiftable,
                                          tuple(float(v) for v in lengths), cells, start, order, act, offsets_too,
                                          int(capacity), np.asarray(lower, np.float64), cell)
    return CSR(offsets, j, r, dist, int(longest))


@njit_inline
def pair_offset(x, i, j, wrap, length):
    """(r_ij components, |r_ij|^2): r_ij = x_i - x_j in m, minimum image on the periodic axes (as
    reference.neighbours) when ``wrap``. ``length`` is a tuple of the d periods (0 on bounded axes), so
    the dimension is a compile-time constant (one compiled loop per dimension, with the third component
    gone in 2D: about twice as fast as a loop over a run-time d); the third component is 0 in 2D."""
    d = len(length)
    r0 = x[i, 0] - x[j, 0]
    r1 = x[i, 1] - x[j, 1]
    r2 = 0.0
    if d == 3:
        r2 = x[i, 2] - x[j, 2]
    if wrap:
        if length[0] > 0.0:
            r0 = minimum_image(r0, length[0])
        if length[1] > 0.0:
            r1 = minimum_image(r1, length[1])
        if d == 3:
            L2 = length[d - 1]  # (a constant index 2 would not type in the 2D compilation)
            if L2 > 0.0:
                r2 = minimum_image(r2, L2)
    return r0, r1, r2, r0 * r0 + r1 * r1 + r2 * r2


@njit_parallel
def _filter(x, support2, wrap, length, cand_offsets, cand_j):
    """The exact lists (|r_ij| < H) from candidate lists: count, prefix sums, write; rows keep their order."""
    n, d = x.shape[0], len(length)
    counts = np.zeros(n, np.int64)
    for i in prange(n):
        c = 0
        for q in range(cand_offsets[i], cand_offsets[i + 1]):
            if pair_offset(x, i, cand_j[q], wrap, length)[3] < support2:
                c += 1
        counts[i] = c
    offsets = np.zeros(n + 1, np.int64)
    for i in range(n):
        offsets[i + 1] = offsets[i] + counts[i]
    m = offsets[n]
    out_j = np.empty(m, np.int64)
    out_r = np.empty((m, d), x.dtype)
    out_d = np.empty(m, x.dtype)
    for i in prange(n):
        w = offsets[i]
        for q in range(cand_offsets[i], cand_offsets[i + 1]):
            j = cand_j[q]
            r0, r1, r2, d2 = pair_offset(x, i, j, wrap, length)
            if d2 < support2:
                out_j[w] = j
                out_r[w, 0] = r0
                out_r[w, 1] = r1
                if d == 3:
                    out_r[w, 2] = r2
                out_d[w] = np.sqrt(d2)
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


@njit_parallel
def sum_thread_copies(A):
    """(n, d): the per-thread copies A[t] (threads, n, d) of a loop over the half lists summed, in parallel
    over n (each thread of such a loop adds to its own copy, since a pair writes to both of its rows)."""
    threads, n, d = A.shape
    a = np.zeros((n, d))
    for i in prange(n):
        for t in range(threads):
            for m in range(d):
                a[i, m] += A[t, i, m]
    return a


@njit_parallel
def sum_thread_copies_1d(R, start):
    """(n,): ``start`` (a particle's own term, or zeros) plus the per-thread copies R[t] (threads, n), in
    that order, in parallel over n; sum_thread_copies for one value a particle."""
    threads, n = R.shape
    out = np.empty(n)
    for i in prange(n):
        s = start[i]
        for t in range(threads):
            s += R[t, i]
        out[i] = s
    return out


@njit_parallel
def _half_lists(offsets, nbr, active):
    """Each pair once for the symmetric loops: row i (active) keeps the inactive j and the active j > i;
    inactive rows are empty (walls take no forces). Rows keep their order."""
    n = len(offsets) - 1
    counts = np.zeros(n, np.int64)
    for i in prange(n):
        if active[i]:
            c = 0
            for q in range(offsets[i], offsets[i + 1]):
                j = nbr[q]
                if not active[j] or j > i:
                    c += 1
            counts[i] = c
    half = np.zeros(n + 1, np.int64)
    for i in range(n):
        half[i + 1] = half[i] + counts[i]
    out = np.empty(half[n], np.int64)
    for i in prange(n):
        if active[i]:
            w = half[i]
            for q in range(offsets[i], offsets[i + 1]):
                j = nbr[q]
                if not active[j] or j > i:
                    out[w] = j
                    w += 1
    return half, out


@dataclass
class PairLists:
    """What the compiled loops read: candidate rows ``offsets[i]:offsets[i+1]`` of ``j`` (a superset of
    the pairs with |r_ij| < H), the positions ``x`` (REAL), whether any axis is periodic, the periods
    (a tuple of d floats, 0 on bounded axes) and H^2. ``args`` is the tuple the loops take first:
    (offsets, j, x, wrap, length, H^2)."""

    offsets: np.ndarray
    j: np.ndarray
    x: np.ndarray
    wrap: bool
    length: tuple
    support2: float
    source: CSR | None = None  # the candidate lists (their half lists are kept on them, one per build)
    active: np.ndarray | None = None

    @property
    def args(self) -> tuple:
        return self.offsets, self.j, self.x, self.wrap, self.length, self.support2

    @property
    def half_args(self) -> tuple:
        """``args`` of the half lists (each fluid-fluid pair once, in the row of its smaller index; the
        fluid-wall pairs in the fluid row), built once per Verlet build."""
        c = self.source
        if getattr(c, "half", None) is None:
            active = np.ones(len(self.offsets) - 1, np.bool_) if self.active is None else self.active
            c.half = _half_lists(self.offsets, self.j, active)
        return c.half[0], c.half[1], self.x, self.wrap, self.length, self.support2

    def exact(self) -> CSR:
        """The exact CSR lists (j, r_ij, |r_ij| for |r_ij| < H), for the reference's Pairs."""
        return CSR(*_filter(self.x, self.support2, self.wrap, self.length, self.offsets, self.j))


DEFAULT_SKIN = 0.15  # fraction of the support H: a weakly compressible step moves a particle ~0.01 dx


class VerletLists:
    """Candidate lists within H (1 + skin), rebuilt by the cell list only when some particle has moved
    more than skin H / 2 since the last build (then no pair can have entered the support unseen); the
    loops skip the candidates beyond H, so the pair set they see equals a fresh search's every step.

    The skin pays where a list lasts several steps. Where a step moves particles further than skin H / 2
    (DFSPH's CFL steps move them up to 0.3 dx, twice the 0.15 dx of a 0.15 skin at H = 2 dx) every step
    rebuilds anyway and the skin only adds candidates, (1 + skin)^d of them. So a list that lasted one
    step is followed by lists without a skin (rebuilt every step that moves anything), and those by a
    skinned list again once a step moves no particle further than a quarter of skin H (the skinned list
    would last two steps; the timing is in docs/notes/constants.md). The choice changes which candidates
    the loops skip, not the pairs they use."""

    def __init__(self, skin: float = DEFAULT_SKIN):
        self.skin = skin  # the skin of a list that lasts
        self.current_skin = skin  # that of the list held now (0 after a one-step list)
        self.built_at = None
        self.active = None
        self.candidates = None
        self.builds = 0
        self.steps = 0
        self.built_step = 0  # self.steps when the held list was built

    def update(self, position, support_radius, periodic_lengths, periodic_lower, active) -> PairLists:
        # a copy: the lists' offsets are those of this evaluation's positions, even when a reference effect
        # asks for them (fallback) after the integrator has moved the particles (particle shifting)
        position = np.array(position, dtype=REAL, order="C")
        n, d = position.shape
        lengths = np.zeros(d) if periodic_lengths is None else np.asarray(periodic_lengths, dtype=np.float64)
        periodic = lengths > 0
        self.steps += 1
        same_active = (self.active is None and active is None) or (
            self.active is not None and active is not None and np.array_equal(self.active, active))
        stale = self.built_at is None or self.built_at.shape != position.shape or not same_active
        if not stale:
            moved = _max_displacement(position, self.built_at, periodic, lengths)
            stale = moved > 0.5 * self.current_skin * support_radius
            if stale and self.skin > 0.0:  # the skin of the next list (see the class doc)
                if self.current_skin > 0.0 and self.steps - self.built_step == 1:
                    self.current_skin = 0.0
                elif self.current_skin == 0.0 and moved <= 0.25 * self.skin * support_radius:
                    self.current_skin = self.skin
        if stale:
            # one pass into rows of the last build's longest row + 25 % (two passes the first time)
            capacity = int(1.25 * self.candidates.longest) + 4 if self.candidates is not None else 0
            self.candidates = find_neighbours(position, support_radius * (1.0 + self.current_skin),
                                              periodic_lengths, periodic_lower, active, offsets_too=False,
                                              capacity=capacity)
            self.built_at = position.copy()
            self.active = None if active is None else active.copy()
            self.builds += 1
            self.built_step = self.steps
        c = self.candidates
        return PairLists(c.offsets, c.j, position, bool(periodic.any()), tuple(float(v) for v in lengths),
                         float(support_radius) ** 2, c, self.active)

    def find(self, position, support_radius, periodic_lengths, periodic_lower, active) -> CSR:
        """The exact CSR lists of this step (update, then filter)."""
        return self.update(position, support_radius, periodic_lengths, periodic_lower, active).exact()
