"""The DFSPH solves' Jacobi loop, compiled: reference.steppers.dfsph.DivergenceFreeSPH._solve with each iteration
in two compiled calls instead of a dozen numpy operations and four compiled passes.

One iteration of the reference, for the stiffness kappa (m^2/s^2) of this step's solve:

    k_f = kappa_f / rho_f (fluid),  k_w = max(p_w, 0) / rho0^2 (walls, Adami 2012 eq. 27 of p_f = rho_f kappa_f)
    v   = v0 + dt a^p(k),  a^p_i = - sum_j m_j (k_i + k_j) grad W_ij                      (BK17 eq. 9)
    residual (density):    rho*_i = rho_i + dt sum_j m_j (v_i - v_j) . grad W_ij, source (rho* - rho0) / dt^2
    residual (divergence): D rho_i / Dt = sum_j m_j (v_i - v_j) . grad W_ij,     source (D rho / Dt) / dt
    kappa_i <- max(kappa_i + omega source_i alpha_i, 0) on the active rows, 0 elsewhere

``jacobi_velocity`` makes the first two lines, ``residual`` the third or fourth (and each particle's
complementarity error, whose mean numpy takes as the reference does, so the stopping test sees the same
number), ``update`` the last. The sums run over the step's pairs within the support, kept once a step
with their kernel gradients (``setup``, which also makes the density and the stiffness-factor sums: the
Verlet candidates beyond the support, whose gradient is 0, left out; row i at off[i]:end[i]) and, for the
walls, over each wall particle's fluid neighbours with W_wf and its body-force term rho_f (g . r_wf) W_wf
(``wall_weights``). The arithmetic is the reference operators' in the same order, so a step agrees with
the reference's to rounding and takes the same iterations (tests/variants/test_variants.py).
``uniform``: every particle has the mass of the first (the cases' lattices),
so m_j is that number rather than a load per pair (a fifth of these loops' time in 3D at 30k particles;
the product is the same).
"""

from __future__ import annotations

import numpy as np

from .jit import njit_parallel, prange
from .kernels import gradient_factor, value
from .neighbours import pair_offset


@njit_parallel
def setup(lists, fluid, mass, kernel):
    """The step's set-up sums in one pass over the candidates (each loop before it computed r_ij, |r_ij| and
    a kernel again: four passes, a sixth of a step in 3D at 30k particles):

        rho_i           = m_i W(0) + sum_j m_j W_ij, every row              (context.summation_density)
        denominator_i   = |sum_j m_j grad W_ij|^2 + sum_{j fluid} |m_j grad W_ij|^2,
        neighbours_i    = the count of j within the support, fluid rows   (DFSPHOperators.factor_sums)
        (j, grad W_ij)  of the fluid rows' candidates whose gradient is not 0 (beyond the support or r = 0),
                        row i at offsets[i]:end[i] of the candidate-sized arrays, order kept; other rows empty

    Each sum is taken in the order and with the operations of the loop it replaces, so the values are the
    same to the bit. Returns rho, denominator, neighbours, end, j, grad W."""
    offsets, nbr, x, wrap, length, support2 = lists
    kid, norm, support = kernel
    n, d = len(offsets) - 1, len(length)
    rho = np.empty(n)
    denominator = np.zeros(n)
    neighbours = np.zeros(n)
    end = np.empty(n, np.int64)
    out_j = np.empty(len(nbr), np.int64)
    out_g = np.empty((len(nbr), d))
    w0 = value(kid, norm, support, 0.0)
    walls = np.flatnonzero(~fluid)
    for r in prange(len(walls)):  # the wall rows' density (their rows hold fluid candidates only)
        i = walls[r]
        s = mass[i] * w0
        for q in range(offsets[i], offsets[i + 1]):
            d2 = pair_offset(x, i, nbr[q], wrap, length)[3]
            if d2 < support2:
                s += mass[nbr[q]] * value(kid, norm, support, np.sqrt(d2))
        rho[i] = s
        end[i] = offsets[i]
    rows = np.flatnonzero(fluid)  # a loop of their own: the threads share them evenly (walls cost less)
    for r in prange(len(rows)):
        i = rows[r]
        s = mass[i] * w0
        w = offsets[i]
        g0, g1, g2, square, count = 0.0, 0.0, 0.0, 0.0, 0.0
        for q in range(offsets[i], offsets[i + 1]):
            j = nbr[q]
            r0, r1, r2, d2 = pair_offset(x, i, j, wrap, length)
            if d2 >= support2:
                continue
            rr = np.sqrt(d2)
            s += mass[j] * value(kid, norm, support, rr)
            gf = gradient_factor(kid, norm, support, rr)
            f = mass[j] * gf
            a0, a1, a2 = f * r0, f * r1, f * r2
            g0 += a0
            g1 += a1
            g2 += a2
            if fluid[j]:
                square += a0 * a0 + a1 * a1 + (a2 * a2 if d == 3 else 0.0)
            count += 1.0
            e0, e1, e2 = gf * r0, gf * r1, gf * r2
            if e0 != 0.0 or e1 != 0.0 or (d == 3 and e2 != 0.0):
                out_j[w] = j
                out_g[w, 0] = e0
                out_g[w, 1] = e1
                if d == 3:
                    out_g[w, 2] = e2
                w += 1
        rho[i] = s
        end[i] = w
        denominator[i] = g0 * g0 + g1 * g1 + (g2 * g2 if d == 3 else 0.0) + square
        neighbours[i] = count
    return rho, denominator, neighbours, end, out_j, out_g


@njit_parallel
def wall_weights(lists, walls, fluid, rho, gravity, kernel):
    """Per wall row w, its fluid neighbours f within the support (as context.adami_wall_sums visits
    them): (offsets, f, W_wf, rho_f (g . r_wf) W_wf), and sum_f W_wf. ``gravity`` 0: no body-force term."""
    offsets, nbr, x, wrap, length, support2 = lists
    kid, norm, support = kernel
    n, d = len(offsets) - 1, len(length)
    counts = np.zeros(n, np.int64)
    for r in prange(len(walls)):
        w = walls[r]
        c = 0
        for q in range(offsets[w], offsets[w + 1]):
            f = nbr[q]
            if fluid[f]:
                r0, r1, r2, d2 = pair_offset(x, w, f, wrap, length)
                if d2 < support2:
                    c += 1
        counts[w] = c
    off = np.zeros(n + 1, np.int64)
    for i in range(n):
        off[i + 1] = off[i] + counts[i]
    out_f = np.empty(off[n], np.int64)
    out_w = np.empty(off[n])
    out_c = np.empty(off[n])
    total = np.zeros(n)
    for r in prange(len(walls)):
        w = walls[r]
        s = off[w]
        for q in range(offsets[w], offsets[w + 1]):
            f = nbr[q]
            if not fluid[f]:
                continue
            r0, r1, r2, d2 = pair_offset(x, w, f, wrap, length)
            if d2 >= support2:
                continue
            W = value(kid, norm, support, np.sqrt(d2))
            g_dot_r = r0 * gravity[0] + r1 * gravity[1]
            if d == 3:
                g_dot_r += r2 * gravity[2]
            out_f[s] = f
            out_w[s] = W
            out_c[s] = rho[f] * g_dot_r * W
            total[w] += W
            s += 1
    return off, out_f, out_w, out_c, total


@njit_parallel
def jacobi_velocity(kappa, rho, fluid_rows, walls, pairs, v0, dt):
    """v = v0 + dt a^p(kappa) (m/s): the fluid's k = kappa / rho, the walls' from their extrapolated
    pressure, then the symmetric pressure acceleration on the fluid rows (walls keep v0). ``walls``: (wall
    rows, then wall_weights' five arrays, rho0^2); ``pairs``: the stored pairs (offsets, end, j, grad W,
    mass, uniform: all masses equal)."""
    wall_rows, w_off, w_f, w_w, w_c, w_total, rho0_squared = walls
    off, end, nbr, g, mass, uniform = pairs
    n, d = len(kappa), v0.shape[1]
    k = np.zeros(n)
    for r in prange(len(fluid_rows)):
        i = fluid_rows[r]
        k[i] = kappa[i] / rho[i]
    for r in prange(len(wall_rows)):
        w = wall_rows[r]
        s = 0.0
        for q in range(w_off[w], w_off[w + 1]):
            f = w_f[q]
            s += rho[f] * kappa[f] * w_w[q] + w_c[q]
        p = s / w_total[w] if w_total[w] > 0.0 else 0.0
        k[w] = max(p, 0.0) / rho0_squared
    v = v0.copy()
    m0 = mass[0]
    for r in prange(len(fluid_rows)):
        i = fluid_rows[r]
        a0, a1, a2 = 0.0, 0.0, 0.0
        for q in range(off[i], end[i]):
            j = nbr[q]
            f = -(m0 if uniform else mass[j]) * (k[i] + k[j])
            a0 += f * g[q, 0]
            a1 += f * g[q, 1]
            if d == 3:
                a2 += f * g[q, 2]
        v[i, 0] = v0[i, 0] + dt * a0
        v[i, 1] = v0[i, 1] + dt * a1
        if d == 3:
            v[i, 2] = v0[i, 2] + dt * a2
    return v


@njit_parallel
def residual(pairs, v, fluid_rows, rho, kappa, dt, rest_density, source_scale, density):
    """(source, error) per particle: the density residual (``density``: e = rho* - rho0 with rho* = rho +
    dt D rho / Dt) or the divergence one (e = D rho / Dt), source e / source_scale (dt^2 or dt); error =
    |e| where kappa > 0, else max(e, 0) (reference .dfsph.complementarity_error before its mean). Walls:
    0. ``pairs`` as jacobi_velocity's."""
    off, end, nbr, g, mass, uniform = pairs
    n, d = len(kappa), v.shape[1]
    source = np.zeros(n)
    error = np.zeros(n)
    m0 = mass[0]
    for r in prange(len(fluid_rows)):
        i = fluid_rows[r]
        s = 0.0
        for q in range(off[i], end[i]):
            j = nbr[q]
            dot = (v[i, 0] - v[j, 0]) * g[q, 0] + (v[i, 1] - v[j, 1]) * g[q, 1]
            if d == 3:
                dot += (v[i, 2] - v[j, 2]) * g[q, 2]
            s += (m0 if uniform else mass[j]) * dot
        e = rho[i] + dt * s - rest_density if density else s
        source[i] = e / source_scale
        error[i] = abs(e) if kappa[i] > 0.0 else max(e, 0.0)
    return source, error


@njit_parallel
def update(kappa, source, alpha, omega, active):
    """kappa_i <- max(kappa_i + omega source_i alpha_i, 0) on the active rows, 0 elsewhere."""
    out = np.zeros(len(kappa))
    for i in prange(len(kappa)):
        if active[i]:
            out[i] = max(kappa[i] + omega * source[i] * alpha[i], 0.0)
    return out


@njit_parallel
def linear_fit_weights(off, end, nbr, x, wrap, length, fluid_rows, fluid, kernel, max_condition):
    """reference.linear_fit.linear_fit_matrix on the stored pairs: per fluid row i, the self weight w_ii
    and, at each of its slots q (off[i]:end[i], the neighbours within the support), w_ij (0 for a wall j).
    A row whose moment matrix M_i is too ill-conditioned keeps its own value (w_ii = 1, the others 0).
    Returns (self weights (n,), slot weights (len(nbr),))."""
    n, d = len(fluid), len(length)
    self_w = np.zeros(n)
    slot_w = np.zeros(len(nbr))
    kid, norm, support = kernel
    w0 = value(kid, norm, support, 0.0)
    inv_support = 1.0 / support
    for r in prange(len(fluid_rows)):
        i = fluid_rows[r]
        M = np.zeros((d + 1, d + 1))
        M[0, 0] = w0  # the self term, P_ii = [1, 0]
        p = np.zeros(d + 1)
        for q in range(off[i], end[i]):
            j = nbr[q]
            if not fluid[j]:
                continue
            r0, r1, r2, d2 = pair_offset(x, i, j, wrap, length)
            w = value(kid, norm, support, np.sqrt(d2))
            p[0] = 1.0
            p[1] = -r0 * inv_support
            p[2] = -r1 * inv_support
            if d == 3:
                p[3] = -r2 * inv_support
            for a in range(d + 1):
                for b in range(d + 1):
                    M[a, b] += w * p[a] * p[b]
        if np.linalg.cond(M) > max_condition:
            self_w[i] = 1.0
            continue
        e0 = np.zeros(d + 1)
        e0[0] = 1.0
        y = np.linalg.solve(M, e0)
        self_w[i] = w0 * y[0]
        for q in range(off[i], end[i]):
            j = nbr[q]
            if not fluid[j]:
                continue
            r0, r1, r2, d2 = pair_offset(x, i, j, wrap, length)
            s = y[0] - (r0 * y[1] + r1 * y[2] + (r2 * y[3] if d == 3 else 0.0)) * inv_support
            slot_w[q] = value(kid, norm, support, np.sqrt(d2)) * s
    return self_w, slot_w


@njit_parallel
def linear_fit_apply(off, end, nbr, fluid_rows, self_w, slot_w, f):
    """(F f)_i = w_ii f_i + sum_q w_q f_j(q) on fluid rows, 0 on walls (``linear_fit_weights``)."""
    out = np.zeros(len(f))
    for r in prange(len(fluid_rows)):
        i = fluid_rows[r]
        s = self_w[i] * f[i]
        for q in range(off[i], end[i]):
            s += slot_w[q] * f[nbr[q]]
        out[i] = s
    return out
