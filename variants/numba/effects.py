"""Compiled implementations of the pairwise effects, keyed by the reference effect names.

Each class subclasses the reference effect (same parameters, same time-step limits, the formulas and
sources in reference/effects/<name>.py) and replaces only ``acceleration`` by a prange loop over the
fluid particles' neighbour rows (the Verlet candidates, skipping those beyond the support). Wall rows
are zero, as in the reference. The pressure, artificial viscosity and Morris / Müller viscosity effects
declare their pair terms (``pair_term``) and are summed in one pass over the half lists, each pair once
(pair_pass.py: ``PairPass``, which ``adapt`` gives the effects of one case): a case's one pressure effect,
its artificial viscosity where it has that pressure, its Morris or Müller viscosity; the same terms as
their full-row loops (``symmetric`` False), summed in another order.
"""

from __future__ import annotations

import time

import numba
import numpy as np

from reference.effects.artificial_viscosity_monaghan1992 import SINGULARITY_GUARD as AV_GUARD
from reference.effects.artificial_viscosity_monaghan1992 import ArtificialViscosityMonaghan1992
from reference.effects.particle_shifting_sun2017 import ParticleShiftingSun2017
from reference.effects.pressure_monaghan1992 import PressureMonaghan1992
from reference.effects.pressure_mueller2003 import PressureMueller2003
from reference.effects.viscosity_morris1997 import SINGULARITY_GUARD as MORRIS_GUARD
from reference.control.targets import Hand
from reference.effects.skeletal_control import FIELD_CUTOFF, SkeletalControl
from reference.effects.surface_tension_mueller2003 import SurfaceTensionMueller2003
from reference.effects.viscosity_mueller2003 import ViscosityMueller2003
from reference.effects.viscosity_morris1997 import ViscosityMorris1997

from .jit import njit, njit_inline, njit_parallel, prange
from .kernels import gradient_factor, kernel_args, laplacian_args, value
from .neighbours import pair_offset
from .pair_pass import (MONAGHAN, MORRIS, MUELLER, MUELLER_LAPLACIAN, PairPass, morris_rows, mueller_viscosity_rows,
                        particles, pressure_rows, store_row, viscosity_rows)


def _viscous_velocity(ctx) -> np.ndarray:
    return np.ascontiguousarray(ctx.viscous_velocity)  # the walls' no-slip values where the case has them


class _PairEffect:
    """A compiled effect whose acceleration is one pair term (pair_pass.py): summed in the case's
    ``PairPass`` where ``adapt`` gave it one and ``symmetric`` holds, else by its own full-row loop."""

    slot = ""  # its term in the pass: "pressure", "viscosity" or "laplace"
    pair_pass: PairPass | None = None  # set by adapt
    symmetric = True  # False: its full-row loop (the tests hold the pass to it)

    def acceleration(self, ctx):
        if self.symmetric and self.pair_pass is not None:
            return self.pair_pass.acceleration(ctx, self.slot)
        return self.full_rows(ctx)


class _PressureTerm(_PairEffect):
    """The pressure acceleration of reference.effects.pressure_monaghan1992 / pressure_mueller2003."""

    slot = "pressure"
    form = MONAGHAN

    def pair_term(self, ctx) -> tuple:
        return self.form, kernel_args(self.kernel), ctx.pressure

    def full_rows(self, ctx):
        return pressure_rows(ctx.lists.args, particles(ctx), self.pair_term(ctx))

    def acceleration(self, ctx):
        a = _PairEffect.acceleration(self, ctx)
        factor = getattr(self, "lattice_factor", 1.0)  # the reference's lattice_correction (Monaghan form only)
        return a if factor == 1.0 else a / factor


class PressureMonaghan1992Numba(_PressureTerm, PressureMonaghan1992):
    form = MONAGHAN


class PressureMueller2003Numba(_PressureTerm, PressureMueller2003):
    form = MUELLER


class ArtificialViscosityMonaghan1992Numba(_PairEffect, ArtificialViscosityMonaghan1992):
    slot = "viscosity"

    def pair_term(self, ctx) -> tuple:
        return (True, kernel_args(self.kernel), ctx.smoothing_length, self.alpha, self.beta,
                float(ctx.eos.sound_speed), AV_GUARD, self.wall_pairs)

    def full_rows(self, ctx):
        return viscosity_rows(ctx.lists.args, particles(ctx), self.pair_term(ctx))


class ViscosityMorris1997Numba(_PairEffect, ViscosityMorris1997):
    slot = "laplace"

    def pair_term(self, ctx) -> tuple:
        return MORRIS, (*kernel_args(self.kernel), 0), _viscous_velocity(ctx), self.mu, MORRIS_GUARD, ctx.smoothing_length

    def full_rows(self, ctx):
        return morris_rows(ctx.lists.args, particles(ctx), self.pair_term(ctx))


class ViscosityMueller2003Numba(_PairEffect, ViscosityMueller2003):
    slot = "laplace"

    def pair_term(self, ctx) -> tuple:
        return (MUELLER_LAPLACIAN, laplacian_args(self.kernel), _viscous_velocity(ctx), self.mu, MORRIS_GUARD,
                ctx.smoothing_length)

    def full_rows(self, ctx):
        return mueller_viscosity_rows(ctx.lists.args, particles(ctx), self.pair_term(ctx))



@njit_inline
def _power(x, n, whole):
    """x^n; by products when n is a whole number ``whole`` >= 0 (pow() costs twice the rest of the pair)."""
    if whole < 0:
        return x**n
    out = 1.0
    for _ in range(whole):
        out *= x
    return out


@njit_parallel
def _particle_shift(lists, rows, volume, kernel, tensile, scale, cap, velocity, correct):
    """reference ParticleShiftingSun2017.shift on the fluid rows: grad C_i = sum_j V_j [1 + R (W_ij /
    W(dx))^n] grad_i W_ij (Lind 2012 eq. 8), dr_i = -scale grad C_i capped at ``cap`` (m); with
    ``correct`` the Taylor step u_i += sum_j V_j (u_j - u_i) (grad_i W_ij . dr_i) (Lind 2012 §3.2), every
    du from the velocities before any is added (as the reference). ``lists``: PairLists.args; ``kernel``:
    kernel_args; ``tensile`` (W(dx), R, n, n as a whole number or -1). Returns dr (n, d), m; walls 0."""
    offsets, nbr, x, wrap, length, support2 = lists
    kid, kernel_norm, support = kernel
    w_dx, tensile_r, tensile_n, whole_n = tensile
    n, d = len(offsets) - 1, len(length)
    dr = np.zeros((n, d))
    du = np.zeros((n, d))
    for row in prange(len(rows)):
        i = rows[row]
        g0, g1, g2 = 0.0, 0.0, 0.0
        for q in range(offsets[i], offsets[i + 1]):
            j = nbr[q]
            r0, r1, r2, d2 = pair_offset(x, i, j, wrap, length)
            if d2 >= support2:
                continue
            r = np.sqrt(d2)
            tensile = tensile_r * _power(value(kid, kernel_norm, support, r) / w_dx, tensile_n, whole_n)
            f = volume[j] * (1.0 + tensile) * gradient_factor(kid, kernel_norm, support, r)
            g0 += f * r0
            g1 += f * r1
            g2 += f * r2
        s0, s1, s2 = -scale * g0, -scale * g1, -scale * g2
        norm = np.sqrt(s0 * s0 + s1 * s1 + s2 * s2)
        if norm > cap:
            c = cap / norm
            s0, s1, s2 = s0 * c, s1 * c, s2 * c
        store_row(dr, i, s0, s1, s2)
    if correct:
        for row in prange(len(rows)):
            i = rows[row]
            s0, s1 = dr[i, 0], dr[i, 1]
            s2 = dr[i, 2] if d == 3 else 0.0
            a0, a1, a2 = 0.0, 0.0, 0.0
            for q in range(offsets[i], offsets[i + 1]):
                j = nbr[q]
                r0, r1, r2, d2 = pair_offset(x, i, j, wrap, length)
                if d2 >= support2:
                    continue
                f = volume[j] * gradient_factor(kid, kernel_norm, support, np.sqrt(d2)) * (r0 * s0 + r1 * s1 + r2 * s2)
                a0 += f * (velocity[j, 0] - velocity[i, 0])
                a1 += f * (velocity[j, 1] - velocity[i, 1])
                if d == 3:
                    a2 += f * (velocity[j, 2] - velocity[i, 2])
            store_row(du, i, a0, a1, a2)
        for row in prange(len(rows)):
            i = rows[row]
            for c in range(d):
                velocity[i, c] += du[i, c]
    return dr


class ParticleShiftingSun2017Numba(ParticleShiftingSun2017):
    def shift(self, ctx, velocity):
        st = ctx.state
        p = self.params
        kernel = ctx.density_kernel
        w_dx = float(kernel.value(np.array([self.spacing]))[0])
        mach = p["reference_speed"] / float(ctx.eos.sound_speed)
        scale = p["coefficient"] * mach * (2.0 * self.smoothing_length) ** 2
        v = np.ascontiguousarray(velocity)
        n = float(p["tensile_n"])
        whole = int(n) if n.is_integer() and 0 <= n <= 16 else -1
        dr = _particle_shift(ctx.lists.args, ctx.fluid_rows, st.mass / ctx.density, kernel_args(kernel),
                             (w_dx, float(p["tensile_r"]), n, whole), scale, p["max_shift"] * self.spacing, v,
                             bool(p["correct_velocity"]))
        if v is not velocity:
            velocity[...] = v
        return dr


@njit_parallel
def _control_pairs_within(xc, hc, x):
    """reference SkeletalControl.pairs_within: (c, j) with |x_c - x_j| < h_c, c-major, j ascending."""
    nc, nf, d = xc.shape[0], x.shape[0], x.shape[1]
    counts = np.zeros(nc, np.int64)
    for c in prange(nc):
        h2 = hc[c] * hc[c]
        k = 0
        for j in range(nf):
            s = 0.0
            for m in range(d):
                t = xc[c, m] - x[j, m]
                s += t * t
            if s < h2:
                k += 1
        counts[c] = k
    offsets = np.zeros(nc + 1, np.int64)
    for c in range(nc):
        offsets[c + 1] = offsets[c] + counts[c]
    cs = np.empty(offsets[nc], np.int64)
    js = np.empty(offsets[nc], np.int64)
    for c in prange(nc):
        h2 = hc[c] * hc[c]
        w = offsets[c]
        for j in range(nf):
            s = 0.0
            for m in range(d):
                t = xc[c, m] - x[j, m]
                s += t * t
            if s < h2:
                cs[w] = c
                js[w] = j
                w += 1
    return cs, js


@njit
def _cell_sort(x, rows, lower, cell, dims):
    """Counting sort of the fluid ``rows`` into the cells of side ``cell`` of a grid from ``lower`` with
    ``dims`` cells per axis: (start, order), the rows of cell k are order[start[k]:start[k + 1]],
    ascending within each cell (the sort is stable)."""
    n, d = rows.shape[0], x.shape[1]
    ncell = 1
    for m in range(d):
        ncell *= dims[m]
    key = np.empty(n, np.int64)
    start = np.zeros(ncell + 1, np.int64)
    for k in range(n):
        idx = 0
        for m in range(d):
            q = min(max(int((x[rows[k], m] - lower[m]) / cell), 0), dims[m] - 1)
            idx = idx * dims[m] + q
        key[k] = idx
        start[idx + 1] += 1
    for c in range(ncell):
        start[c + 1] += start[c]
    fill = start[:-1].copy()
    order = np.empty(n, np.int64)
    for k in range(n):
        order[fill[key[k]]] = rows[k]
        fill[key[k]] += 1
    return start, order


@njit_inline
def _cell_box(xc_c, h, lower, cell, dims, lo_cell, span):
    """Fill (lo_cell, span) with the cells the box [x_c - h, x_c + h] touches; returns their count."""
    boxes = 1
    for m in range(xc_c.shape[0]):
        first = min(max(int((xc_c[m] - h - lower[m]) / cell), 0), dims[m] - 1)
        last = min(max(int((xc_c[m] + h - lower[m]) / cell), 0), dims[m] - 1)
        lo_cell[m], span[m] = first, last - first + 1
        boxes *= span[m]
    return boxes


@njit_inline
def _box_cell(b, lo_cell, span, dims):
    """The grid index (row-major, last axis fastest) of the b-th cell of a box."""
    idx, rest, stride = 0, b, 1
    for m in range(dims.shape[0] - 1, -1, -1):
        idx += (lo_cell[m] + rest % span[m]) * stride
        rest //= span[m]
        stride *= dims[m]
    return idx


@njit
def _control_grid(x, rows, hc):
    """(lower, cell, dims) of the fluid grid the compiled control searches: the fluid's bounding box in
    cells of side max(min_c h_c / 2, the side that holds one fluid particle on average): a skeletal
    support spans at least two cells (its box wastes little beyond its disc), and the grid has at most
    about one cell per fluid particle."""
    d, n = x.shape[1], rows.shape[0]
    lower = np.full(d, np.inf)
    upper = np.full(d, -np.inf)
    for k in range(n):
        for m in range(d):
            lower[m] = min(lower[m], x[rows[k], m])
            upper[m] = max(upper[m], x[rows[k], m])
    volume = 1.0
    for m in range(d):
        if n == 0:
            lower[m], upper[m] = 0.0, 0.0
        volume *= max(upper[m] - lower[m], 1e-12)
    cell = max(0.5 * hc.min() if hc.shape[0] else 1.0, (volume / max(n, 1)) ** (1.0 / d))
    dims = np.empty(d, np.int64)
    for m in range(d):
        dims[m] = max(int(np.ceil(max(upper[m] - lower[m], 1e-12) / cell)), 1)
    return lower, cell, dims


@njit_parallel
def _control_force(skeletal, fluid, weights, threads):
    """reference SkeletalControl.acceleration (plain mode) and its control-velocity limit in two passes
    over the (skeletal c, fluid i) pairs with |x_c - x_i| < h_c:
    coverage_c = W(0, h_c) sum_i V_i w^_ci, alpha_c = 1 - min(1, coverage_c); then
    a_i += s_c [W_a alpha_c w^ (x_c - x_i) / max(|x_c - x_i|, 1e-12 h_c) + W_v w^ (v_c - v_i)], with
    w^ = (1 - |x_c - x_i|^2 / h_c^2)^3. Each c visits only the cells of the fluid grid (``_control_grid``)
    that its support's bounding box touches, not every fluid particle. The coverage runs in parallel over
    c; the forces over contiguous shares of c with equal pair counts, one per thread, each adding into its own copy of
    the accelerations, summed at the end (the same terms as the reference, summed in another order).
    ``threads``: numba's thread count; ``scale``: s_c (``SkeletalControl.scales``). Returns
    (a, max_i sum_c s_c w^_ci) (the latter for dt <= 1 / (W_v max_i sum_c s_c w^)). ``skeletal``: (x_c, v_c,
    h_c, W(0, h_c), s_c); ``fluid``: (rows, x, v, mass, rho); ``weights``: (W_a, W_v)."""
    xc, vc, hc, peak, scale = skeletal
    rows, x, v, mass, rho = fluid
    attraction_weight, velocity_weight = weights
    nc, d, n = xc.shape[0], x.shape[1], x.shape[0]
    lower, cell, dims = _control_grid(x, rows, hc)
    start, order = _cell_sort(x, rows, lower, cell, dims)
    coverage = np.zeros(nc)
    hits = np.zeros(nc + 1, np.int64)  # pairs of each c, for the threads' shares of the force pass
    for c in prange(nc):
        lo_cell, span = np.empty(d, np.int64), np.empty(d, np.int64)
        h2 = hc[c] * hc[c]
        total = 0.0
        count = 0
        for b in range(_cell_box(xc[c], hc[c], lower, cell, dims, lo_cell, span)):
            idx = _box_cell(b, lo_cell, span, dims)
            for k in range(start[idx], start[idx + 1]):
                i = order[k]
                s = 0.0
                for m in range(d):
                    t = xc[c, m] - x[i, m]
                    s += t * t
                if s < h2:
                    q = 1.0 - s / h2
                    total += mass[i] / rho[i] * (q * q * q)
                    count += 1
        coverage[c] = total
        hits[c + 1] = count
    for c in range(nc):
        hits[c + 1] += hits[c]
    bounds = np.searchsorted(hits, np.arange(threads + 1) * (hits[nc] / threads))  # equal pairs per thread
    bounds[0], bounds[threads] = 0, nc
    A = np.zeros((threads, n, d))
    S = np.zeros((threads, n))
    for th in prange(threads):
        lo_cell, span = np.empty(d, np.int64), np.empty(d, np.int64)
        for c in range(bounds[th], bounds[th + 1]):
            h2 = hc[c] * hc[c]
            alpha = 1.0 - min(1.0, coverage[c] * peak[c])
            sc = scale[c]
            for b in range(_cell_box(xc[c], hc[c], lower, cell, dims, lo_cell, span)):
                idx = _box_cell(b, lo_cell, span, dims)
                for k in range(start[idx], start[idx + 1]):
                    i = order[k]
                    s = 0.0
                    for m in range(d):
                        t = xc[c, m] - x[i, m]
                        s += t * t
                    if s < h2:
                        q = 1.0 - s / h2
                        w = q * q * q * sc
                        pull = attraction_weight * alpha * w / max(np.sqrt(s), 1e-12 * hc[c])
                        drag = velocity_weight * w
                        for m in range(d):
                            A[th, i, m] += pull * (xc[c, m] - x[i, m]) + drag * (vc[c, m] - v[i, m])
                        S[th, i] += w
    a = A[0].copy()
    w_sum = S[0].copy()
    for th in range(1, threads):
        a += A[th]
        w_sum += S[th]
    return a, w_sum.max() if n else 0.0



@njit_parallel
def _rbf_field(xc, rc, wc, x, cutoff):
    """reference SkeletalControl.field: rho^(x_j) = sum_c W_c exp(-|x_c - x_j|^2 / r_c^2) (kg/m^3) and its
    gradient sum_c 2 W_c exp(...) (x_c - x_j) / r_c^2 (kg/m^4) over the c with |x_c - x_j| < cutoff r_c, at
    each point x_j. Skeletal particles are few, so each point visits every c (parallel over the points,
    no shared sums)."""
    n, d = x.shape
    rho = np.zeros(n)
    grad = np.zeros((n, d))
    for j in prange(n):
        for c in range(xc.shape[0]):
            s = 0.0
            for m in range(d):
                t = xc[c, m] - x[j, m]
                s += t * t
            r2 = rc[c] * rc[c]
            if s < cutoff * cutoff * r2:
                e = wc[c] * np.exp(-s / r2)
                rho[j] += e
                for m in range(d):
                    grad[j, m] += 2.0 * e * (xc[c, m] - x[j, m]) / r2
    return rho, grad

@njit_parallel
def _capsules_distance(x, start, end, radius):
    """reference.control.targets.Hand.signed_distance: the minimum over the capsules s of
    |x - (a_s + t (b_s - a_s))| - r_s, t = clip((x - a_s) . (b_s - a_s) / |b_s - a_s|^2, 0, 1), at each
    point of x (n, d), m."""
    n, d = x.shape
    out = np.empty(n)
    for p in prange(n):
        best = np.inf
        for s in range(start.shape[0]):
            ab2, proj = 0.0, 0.0
            for k in range(d):
                e = end[s, k] - start[s, k]
                ab2 += e * e
                proj += (x[p, k] - start[s, k]) * e
            t = min(max(proj / ab2, 0.0), 1.0)
            r2 = 0.0
            for k in range(d):
                q = x[p, k] - (start[s, k] + t * (end[s, k] - start[s, k]))
                r2 += q * q
            best = min(best, np.sqrt(r2) - radius[s])
        out[p] = best
    return out


class _CompiledHand:
    """A reference Hand target whose signed distance is _capsules_distance (the same capsules)."""

    def __init__(self, hand):
        self.start = np.array([a for a, b, r in hand.segments], dtype=np.float64)
        self.end = np.array([b for a, b, r in hand.segments], dtype=np.float64)
        self.radius = np.array([r for a, b, r in hand.segments], dtype=np.float64)

    def signed_distance(self, x):
        return _capsules_distance(np.ascontiguousarray(x, dtype=np.float64), self.start, self.end, self.radius)


class SkeletalControlNumba(SkeletalControl):
    """The control force compiled: in plain mode, the coverage, the forces and the control-velocity limit
    (``_control_force``, searching a cell grid of the fluid: each skeletal particle visits the cells its
    support touches), with either weighting; the RBF density field and its gradient that the shape force
    reads (``_rbf_field``; the force from them, a few array operations per point, runs the reference's
    code); the confinement's signed distance of a hand target
    (``_capsules_distance``; other targets' signed distances, numpy or a voxel grid, run the reference's
    code, as does the rest of the confinement); the pair search of the detail-preserving mode (every
    skeletal-fluid distance, as the reference computes them). The detail-preserving mode's filtered
    velocity (scipy's cKDTree) and its forces run the reference's code on the compiled pairs."""

    def __init__(self, params, info):
        super().__init__(params, info)
        self.compiled_hands: list[tuple[Hand, _CompiledHand]] = []  # (target, its compiled twin): one per target

    def held_shape(self, x, t):
        target, p, blend = super().held_shape(x, t)
        if isinstance(target, Hand):
            twin = next((c for h, c in self.compiled_hands if h is target), None)
            if twin is None:
                twin = _CompiledHand(target)
                self.compiled_hands.append((target, twin))
            target = twin
        return target, p, blend

    def warm(self, dim: int) -> None:
        """Compile (or load from the cache) the control loops before the run, so that the compilation is
        not counted in the control overhead the validator measures."""
        one = np.zeros((1, dim))
        _control_force((one, one, np.ones(1), np.ones(1), np.ones(1)), (np.zeros(1, np.int64), one, one, np.ones(1),
                       np.ones(1)), (0.0, 0.0), numba.get_num_threads())
        self.pairs_within(one, np.ones(1), one)
        _capsules_distance(one, one, np.ones((1, dim)), np.ones(1))
        _rbf_field(one, np.ones(1), np.ones(1), one, FIELD_CUTOFF)

    def field(self, x, t):
        xc, rc, wc = self.field_state(t)
        return _rbf_field(np.ascontiguousarray(xc, dtype=np.float64), np.ascontiguousarray(rc, dtype=np.float64),
                          np.ascontiguousarray(wc, dtype=np.float64), np.ascontiguousarray(x, dtype=np.float64),
                          FIELD_CUTOFF)

    @staticmethod
    def pairs_within(xc, hc, x):
        return _control_pairs_within(np.ascontiguousarray(xc, dtype=np.float64), np.ascontiguousarray(hc, dtype=np.float64),
                                     np.ascontiguousarray(x, dtype=np.float64))

    def _compiled(self, ctx):
        """(a, max_i sum_c w^) once per context (the acceleration and the time-step limit share it)."""
        cached = getattr(self, "_force_cache", None)
        if cached is not None and cached[0] is ctx:
            return cached[1]
        t0 = time.thread_time()  # the control overhead is this effect's CPU time (the clock is timed once a step)
        st = ctx.state
        xc, vc, hc = self.motion.state(st.time)
        hc = np.ascontiguousarray(hc, dtype=np.float64)
        rows = np.flatnonzero(st.fluid)
        skeletal = (np.ascontiguousarray(xc, dtype=np.float64), np.ascontiguousarray(vc, dtype=np.float64), hc,
                    self._poly6_peak(hc), np.ascontiguousarray(self.scales(st.time), dtype=np.float64))
        fluid = (rows, st.position, st.velocity, st.mass, ctx.density)
        result = _control_force(skeletal, fluid, (float(self.W_a), float(self.W_v)), numba.get_num_threads())
        if self.W_f > 0:
            result[0][rows] += self.shape_force(st.position[rows], st.time)
        if self.W_s > 0:
            result[0][rows] += self.confinement(st.position[rows], st.time)
        self._force_cache = (ctx, result)
        self.seconds += time.thread_time() - t0
        return result

    @property
    def implementation(self) -> str:
        if self.detail_preserving:
            return "numba (pair search) + reference (detail-preserving filtered velocity and forces)"
        compiled = "coverage, attraction, velocity force" + (", RBF field" if self.W_f > 0 else "")
        parts = [name for name, on in (("shape force from the field", self.W_f > 0), ("confinement", self.W_s > 0)) if on]
        if parts:  # a hand's signed distance is compiled; the rest of the confinement is the reference's
            return f"numba ({compiled}) + reference ({', '.join(parts)})"
        return "numba"

    def acceleration(self, ctx):
        if self.detail_preserving or not self.active(ctx.state.time):
            return super().acceleration(ctx)
        return self._compiled(ctx)[0]

    def time_step_limits(self, ctx, coefficients):
        if self.detail_preserving or self.W_v <= 0 or not self.active(ctx.state.time):
            return super().time_step_limits(ctx, coefficients)
        w_max = self._compiled(ctx)[1]
        return {"control_velocity": 1.0 / (self.W_v * w_max)} if w_max > 0 else {}


class SurfaceTensionMueller2003Numba(SurfaceTensionMueller2003):
    """Its neighbour sums are the colour field, compiled in NumbaStepContext.colour_field; the force itself
    is the reference's per-particle arithmetic. The optional geometric curvature (normalised_normal)
    sums over ctx.fluid_pairs, which this variant builds from its CSR lists (the reference's code)."""

    @property
    def implementation(self) -> str:
        label = "numba (colour field) + reference (force from the colour field"
        return label + (", geometric curvature over the pairs)" if self.geometric else ")")


FUSABLE_PRESSURE = (PressureMonaghan1992Numba, PressureMueller2003Numba)

COMPILED = {cls.name: cls for cls in (PressureMonaghan1992Numba, PressureMueller2003Numba,
                                      ArtificialViscosityMonaghan1992Numba, ViscosityMorris1997Numba,
                                      ViscosityMueller2003Numba, SurfaceTensionMueller2003Numba, SkeletalControlNumba,
                                      ParticleShiftingSun2017Numba)}
# effects without neighbour sums: a few vector operations on the state, the same code in every variant
PAIRLESS = ("gravity", "velocity_damping")
