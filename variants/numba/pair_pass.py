"""The compiled pair terms of the pressure and viscosity effects, and the pass that sums them together.

Each compiled effect declares its pair term as a small tuple (``pair_term``: its form or switch, its
kernel, its constants, the arrays it reads), and the loops take the neighbour lists, the particles and
those terms as a handful of tuples rather than dozens of positional numbers:

    lists      (offsets, j, x, wrap, length, support2)      PairLists.args / half_args
    particles  (rows, fluid, mass, rho, v)                  the fluid rows, kg, kg/m^3, m/s
    kernel     (id, norm, support)                          kernels.kernel_args (laplace: + dim)
    pressure   (form, kernel, p)                            form NO_PRESSURE, MONAGHAN or MUELLER; p Pa
    viscosity  (active, kernel, smoothing_length, alpha, beta, sound_speed, guard, wall_pairs)
    laplace    (kind, kernel, velocity, mu, guard, smoothing_length)   kind NO_LAPLACE, MORRIS or MUELLER

``pair_pass`` sums the three terms in one pass over the half lists (each fluid-fluid pair once, Newton's
third law giving both particles their terms); ``PairPass`` is the pass of one case: the effects that
joined it (``reference.effects`` formulas, sources in their modules) ask it for their accelerations, and
it runs once per step context. The full-row loops (``*_rows``) are each term alone over the full rows,
which the tests hold the pass to.
"""

from __future__ import annotations

import weakref

import numba
import numpy as np

from .jit import njit, njit_inline, njit_parallel, prange
from .kernels import gradient_factor, laplacian
from .neighbours import pair_offset, sum_thread_copies

NO_PRESSURE, MONAGHAN, MUELLER = -1, 0, 1  # pressure forms
NO_LAPLACE, MORRIS, MUELLER_LAPLACIAN = 0, 1, 2  # laplace kinds: Morris 1997, Müller 2003 eq. 14
NO_KERNEL = (0, 0.0, 0.0)


@njit
def store_row(a, i, a0, a1, a2):
    """a[i] = (a0, a1[, a2]) for an (n, 2) or (n, 3) array."""
    a[i, 0] = a0
    a[i, 1] = a1
    if a.shape[1] == 3:
        a[i, 2] = a2


@njit_inline
def _pressure_coefficient(form, p, p_rho2, inv_rho, i, j):
    """Times -m_j grad W_ij, the pressure acceleration of the pair; Pa m^6/kg^2."""
    if form == MONAGHAN:  # Monaghan 1992 eq. 3.3: p_i / rho_i^2 + p_j / rho_j^2
        return p_rho2[i] + p_rho2[j]
    return 0.5 * (p[i] + p[j]) * inv_rho[i] * inv_rho[j]  # Müller 2003 eq. 10 / rho_i: (p_i + p_j) / (2 rho_i rho_j)


@njit_inline
def _viscosity_coefficient(vr, d2, rho_i, rho_j, smoothing_length, alpha, beta, sound_speed, guard):
    """Pi_ij of an approaching pair (v_ij . r_ij = vr < 0; Monaghan 1992 eqs. 4.1-4.2), m^5/(kg s^2):
    with mu = h vr / D, D = |r|^2 + 0.01 h^2, Pi = (-alpha c mu + beta mu^2) / rho_bar, written over one
    division, h vr (beta h vr - alpha c D) / (D^2 rho_bar) (a division costs as much as the rest)."""
    hvr = smoothing_length * vr
    D = d2 + guard * smoothing_length * smoothing_length
    return hvr * (beta * hvr - alpha * sound_speed * D) / (D * D * (0.5 * (rho_i + rho_j)))


@njit_inline
def _morris_coefficient(mu, r0, r1, r2, d2, g, rho_i, rho_j, guard, smoothing_length):
    """2 mu (r_ij . grad_i W_ij) / (rho_i rho_j (|r_ij|^2 + guard h^2)) of reference.effects.viscosity_morris1997
    (grad_i W_ij = g r_ij): the pair factor of both Morris sums."""
    r_dot_grad = r0 * r0 * g + r1 * r1 * g + r2 * r2 * g
    return 2.0 * mu * r_dot_grad / (rho_i * rho_j * (d2 + guard * smoothing_length * smoothing_length))


@njit_parallel
def pair_pass(lists, particles, pressure, viscosity, laplace, gradients, threads):
    """(pressure, artificial viscosity, laplace) accelerations (n, d) of one pass over the half lists
    (``PairLists.half_args``): each fluid-fluid pair is evaluated once and gives both particles their
    (equal and opposite) terms, the pair factors being symmetric in i, j; a fluid-wall pair gives only
    the fluid particle its term. Each thread adds into its own copy of the accelerations (one contiguous
    share of the rows per thread), summed at the end; the sums differ from the full-row loops' by
    rounding only. A term that is off (form NO_PRESSURE, viscosity inactive, kind NO_LAPLACE) is not
    evaluated and its array stays 0. A non-empty ``gradients`` (one slot per half-list candidate)
    receives each candidate's gradient factor of the pressure kernel (0 beyond the support), for the
    continuity density rate of the same positions. ``threads``: numba's thread count (an argument: read
    inside, it would keep the loop out of numba's cache)."""
    offsets, nbr, x, wrap, length, support2 = lists
    rows, fluid, mass, rho, v = particles
    form, pkernel, p = pressure
    pkid, pnorm, psupport = pkernel
    viscous, vkernel, smoothing_length, alpha, beta, sound_speed, guard, wall_pairs = viscosity
    vkid, vnorm, vsupport = vkernel
    kind, lkernel, w, mu, lguard, lsmoothing_length = laplace
    lkid, lnorm, lsupport, ldim = lkernel  # scalars before the loop: numba's parallel loops take no tuples
    n, d = len(offsets) - 1, len(length)
    pressured, laplacian_on = form != NO_PRESSURE, kind != NO_LAPLACE
    A = np.zeros((threads if pressured else 1, n if pressured else 1, d))
    B = np.zeros((threads if viscous else 1, n if viscous else 1, d))
    C = np.zeros((threads if laplacian_on else 1, n if laplacian_on else 1, d))
    p_rho2 = p / rho**2 if pressured else p
    inv_rho = 1.0 / rho
    same_kernel = pressured and vkid == pkid and vnorm == pnorm and vsupport == psupport
    same_laplace_kernel = pressured and lkid == pkid and lnorm == pnorm and lsupport == psupport
    store = len(gradients) > 0
    for t in prange(threads):
        for row in range(t * len(rows) // threads, (t + 1) * len(rows) // threads):
            i = rows[row]
            a0, a1, a2 = 0.0, 0.0, 0.0
            b0, b1, b2 = 0.0, 0.0, 0.0
            c0, c1, c2 = 0.0, 0.0, 0.0
            for q in range(offsets[i], offsets[i + 1]):
                j = nbr[q]
                r0, r1, r2, d2 = pair_offset(x, i, j, wrap, length)
                if d2 >= support2:
                    if store:
                        gradients[q] = 0.0
                    continue
                r = np.sqrt(d2)
                g = 0.0
                if pressured:
                    g = gradient_factor(pkid, pnorm, psupport, r)
                    if store:
                        gradients[q] = g
                    cg = _pressure_coefficient(form, p, p_rho2, inv_rho, i, j) * g
                    a0 -= mass[j] * cg * r0
                    a1 -= mass[j] * cg * r1
                    a2 -= mass[j] * cg * r2
                    if fluid[j]:
                        A[t, j, 0] += mass[i] * cg * r0
                        A[t, j, 1] += mass[i] * cg * r1
                        if d == 3:
                            A[t, j, 2] += mass[i] * cg * r2
                if viscous:
                    vr = (v[i, 0] - v[j, 0]) * r0 + (v[i, 1] - v[j, 1]) * r1
                    if d == 3:
                        vr += (v[i, 2] - v[j, 2]) * r2
                    if vr < 0.0 and (wall_pairs or fluid[j]):
                        gv = g if same_kernel else gradient_factor(vkid, vnorm, vsupport, r)
                        cv = _viscosity_coefficient(vr, d2, rho[i], rho[j], smoothing_length, alpha, beta,
                                                    sound_speed, guard) * gv
                        b0 -= mass[j] * cv * r0
                        b1 -= mass[j] * cv * r1
                        b2 -= mass[j] * cv * r2
                        if fluid[j]:
                            B[t, j, 0] += mass[i] * cv * r0
                            B[t, j, 1] += mass[i] * cv * r1
                            if d == 3:
                                B[t, j, 2] += mass[i] * cv * r2
                if laplacian_on:  # the pair factor c: i gains m_j c (w_i - w_j)
                    if kind == MUELLER_LAPLACIAN:  # Müller 2003 eq. 14 / rho_i; his loop adds + c (w_j - w_i):
                        # IEEE negation is exact, so each product has the same bits
                        cm = -(mu / (rho[j] * rho[i]) * laplacian(lkid, lnorm, lsupport, ldim, r))
                    else:
                        gm = g if same_laplace_kernel else gradient_factor(lkid, lnorm, lsupport, r)
                        cm = _morris_coefficient(mu, r0, r1, r2, d2, gm, rho[i], rho[j], lguard, lsmoothing_length)
                    w0 = w[i, 0] - w[j, 0]
                    w1 = w[i, 1] - w[j, 1]
                    w2 = w[i, 2] - w[j, 2] if d == 3 else 0.0
                    c0 += mass[j] * cm * w0
                    c1 += mass[j] * cm * w1
                    c2 += mass[j] * cm * w2
                    if fluid[j]:
                        C[t, j, 0] -= mass[i] * cm * w0
                        C[t, j, 1] -= mass[i] * cm * w1
                        if d == 3:
                            C[t, j, 2] -= mass[i] * cm * w2
            if pressured:
                A[t, i, 0] += a0
                A[t, i, 1] += a1
                if d == 3:
                    A[t, i, 2] += a2
            if viscous:
                B[t, i, 0] += b0
                B[t, i, 1] += b1
                if d == 3:
                    B[t, i, 2] += b2
            if laplacian_on:
                C[t, i, 0] += c0
                C[t, i, 1] += c1
                if d == 3:
                    C[t, i, 2] += c2
    return sum_thread_copies(A), sum_thread_copies(B), sum_thread_copies(C)


@njit_parallel
def pressure_rows(lists, particles, pressure):
    """The pressure term alone over the full rows: a_i = -sum_j m_j coefficient_ij grad_i W_ij."""
    offsets, nbr, x, wrap, length, support2 = lists
    rows, mass, rho = particles[0], particles[2], particles[3]
    form, kernel, p = pressure
    kid, norm, support = kernel
    n, d = len(offsets) - 1, len(length)
    a = np.zeros((n, d))
    p_rho2 = p / rho**2  # once per particle rather than per pair
    inv_rho = 1.0 / rho
    for row in prange(len(rows)):  # fluid rows only: the threads share them evenly (walls would idle one)
        i = rows[row]
        a0, a1, a2 = 0.0, 0.0, 0.0
        for q in range(offsets[i], offsets[i + 1]):
            j = nbr[q]
            r0, r1, r2, d2 = pair_offset(x, i, j, wrap, length)
            if d2 >= support2:
                continue
            f = -mass[j] * _pressure_coefficient(form, p, p_rho2, inv_rho, i, j) * gradient_factor(
                kid, norm, support, np.sqrt(d2))
            a0 += f * r0
            a1 += f * r1
            a2 += f * r2
        store_row(a, i, a0, a1, a2)
    return a


@njit_parallel
def viscosity_rows(lists, particles, viscosity):
    """The artificial viscosity alone over the full rows: a_i = -sum_j m_j Pi_ij grad_i W_ij."""
    offsets, nbr, x, wrap, length, support2 = lists
    rows, fluid, mass, rho, v = particles
    _active, kernel, smoothing_length, alpha, beta, sound_speed, guard, wall_pairs = viscosity
    kid, norm, support = kernel
    n, d = len(offsets) - 1, len(length)
    a = np.zeros((n, d))
    for row in prange(len(rows)):  # fluid rows only: the threads share them evenly (walls would idle one)
        i = rows[row]
        a0, a1, a2 = 0.0, 0.0, 0.0
        for q in range(offsets[i], offsets[i + 1]):
            j = nbr[q]
            r0, r1, r2, d2 = pair_offset(x, i, j, wrap, length)
            if d2 >= support2 or not (wall_pairs or fluid[j]):
                continue
            vr = (v[i, 0] - v[j, 0]) * r0 + (v[i, 1] - v[j, 1]) * r1
            if d == 3:
                vr += (v[i, 2] - v[j, 2]) * r2
            if vr >= 0.0:  # approaching pairs only: Pi_ij = 0 otherwise
                continue
            f = -mass[j] * _viscosity_coefficient(vr, d2, rho[i], rho[j], smoothing_length, alpha, beta, sound_speed,
                                                  guard) * gradient_factor(kid, norm, support, np.sqrt(d2))
            a0 += f * r0
            a1 += f * r1
            a2 += f * r2
        store_row(a, i, a0, a1, a2)
    return a


@njit_parallel
def morris_rows(lists, particles, laplace):
    """Morris' viscosity alone over the full rows: a_i = sum_j m_j c_ij (w_i - w_j), c_ij of
    _morris_coefficient."""
    offsets, nbr, x, wrap, length, support2 = lists
    rows, mass, rho = particles[0], particles[2], particles[3]
    _kind, kernel, w, mu, guard, smoothing_length = laplace
    kid, norm, support = kernel[0], kernel[1], kernel[2]
    n, d = len(offsets) - 1, len(length)
    a = np.zeros((n, d))
    for row in prange(len(rows)):  # fluid rows only: the threads share them evenly (walls would idle one)
        i = rows[row]
        a0, a1, a2 = 0.0, 0.0, 0.0
        for q in range(offsets[i], offsets[i + 1]):
            j = nbr[q]
            r0, r1, r2, d2 = pair_offset(x, i, j, wrap, length)
            if d2 >= support2:
                continue
            g = gradient_factor(kid, norm, support, np.sqrt(d2))
            r_dot_grad = r0 * r0 * g + r1 * r1 * g + r2 * r2 * g
            guarded = d2 + guard * smoothing_length * smoothing_length
            coeff = mass[j] * 2.0 * mu * r_dot_grad / (rho[i] * rho[j] * guarded)
            a0 += coeff * (w[i, 0] - w[j, 0])
            a1 += coeff * (w[i, 1] - w[j, 1])
            if d == 3:
                a2 += coeff * (w[i, 2] - w[j, 2])
        store_row(a, i, a0, a1, a2)
    return a


@njit_parallel
def mueller_viscosity_rows(lists, particles, laplace):
    """Müller's viscosity alone over the full rows: a_i = mu sum_j m_j (w_j - w_i) / (rho_j rho_i) lap W_ij
    (Müller 2003 eq. 14 / rho_i)."""
    offsets, nbr, x, wrap, length, support2 = lists
    rows, mass, rho = particles[0], particles[2], particles[3]
    _kind, kernel, w, mu, _guard, _smoothing_length = laplace
    kid, norm, support, dim = kernel
    n, d = len(offsets) - 1, len(length)
    a = np.zeros((n, d))
    for row in prange(len(rows)):  # fluid rows only: the threads share them evenly (walls would idle one)
        i = rows[row]
        a0, a1, a2 = 0.0, 0.0, 0.0
        for q in range(offsets[i], offsets[i + 1]):
            j = nbr[q]
            d2 = pair_offset(x, i, j, wrap, length)[3]
            if d2 >= support2:
                continue
            coeff = mu * mass[j] / (rho[j] * rho[i]) * laplacian(kid, norm, support, dim, np.sqrt(d2))
            a0 += coeff * (w[j, 0] - w[i, 0])
            a1 += coeff * (w[j, 1] - w[i, 1])
            if d == 3:
                a2 += coeff * (w[j, 2] - w[i, 2])
        store_row(a, i, a0, a1, a2)
    return a


def particles(ctx) -> tuple:
    """(fluid rows, fluid mask, mass, density, velocity) of a step context: the ``particles`` tuple."""
    st = ctx.state
    return ctx.fluid_rows, st.fluid, st.mass, ctx.density, st.velocity


SLOTS = ("pressure", "viscosity", "laplace")


class PairPass:
    """The pair terms of one case's compiled effects, summed in one ``pair_pass`` per step context.

    ``pressure`` (one pressure effect), ``viscosity`` (the artificial viscosity) and ``laplace`` (the Morris
    or Müller viscosity) are the effects that joined it (any may be None); each gives its ``pair_term``.
    An effect asks ``acceleration(ctx, slot)``; the pass runs once for a context and keeps that context's
    three sums until it is asked for another context's; it holds the context weakly, so a finished
    step's context (its pair arrays) is not kept alive by the pass."""

    def __init__(self, pressure=None, viscosity=None, laplace=None):
        self.pressure, self.viscosity, self.laplace = pressure, viscosity, laplace
        self._context: weakref.ref | None = None
        self._sums: tuple = ()

    def acceleration(self, ctx, slot: str) -> np.ndarray:
        if self._context is None or self._context() is not ctx:
            self._sums, self._context = self._run(ctx), weakref.ref(ctx)
        return self._sums[SLOTS.index(slot)]

    def _run(self, ctx) -> tuple:
        st = ctx.state
        pressure = self.pressure.pair_term(ctx) if self.pressure is not None else (NO_PRESSURE, NO_KERNEL, np.empty(0))
        viscosity = (self.viscosity.pair_term(ctx) if self.viscosity is not None
                     else (False, NO_KERNEL, 0.0, 0.0, 0.0, 0.0, 0.0, False))
        laplace = (self.laplace.pair_term(ctx) if self.laplace is not None
                   else (NO_LAPLACE, (*NO_KERNEL, 0), np.ascontiguousarray(st.velocity), 0.0, 0.0, 0.0))
        gradients = ctx.gradient_slots(self.pressure.kernel) if self.pressure is not None else np.empty(0)
        return pair_pass(ctx.lists.half_args, particles(ctx), pressure, viscosity, laplace, gradients,
                         numba.get_num_threads())
