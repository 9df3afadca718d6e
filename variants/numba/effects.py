"""Compiled implementations of the pairwise effects, keyed by the reference effect names.

Each class subclasses the reference effect (same parameters, same time-step limits, the formulas and
sources in reference/effects/<name>.py) and replaces only ``acceleration`` by a prange loop over the
fluid particles' neighbour rows (the Verlet candidates, skipping those beyond the support). Wall rows
are zero, as in the reference. A case with one pressure effect and the artificial viscosity has both
computed in one pass over the half lists, each pair once (``_pressure_and_viscosity_symmetric``, linked
by ``adapt``): the same terms as their separate loops, summed in another order. The Morris viscosity
joins that pass where the case has one pressure effect (the pair's offset, distance and, with the same
kernel, gradient factor are computed once for all three), summed term for term as its own half-list loop. A pressure effect alone
and the Morris and Müller viscosities run over the half lists as well (``symmetric``; False selects the
full-row loops, which the tests hold the symmetric ones to).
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
from .kernels import gradient_factor, kernel_args, laplacian, laplacian_args, value
from .neighbours import pair_offset, sum_thread_copies

MONAGHAN, MUELLER = 0, 1


@njit_inline
def _pressure_coefficient(form, p, p_rho2, inv_rho, i, j):
    """Times -m_j grad W_ij, the pressure acceleration of the pair; Pa m^6/kg^2."""
    if form == MONAGHAN:  # Monaghan 1992 eq. 3.3: p_i / rho_i^2 + p_j / rho_j^2
        return p_rho2[i] + p_rho2[j]
    return 0.5 * (p[i] + p[j]) * inv_rho[i] * inv_rho[j]  # Müller 2003 eq. 10 / rho_i: (p_i + p_j) / (2 rho_i rho_j)


@njit_inline
def _viscosity_coefficient(vr, d2, rho_i, rho_j, h, alpha, beta, c, guard):
    """Pi_ij of an approaching pair (v_ij . r_ij = vr < 0; Monaghan 1992 eqs. 4.1-4.2), m^5/(kg s^2):
    with mu = h vr / D, D = |r|^2 + 0.01 h^2, Pi = (-alpha c mu + beta mu^2) / rho_bar, written over one
    division, h vr (beta h vr - alpha c D) / (D^2 rho_bar) (a division costs as much as the rest)."""
    hvr = h * vr
    D = d2 + guard * h * h
    return hvr * (beta * hvr - alpha * c * D) / (D * D * (0.5 * (rho_i + rho_j)))


@njit_parallel
def _pressure(offsets, nbr, x, wrap, length, support2, rows, mass, rho, p, form, kid, k, H):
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
            f = -mass[j] * _pressure_coefficient(form, p, p_rho2, inv_rho, i, j) * gradient_factor(kid, k, H, np.sqrt(d2))
            a0 += f * r0
            a1 += f * r1
            a2 += f * r2
        _store(a, i, a0, a1, a2)
    return a


@njit_inline
def _morris_coefficient(mu, r0, r1, r2, d2, g, rho_i, rho_j, guard, h):
    """2 mu (r_ij . grad_i W_ij) / (rho_i rho_j (|r_ij|^2 + guard h^2)) of reference.effects.viscosity_morris1997
    (grad_i W_ij = g r_ij): the pair factor of both Morris half-list sums."""
    r_dot_grad = r0 * r0 * g + r1 * r1 * g + r2 * r2 * g
    return 2.0 * mu * r_dot_grad / (rho_i * rho_j * (d2 + guard * h * h))


@njit_parallel
def _pressure_and_viscosity_symmetric(offsets, nbr, x, wrap, length, support2, rows, fluid, mass, rho, p, v, form,
                                      kid, k, H, h, alpha, beta, c, guard, vkid, vk, vH, gradients, threads,
                                      wall_pairs, viscous, morris, vm, mu, mguard, mkid, mk, mH, mueller, mdim):
    """_pressure and _artificial_viscosity in one pass over the half lists (``PairLists.half_args``):
    each fluid-fluid pair is evaluated once and gives both particles their (equal and opposite, Newton's
    third law) terms, since the pressure coefficient, Pi_ij and the gradient factor are symmetric in i,
    j; a fluid-wall pair gives only the fluid particle its term. Each thread adds into its own copy of
    the accelerations (the rows are split into one contiguous share per thread), summed at the end. Half
    the pair work of the full rows; the sums differ from the separate loops' by rounding only (they
    arrive in another order). A non-empty ``gradients`` (one slot per half-list candidate) receives each
    candidate's gradient factor of the pressure kernel (0 beyond the support), for the continuity
    density rate of the same positions. ``threads``: numba's thread count (an argument: read inside,
    it would keep the loop out of numba's cache). ``wall_pairs`` false: no viscosity from fluid-wall pairs.
    ``viscous`` false: the pressure alone (the second array stays 0), the symmetric pass of a case without
    the artificial viscosity. ``morris`` true adds the Morris viscosity of _morris_symmetric (the third
    array; its velocity ``vm`` is the context's viscous velocity, with the walls' no-slip values, its pair
    factor mu, ``mguard`` and kernel ``mkid, mk, mH``), term for term as that loop sums them; with ``mueller``
    true that third array is Müller's viscosity instead, bit for bit what _mueller_viscosity_symmetric sums
    (``mkid, mk, mH, mdim``: its kernel's laplacian_args; ``mguard`` unused): that loop adds c (v_j - v_i),
    this one (-c) (v_i - v_j), and IEEE negation is exact, so each product has the same bits."""
    n, d = len(offsets) - 1, len(length)
    A = np.zeros((threads, n, d))
    B = np.zeros((threads, n, d))
    C = np.zeros((threads if morris else 1, n if morris else 1, d))
    p_rho2 = p / rho**2
    inv_rho = 1.0 / rho
    same_kernel = vkid == kid and vk == k and vH == H
    same_morris_kernel = mkid == kid and mk == k and mH == H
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
                g = gradient_factor(kid, k, H, r)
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
                vr = (v[i, 0] - v[j, 0]) * r0 + (v[i, 1] - v[j, 1]) * r1
                if d == 3:
                    vr += (v[i, 2] - v[j, 2]) * r2
                if viscous and vr < 0.0 and (wall_pairs or fluid[j]):
                    gv = g if same_kernel else gradient_factor(vkid, vk, vH, r)
                    cv = _viscosity_coefficient(vr, d2, rho[i], rho[j], h, alpha, beta, c, guard) * gv
                    b0 -= mass[j] * cv * r0
                    b1 -= mass[j] * cv * r1
                    b2 -= mass[j] * cv * r2
                    if fluid[j]:
                        B[t, j, 0] += mass[i] * cv * r0
                        B[t, j, 1] += mass[i] * cv * r1
                        if d == 3:
                            B[t, j, 2] += mass[i] * cv * r2
                if morris:
                    if mueller:  # Müller 2003 eq. 14 / rho_i; its loop sums + c (v_j - v_i), the same bits
                        cm = -(mu / (rho[j] * rho[i]) * laplacian(mkid, mk, mH, mdim, r))
                    else:
                        gm = g if same_morris_kernel else gradient_factor(mkid, mk, mH, r)
                        cm = _morris_coefficient(mu, r0, r1, r2, d2, gm, rho[i], rho[j], mguard, h)
                    w0 = vm[i, 0] - vm[j, 0]
                    w1 = vm[i, 1] - vm[j, 1]
                    w2 = vm[i, 2] - vm[j, 2] if d == 3 else 0.0
                    c0 += mass[j] * cm * w0
                    c1 += mass[j] * cm * w1
                    c2 += mass[j] * cm * w2
                    if fluid[j]:
                        C[t, j, 0] -= mass[i] * cm * w0
                        C[t, j, 1] -= mass[i] * cm * w1
                        if d == 3:
                            C[t, j, 2] -= mass[i] * cm * w2
            A[t, i, 0] += a0
            A[t, i, 1] += a1
            B[t, i, 0] += b0
            B[t, i, 1] += b1
            if d == 3:
                A[t, i, 2] += a2
                B[t, i, 2] += b2
            if morris:
                C[t, i, 0] += c0
                C[t, i, 1] += c1
                if d == 3:
                    C[t, i, 2] += c2
    return sum_thread_copies(A), sum_thread_copies(B), sum_thread_copies(C)


@njit
def _store(a, i, a0, a1, a2):
    a[i, 0] = a0
    a[i, 1] = a1
    if a.shape[1] == 3:
        a[i, 2] = a2


@njit_parallel
def _artificial_viscosity(offsets, nbr, x, wrap, length, support2, rows, mass, rho, v, h, alpha, beta, c, guard,
                          kid, k, H, fluid, wall_pairs):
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
            f = -mass[j] * _viscosity_coefficient(vr, d2, rho[i], rho[j], h, alpha, beta, c, guard) * gradient_factor(
                kid, k, H, np.sqrt(d2))
            a0 += f * r0
            a1 += f * r1
            a2 += f * r2
        _store(a, i, a0, a1, a2)
    return a


@njit_parallel
def _morris(offsets, nbr, x, wrap, length, support2, rows, mass, rho, v, h, mu, guard, kid, k, H):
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
            g = gradient_factor(kid, k, H, np.sqrt(d2))
            r_dot_grad = r0 * r0 * g + r1 * r1 * g + r2 * r2 * g
            coeff = mass[j] * 2.0 * mu * r_dot_grad / (rho[i] * rho[j] * (d2 + guard * h * h))
            a0 += coeff * (v[i, 0] - v[j, 0])
            a1 += coeff * (v[i, 1] - v[j, 1])
            if d == 3:
                a2 += coeff * (v[i, 2] - v[j, 2])
        _store(a, i, a0, a1, a2)
    return a


@njit_parallel
def _morris_symmetric(offsets, nbr, x, wrap, length, support2, rows, fluid, mass, rho, v, h, mu, guard, kid, k, H,
                      threads):
    """_morris over the half lists: the pair factor 2 mu r . grad W / (rho_i rho_j (|r|^2 + guard h^2)) is
    symmetric, so i gains m_j times it times (v_i - v_j) and a fluid j gains m_i times it times (v_j - v_i);
    per-thread copies as in _pressure_and_viscosity_symmetric."""
    n, d = len(offsets) - 1, len(length)
    A = np.zeros((threads, n, d))
    for t in prange(threads):
        for row in range(t * len(rows) // threads, (t + 1) * len(rows) // threads):
            i = rows[row]
            a0, a1, a2 = 0.0, 0.0, 0.0
            for q in range(offsets[i], offsets[i + 1]):
                j = nbr[q]
                r0, r1, r2, d2 = pair_offset(x, i, j, wrap, length)
                if d2 >= support2:
                    continue
                g = gradient_factor(kid, k, H, np.sqrt(d2))
                c = _morris_coefficient(mu, r0, r1, r2, d2, g, rho[i], rho[j], guard, h)
                w0 = v[i, 0] - v[j, 0]
                w1 = v[i, 1] - v[j, 1]
                w2 = v[i, 2] - v[j, 2] if d == 3 else 0.0
                a0 += mass[j] * c * w0
                a1 += mass[j] * c * w1
                a2 += mass[j] * c * w2
                if fluid[j]:
                    A[t, j, 0] -= mass[i] * c * w0
                    A[t, j, 1] -= mass[i] * c * w1
                    if d == 3:
                        A[t, j, 2] -= mass[i] * c * w2
            A[t, i, 0] += a0
            A[t, i, 1] += a1
            if d == 3:
                A[t, i, 2] += a2
    return sum_thread_copies(A)


@njit_parallel
def _mueller_viscosity_symmetric(offsets, nbr, x, wrap, length, support2, rows, fluid, mass, rho, v, mu, kid, kl, H,
                                 dim, threads):
    """_mueller_viscosity over the half lists: the pair factor mu lap W / (rho_i rho_j) is symmetric, so i
    gains m_j times it times (v_j - v_i) and a fluid j gains m_i times it times (v_i - v_j)."""
    n, d = len(offsets) - 1, len(length)
    A = np.zeros((threads, n, d))
    for t in prange(threads):
        for row in range(t * len(rows) // threads, (t + 1) * len(rows) // threads):
            i = rows[row]
            a0, a1, a2 = 0.0, 0.0, 0.0
            for q in range(offsets[i], offsets[i + 1]):
                j = nbr[q]
                d2 = pair_offset(x, i, j, wrap, length)[3]
                if d2 >= support2:
                    continue
                c = mu / (rho[j] * rho[i]) * laplacian(kid, kl, H, dim, np.sqrt(d2))
                w0 = v[j, 0] - v[i, 0]
                w1 = v[j, 1] - v[i, 1]
                w2 = v[j, 2] - v[i, 2] if d == 3 else 0.0
                a0 += mass[j] * c * w0
                a1 += mass[j] * c * w1
                a2 += mass[j] * c * w2
                if fluid[j]:
                    A[t, j, 0] -= mass[i] * c * w0
                    A[t, j, 1] -= mass[i] * c * w1
                    if d == 3:
                        A[t, j, 2] -= mass[i] * c * w2
            A[t, i, 0] += a0
            A[t, i, 1] += a1
            if d == 3:
                A[t, i, 2] += a2
    return sum_thread_copies(A)


@njit_parallel
def _mueller_viscosity(offsets, nbr, x, wrap, length, support2, rows, mass, rho, v, mu, kid, kl, H, dim):
    """a_i = mu sum_j m_j (v_j - v_i) / (rho_j rho_i) lap W_ij (Müller 2003 eq. 14 / rho_i), fluid rows."""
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
            coeff = mu * mass[j] / (rho[j] * rho[i]) * laplacian(kid, kl, H, dim, np.sqrt(d2))
            a0 += coeff * (v[j, 0] - v[i, 0])
            a1 += coeff * (v[j, 1] - v[i, 1])
            if d == 3:
                a2 += coeff * (v[j, 2] - v[i, 2])
        _store(a, i, a0, a1, a2)
    return a


def _fused(ctx, pressure, viscosity=None, morris=None):
    """(pressure, artificial viscosity, Morris or Müller viscosity) accelerations of one fused pass, computed
    once per context; ``viscosity`` (the artificial one) and ``morris`` (ViscosityMorris1997Numba or
    ViscosityMueller2003Numba) may be None (their arrays are then unused)."""
    cache = ctx.__dict__.setdefault("_fused_pressure_viscosity", {})
    key = (id(pressure), id(viscosity), id(morris))
    if key not in cache:
        st = ctx.state
        av = (viscosity.alpha, viscosity.beta, float(ctx.eos.sound_speed), AV_GUARD, *kernel_args(viscosity.kernel)) \
            if viscosity is not None else (0.0, 0.0, 0.0, AV_GUARD, *kernel_args(pressure.kernel))
        if morris is None:
            mv = (st.velocity, 0.0, MORRIS_GUARD, *kernel_args(pressure.kernel), False, 0)
        else:  # (vm, mu, mguard, mkid, mk, mH, mueller, mdim): Müller's Laplacian viscosity or Morris'
            mueller = isinstance(morris, ViscosityMueller2003Numba)
            mkid, mk, mH, mdim = laplacian_args(morris.kernel) if mueller else (*kernel_args(morris.kernel), 0)
            mv = (np.ascontiguousarray(ctx.viscous_velocity), morris.mu, MORRIS_GUARD, mkid, mk, mH, mueller, mdim)
        cache[key] = _pressure_and_viscosity_symmetric(
            *ctx.lists.half_args, ctx.fluid_rows, st.fluid, st.mass, ctx.density, ctx.pressure, st.velocity,
            pressure.form, *kernel_args(pressure.kernel), ctx.smoothing_length, *av,
            ctx.gradient_slots(pressure.kernel), numba.get_num_threads(),
            viscosity.wall_pairs if viscosity is not None else False, viscosity is not None, morris is not None, *mv)
    return cache[key]


def _fused_morris(pressure):
    """The Morris or Müller viscosity fused into ``pressure``'s pass, or None (not linked, or either runs
    its full-row loop)."""
    m = pressure.morris_with
    return m if m is not None and m.symmetric and pressure.symmetric else None


class PressureMonaghan1992Numba(PressureMonaghan1992):
    form = MONAGHAN
    fused_with = None  # the artificial viscosity twin of the same case (set by adapt): one pass for both
    morris_with = None  # the Morris viscosity of the same case (set by adapt): in the same pass
    symmetric = True  # alone, over the half lists (each pair once); False: the full-row loop (_pressure)

    def acceleration(self, ctx):
        if self.fused_with is not None or _fused_morris(self) is not None:
            a = _fused(ctx, self, self.fused_with, _fused_morris(self))[0]
        elif self.symmetric:
            a = _fused(ctx, self)[0]
        else:
            st = ctx.state
            a = _pressure(*ctx.lists.args, ctx.fluid_rows, st.mass, ctx.density, ctx.pressure,
                          self.form, *kernel_args(self.kernel))
        factor = getattr(self, "lattice_factor", 1.0)  # the reference's lattice_correction (Monaghan form only)
        return a if factor == 1.0 else a / factor


class PressureMueller2003Numba(PressureMueller2003):
    form = MUELLER
    fused_with = None
    morris_with = None
    symmetric = True
    acceleration = PressureMonaghan1992Numba.acceleration


class ArtificialViscosityMonaghan1992Numba(ArtificialViscosityMonaghan1992):
    fused_with = None  # the pressure twin of the same case (set by adapt)

    def acceleration(self, ctx):
        if self.fused_with is not None:
            return _fused(ctx, self.fused_with, self, _fused_morris(self.fused_with))[1]
        st = ctx.state
        return _artificial_viscosity(*ctx.lists.args, ctx.fluid_rows, st.mass, ctx.density, st.velocity,
                                     ctx.smoothing_length, self.alpha, self.beta, float(ctx.eos.sound_speed), AV_GUARD,
                                     *kernel_args(self.kernel), st.fluid, self.wall_pairs)


class ViscosityMorris1997Numba(ViscosityMorris1997):
    symmetric = True  # over the half lists (each pair once); False: the full-row loop (_morris)
    fused_pressure = None  # the pressure effect of the same case (set by adapt): summed in its pass

    def acceleration(self, ctx):
        p = self.fused_pressure
        if p is not None and _fused_morris(p) is self:
            return _fused(ctx, p, p.fused_with, self)[2]
        st = ctx.state
        v = np.ascontiguousarray(ctx.viscous_velocity)
        if self.symmetric:
            return _morris_symmetric(*ctx.lists.half_args, ctx.fluid_rows, st.fluid, st.mass, ctx.density, v,
                                     ctx.smoothing_length, self.mu, MORRIS_GUARD, *kernel_args(self.kernel),
                                     numba.get_num_threads())
        return _morris(*ctx.lists.args, ctx.fluid_rows, st.mass, ctx.density, v, ctx.smoothing_length, self.mu,
                       MORRIS_GUARD, *kernel_args(self.kernel))


class ViscosityMueller2003Numba(ViscosityMueller2003):
    symmetric = True  # over the half lists (each pair once); False: the full-row loop (_mueller_viscosity)
    fused_pressure = None  # the pressure effect of the same case (set by adapt): summed in its pass

    def acceleration(self, ctx):
        p = self.fused_pressure
        if p is not None and _fused_morris(p) is self:
            return _fused(ctx, p, p.fused_with, self)[2]
        st = ctx.state
        v = np.ascontiguousarray(ctx.viscous_velocity)
        if self.symmetric:
            return _mueller_viscosity_symmetric(*ctx.lists.half_args, ctx.fluid_rows, st.fluid, st.mass, ctx.density,
                                                v, self.mu, *laplacian_args(self.kernel), numba.get_num_threads())
        return _mueller_viscosity(*ctx.lists.args, ctx.fluid_rows, st.mass, ctx.density, v, self.mu,
                                  *laplacian_args(self.kernel))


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
def _particle_shift(offsets, nbr, x, wrap, length, support2, rows, volume, kid, k, H, w_dx, tensile_r, tensile_n,
                    whole_n, scale, cap, velocity, correct):
    """reference ParticleShiftingSun2017.shift on the fluid rows: grad C_i = sum_j V_j [1 + R (W_ij /
    W(dx))^n] grad_i W_ij (Lind 2012 eq. 8), dr_i = -scale grad C_i capped at ``cap`` (m); with
    ``correct`` the Taylor step u_i += sum_j V_j (u_j - u_i) (grad_i W_ij . dr_i) (Lind 2012 §3.2), every
    du from the velocities before any is added (as the reference). Returns dr (n, d), m; walls 0."""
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
            tensile = tensile_r * _power(value(kid, k, H, r) / w_dx, tensile_n, whole_n)
            f = volume[j] * (1.0 + tensile) * gradient_factor(kid, k, H, r)
            g0 += f * r0
            g1 += f * r1
            g2 += f * r2
        s0, s1, s2 = -scale * g0, -scale * g1, -scale * g2
        norm = np.sqrt(s0 * s0 + s1 * s1 + s2 * s2)
        if norm > cap:
            c = cap / norm
            s0, s1, s2 = s0 * c, s1 * c, s2 * c
        _store(dr, i, s0, s1, s2)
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
                f = volume[j] * gradient_factor(kid, k, H, np.sqrt(d2)) * (r0 * s0 + r1 * s1 + r2 * s2)
                a0 += f * (velocity[j, 0] - velocity[i, 0])
                a1 += f * (velocity[j, 1] - velocity[i, 1])
                if d == 3:
                    a2 += f * (velocity[j, 2] - velocity[i, 2])
            _store(du, i, a0, a1, a2)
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
        dr = _particle_shift(*ctx.lists.args, ctx.fluid_rows, st.mass / ctx.density, *kernel_args(kernel), w_dx,
                             float(p["tensile_r"]), n, whole, scale, p["max_shift"] * self.spacing, v,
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
def _control_force(xc, vc, hc, peak, scale, rows, x, v, mass, rho, attraction_weight, velocity_weight, threads):
    """reference SkeletalControl.acceleration (plain mode) and its control-velocity limit in two passes
    over the (skeletal c, fluid i) pairs with |x_c - x_i| < h_c:
    coverage_c = W(0, h_c) sum_i V_i w^_ci, alpha_c = 1 - min(1, coverage_c); then
    a_i += s_c [W_a alpha_c w^ (x_c - x_i) / max(|x_c - x_i|, 1e-12 h_c) + W_v w^ (v_c - v_i)], with
    w^ = (1 - |x_c - x_i|^2 / h_c^2)^3. Each c visits only the cells of the fluid grid (``_control_grid``)
    that its support's bounding box touches, not every fluid particle. The coverage runs in parallel over
    c; the forces over contiguous shares of c with equal pair counts, one per thread, each adding into its own copy of
    the accelerations, summed at the end (the same terms as the reference, summed in another order).
    ``threads``: numba's thread count; ``scale``: s_c (``SkeletalControl.scales``). Returns
    (a, max_i sum_c s_c w^_ci) (the latter for dt <= 1 / (W_v max_i sum_c s_c w^))."""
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

    def held_shape(self, x, t):
        target, p, blend = super().held_shape(x, t)
        if isinstance(target, Hand):
            compiled = self.__dict__.setdefault("_compiled_targets", {})  # made once per target, not per step
            if id(target) not in compiled:
                compiled[id(target)] = _CompiledHand(target)
            target = compiled[id(target)]
        return target, p, blend

    def warm(self, dim: int) -> None:
        """Compile (or load from the cache) the control loops before the run, so that the compilation is
        not counted in the control overhead the validator measures."""
        one = np.zeros((1, dim))
        _control_force(one, one, np.ones(1), np.ones(1), np.ones(1), np.zeros(1, np.int64), one, one, np.ones(1), np.ones(1),
                       0.0, 0.0, numba.get_num_threads())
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
        result = _control_force(np.ascontiguousarray(xc, dtype=np.float64), np.ascontiguousarray(vc, dtype=np.float64),
                                hc, self._poly6_peak(hc), np.ascontiguousarray(self.scales(st.time), dtype=np.float64),
                                rows, st.position, st.velocity, st.mass,
                                ctx.density, float(self.W_a), float(self.W_v), numba.get_num_threads())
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
