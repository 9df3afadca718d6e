"""NumbaStepContext: the reference StepContext with the neighbour search, the summation density, the
continuity density rate and the Adami 2012 wall fields (pressure, density, no-slip velocity) done by
compiled loops over the Verlet candidate rows (``lists``; each loop skips the candidates beyond the
support); formulas and sources as in reference.context and reference.boundaries. The EOS is the
reference's. ``pairs`` (the reference's Pairs) is built from exact CSR lists only when a reference
effect asks for it (fallback), so such an effect sees exactly what it would in the reference. The DFSPH
solver's operators on this context are variants/numba/dfsph_operators.py."""

from __future__ import annotations

from functools import cached_property

import numba
import numpy as np

from reference.context import StepContext

from reference.boundaries import BoundaryAdami2012

from .jit import njit, njit_parallel, prange
from .kernels import gradient_factor, kernel_args, laplacian, laplacian_args, value
from .neighbours import CSR, PairLists, VerletLists, pair_offset, sum_thread_copies, sum_thread_copies_1d


@njit_parallel
def summation_density(lists, mass, kernel):
    """rho_i = m_i W(0) + sum_j m_j W(|r_ij|) (paper eq. 7, Müller 2003 eq. 3), kg/m^3."""
    offsets, nbr, x, wrap, length, support2 = lists
    kid, norm, support = kernel
    n = len(offsets) - 1
    rho = np.empty(n)
    w0 = value(kid, norm, support, 0.0)
    for i in prange(n):
        s = mass[i] * w0
        for q in range(offsets[i], offsets[i + 1]):
            j = nbr[q]
            d2 = pair_offset(x, i, j, wrap, length)[3]
            if d2 < support2:
                s += mass[j] * value(kid, norm, support, np.sqrt(d2))
        rho[i] = s
    return rho


@njit_parallel
def summation_density_symmetric(lists, rows, mass, kernel, threads):
    """summation_density over the half lists (each pair once, W symmetric): the row i gains m_j W_ij and j
    gains m_i W_ij, j a fluid or a wall particle (a wall's full row holds only its fluid neighbours, each
    in that fluid particle's half row); per-thread copies as in density_rate_symmetric."""
    offsets, nbr, x, wrap, length, support2 = lists
    kid, norm, support = kernel
    n = len(offsets) - 1
    R = np.zeros((threads, n))
    w0 = value(kid, norm, support, 0.0)
    for t in prange(threads):
        for row in range(t * len(rows) // threads, (t + 1) * len(rows) // threads):
            i = rows[row]
            s = 0.0
            for q in range(offsets[i], offsets[i + 1]):
                j = nbr[q]
                d2 = pair_offset(x, i, j, wrap, length)[3]
                if d2 < support2:
                    w = value(kid, norm, support, np.sqrt(d2))
                    s += mass[j] * w
                    R[t, j] += mass[i] * w
            R[t, i] += s
    return sum_thread_copies_1d(R, mass * w0)


@njit_parallel
def density_rate(lists, rows, mass, v, kernel):
    """d rho_i / dt = sum_j m_j (v_i - v_j) . grad_i W_ij (Monaghan 1992 eq. 2.8), fluid rows; kg/m^3/s."""
    offsets, nbr, x, wrap, length, support2 = lists
    kid, norm, support = kernel
    n, d = len(offsets) - 1, len(length)
    out = np.zeros(n)
    for row in prange(len(rows)):  # fluid rows only: the threads share them evenly (walls would idle one)
        i = rows[row]
        s = 0.0
        for q in range(offsets[i], offsets[i + 1]):
            j = nbr[q]
            r0, r1, r2, d2 = pair_offset(x, i, j, wrap, length)
            if d2 >= support2:
                continue
            dot = (v[i, 0] - v[j, 0]) * r0 + (v[i, 1] - v[j, 1]) * r1
            if d == 3:
                dot += (v[i, 2] - v[j, 2]) * r2
            s += mass[j] * dot * gradient_factor(kid, norm, support, np.sqrt(d2))
        out[i] = s
    return out


@njit_parallel
def density_diffusion_rate(lists, rows, fluid, mass, rho, kernel, diffusion):
    """Molteni & Colagrossi 2009 density diffusion (reference.context.StepContext.density_diffusion_rate):
    D_i = coeff sum_j V_j (rho_j - rho_i + a . r_ij) (-r_ij . grad_i W_ij) / (|r_ij|^2 + eta^2) over fluid
    j, coeff = 2 delta h c; kg/m^3/s. ``diffusion``: (coeff, eta^2, a), a = rho0 g / c^2 (kg/m^4, Fourtakas
    et al. 2019's hydrostatic correction), or zeros for the plain form."""
    offsets, nbr, x, wrap, length, support2 = lists
    kid, norm, support = kernel
    coeff, eta2, hydrostatic = diffusion
    n, d = len(offsets) - 1, len(length)
    out = np.zeros(n)
    for row in prange(len(rows)):
        i = rows[row]
        s = 0.0
        for q in range(offsets[i], offsets[i + 1]):
            j = nbr[q]
            if not fluid[j]:
                continue
            r0, r1, r2, d2 = pair_offset(x, i, j, wrap, length)
            if d2 >= support2:
                continue
            diff = rho[j] - rho[i] + (r0 * hydrostatic[0] + r1 * hydrostatic[1] + (r2 * hydrostatic[2] if d == 3 else 0.0))
            s += mass[j] / rho[j] * diff * (-gradient_factor(kid, norm, support, np.sqrt(d2)) * d2) / (d2 + eta2)
        out[i] = coeff * s
    return out


@njit_parallel
def density_rate_symmetric(lists, rows, fluid, mass, v, rho, gradients, diffusion, threads):
    """density_rate over the half lists with the force pass's gradient factors (one per half-list
    candidate, 0 beyond the support): each fluid-fluid pair once, the term (v_i - v_j) . grad W_ij being
    the same for i and j (both differences change sign); per-thread copies as in
    pair_pass.pair_pass. ``coeff`` > 0 adds density_diffusion_rate in the same pass
    (coeff = 2 delta h c, eta2 = eta^2, ``hydrostatic`` a as there): its pair factor psi = (rho_j - rho_i +
    a . r_ij) (-r_ij . grad_i W_ij) / (|r_ij|^2 + eta^2) changes sign with i <-> j, so i gains V_j psi and j
    loses V_i psi (fluid pairs only). ``lists``: PairLists.half_args; ``diffusion``: (coeff, eta2, a)."""
    offsets, nbr, x, wrap, length, _ = lists
    coeff, eta2, hydrostatic = diffusion
    n, d = len(offsets) - 1, len(length)
    R = np.zeros((threads, n))
    diffuse = coeff > 0.0
    for t in prange(threads):
        for row in range(t * len(rows) // threads, (t + 1) * len(rows) // threads):
            i = rows[row]
            s = 0.0
            s_diff = 0.0
            for q in range(offsets[i], offsets[i + 1]):
                j = nbr[q]
                r0, r1, r2, d2 = pair_offset(x, i, j, wrap, length)
                dot = (v[i, 0] - v[j, 0]) * r0 + (v[i, 1] - v[j, 1]) * r1
                if d == 3:
                    dot += (v[i, 2] - v[j, 2]) * r2
                term = dot * gradients[q]
                s += mass[j] * term
                if fluid[j]:
                    R[t, j] += mass[i] * term
                    if diffuse:
                        diff = rho[j] - rho[i] + (r0 * hydrostatic[0] + r1 * hydrostatic[1]
                                                  + (r2 * hydrostatic[2] if d == 3 else 0.0))
                        psi = diff * (-gradients[q] * d2) / (d2 + eta2)
                        s_diff += mass[j] / rho[j] * psi
                        R[t, j] -= coeff * mass[i] / rho[i] * psi
            R[t, i] += s + coeff * s_diff
    return sum_thread_copies_1d(R, np.zeros(n))


@njit_parallel
def adami_wall_sums(lists, walls, fluid, rho, p, v, g, kernel):
    """Per wall particle w, over its fluid neighbours f (Adami 2012 eqs. 22, 27):
    sum W, sum p_f W + rho_f (g . r_wf) W, and sum v_f W."""
    offsets, nbr, x, wrap, length, support2 = lists
    kid, norm, support = kernel
    n, d = len(offsets) - 1, len(length)
    sum_w = np.zeros(n)
    sum_p = np.zeros(n)
    sum_v = np.zeros((n, d))
    for row in prange(len(walls)):
        w = walls[row]
        for q in range(offsets[w], offsets[w + 1]):
            f = nbr[q]
            if not fluid[f]:
                continue
            r0, r1, r2, d2 = pair_offset(x, w, f, wrap, length)
            if d2 >= support2:
                continue
            W = value(kid, norm, support, np.sqrt(d2))
            g_dot_r = r0 * g[0] + r1 * g[1]
            if d == 3:
                g_dot_r += r2 * g[2]
            sum_w[w] += W
            sum_p[w] += p[f] * W + rho[f] * g_dot_r * W
            for m in range(d):
                sum_v[w, m] += v[f, m] * W
    return sum_w, sum_p, sum_v


@njit_parallel
def colour_sums(lists, fluid, volume, kernel, lid, laplacian_norm, dim):
    """Müller 2003 §3.3 over fluid neighbours j (V_j = m_j / rho_j): c_i = sum_j V_j W_ij (+ own term for
    fluid i), n_i = sum_j V_j grad W_ij, lap_i = sum_j V_j lap W_ij (+ own term); as reference.context."""
    offsets, nbr, x, wrap, length, support2 = lists
    kid, norm, support = kernel
    n, d = len(offsets) - 1, len(length)
    c = np.zeros(n)
    normal = np.zeros((n, d))
    lap = np.zeros(n)
    w0 = value(kid, norm, support, 0.0)
    l0 = laplacian(lid, laplacian_norm, support, dim, 0.0)
    for i in prange(n):
        sc, sl, n0, n1, n2 = 0.0, 0.0, 0.0, 0.0, 0.0
        for q in range(offsets[i], offsets[i + 1]):
            j = nbr[q]
            if not fluid[j]:
                continue
            r0, r1, r2, d2 = pair_offset(x, i, j, wrap, length)
            if d2 >= support2:
                continue
            r = np.sqrt(d2)
            sc += volume[j] * value(kid, norm, support, r)
            g = volume[j] * gradient_factor(kid, norm, support, r)
            n0 += g * r0
            n1 += g * r1
            n2 += g * r2
            sl += volume[j] * laplacian(lid, laplacian_norm, support, dim, r)
        if fluid[i]:
            sc += volume[i] * w0
            sl += volume[i] * l0
        c[i] = sc
        lap[i] = sl
        normal[i, 0] = n0
        normal[i, 1] = n1
        if d == 3:
            normal[i, 2] = n2
    return c, normal, lap


@njit_parallel
def colour_sums_symmetric(lists, rows, fluid, volume, kernel, lid, laplacian_norm, dim, threads):
    """colour_sums over the half lists, each pair once: W and lap W are symmetric and grad_j W_ji =
    -grad_i W_ij, so a fluid pair gives i V_j (W, grad, lap) and j V_i (W, -grad, lap); a fluid-wall pair
    gives only the wall V_i (W, -grad, lap) (walls are no one's neighbours in the colour field, and a
    wall's full row holds its fluid neighbours). Per-thread copies as in density_rate_symmetric."""
    offsets, nbr, x, wrap, length, support2 = lists
    kid, norm, support = kernel
    n, d = len(offsets) - 1, len(length)
    C = np.zeros((threads, n))
    N = np.zeros((threads, n, d))
    Lp = np.zeros((threads, n))
    for t in prange(threads):
        for row in range(t * len(rows) // threads, (t + 1) * len(rows) // threads):
            i = rows[row]
            sc, sl, n0, n1, n2 = 0.0, 0.0, 0.0, 0.0, 0.0
            for q in range(offsets[i], offsets[i + 1]):
                j = nbr[q]
                r0, r1, r2, d2 = pair_offset(x, i, j, wrap, length)
                if d2 >= support2:
                    continue
                r = np.sqrt(d2)
                w = value(kid, norm, support, r)
                g = gradient_factor(kid, norm, support, r)
                lw = laplacian(lid, laplacian_norm, support, dim, r)
                C[t, j] += volume[i] * w
                Lp[t, j] += volume[i] * lw
                N[t, j, 0] -= volume[i] * g * r0
                N[t, j, 1] -= volume[i] * g * r1
                if d == 3:
                    N[t, j, 2] -= volume[i] * g * r2
                if fluid[j]:
                    sc += volume[j] * w
                    sl += volume[j] * lw
                    n0 += volume[j] * g * r0
                    n1 += volume[j] * g * r1
                    n2 += volume[j] * g * r2
            C[t, i] += sc
            Lp[t, i] += sl
            N[t, i, 0] += n0
            N[t, i, 1] += n1
            if d == 3:
                N[t, i, 2] += n2
    own = np.where(fluid, volume, 0.0)  # a fluid particle's own term V_i W(0), V_i lap W(0)
    return (sum_thread_copies_1d(C, own * value(kid, norm, support, 0.0)), sum_thread_copies(N),
            sum_thread_copies_1d(Lp, own * laplacian(lid, laplacian_norm, support, dim, 0.0)))


@njit
def max_fluid_norm(vectors, fluid):
    """max_i |vectors_i| over fluid rows (the reference's sum of squares, then the root of the largest)."""
    best = 0.0
    for i in range(len(fluid)):
        if fluid[i]:
            s = 0.0
            for m in range(vectors.shape[1]):
                s += vectors[i, m] * vectors[i, m]
            best = max(best, s)
    return np.sqrt(best)


class NumbaStepContext(StepContext):
    symmetric_density = True  # the summation density and colour field over the half lists; False: full rows
    verlet: VerletLists | None = None  # one simulation's lists, on the class for_simulation() makes for it

    @classmethod
    def for_simulation(cls) -> type[NumbaStepContext]:
        """The context class of one simulation: it owns that simulation's Verlet lists, which last between
        its evaluations (the reference's settings carry nothing of the variant's)."""
        return type(cls.__name__, (cls,), {"verlet": VerletLists(), "__module__": cls.__module__,
                                           "__qualname__": cls.__qualname__})

    def max_fluid_norm(self, vectors):
        return float(max_fluid_norm(np.ascontiguousarray(vectors), self.state.fluid))

    @cached_property
    def lists(self) -> PairLists:
        """This evaluation's neighbour candidates, from the simulation's Verlet lists (owned by its context
        class, ``for_simulation``; rebuilt when the particles have moved far enough). A context of the bare
        class searches afresh."""
        self.mark("pairs")
        s = self.settings
        st = self.state
        active = None if np.all(st.fluid) else st.fluid
        verlet = type(self).verlet or VerletLists()
        return verlet.update(st.position, s.support_radius, s.periodic_lengths, s.periodic_lower, active)

    def prepare_neighbours(self) -> None:
        self.lists  # noqa: B018 (the Verlet lists: the search, when the particles have moved far enough)

    @cached_property
    def fluid_rows(self) -> np.ndarray:
        """Indices of the fluid particles: the rows the force loops run over."""
        return np.flatnonzero(self.state.fluid)

    @cached_property
    def csr(self) -> CSR:
        """The exact CSR lists of this evaluation (for the reference's Pairs; the loops read ``lists``)."""
        return self.lists.exact()

    @cached_property
    def pairs(self):
        return self.csr.to_pairs()

    @cached_property
    def colour_field(self):
        """Compiled reference.context.StepContext.colour_field (poly6 colour kernel)."""
        self.mark("colour_field")
        st = self.state
        kernel = self.settings.colour_kernel
        volume = st.mass / self.density
        if self.symmetric_density:
            return colour_sums_symmetric(self.lists.half_args, self.fluid_rows, st.fluid, volume, kernel_args(kernel),
                                         *laplacian_args(kernel)[:2], kernel.dim, numba.get_num_threads())
        return colour_sums(self.lists.args, st.fluid, volume, kernel_args(kernel),
                           *laplacian_args(kernel)[:2], kernel.dim)

    @cached_property
    def summation_density(self):
        """Compiled reference.context.StepContext.summation_density (the half lists, or full rows)."""
        self.mark("summation_density")
        st = self.state
        if self.symmetric_density:
            return summation_density_symmetric(self.lists.half_args, self.fluid_rows, st.mass,
                                               kernel_args(self.density_kernel), numba.get_num_threads())
        return summation_density(self.lists.args, st.mass, kernel_args(self.density_kernel))

    @cached_property
    def _density_pressure(self):
        self.mark("density")
        st = self.state
        rho = st.density.copy() if self.settings.density_form == "continuity" else self.summation_density.copy()
        p = self.eos.pressure(rho)
        b = self.settings.boundary
        if b is not None and not np.all(st.fluid):
            if type(b) is not BoundaryAdami2012:
                return b.wall_pressure_density(self, rho, p)
            g = np.asarray(b.body_acceleration(st.time), dtype=np.float64)
            sum_w, sum_p, sum_v = adami_wall_sums(self.lists.args, np.flatnonzero(~st.fluid), st.fluid, rho, p,
                                                  st.velocity, g, kernel_args(self.density_kernel))
            self._wall_sums = (sum_w, sum_v)
            wall = ~st.fluid
            has = wall & (sum_w > 0.0)
            p = p.copy()
            rho = rho.copy()
            p[wall] = 0.0
            p[has] = sum_p[has] / sum_w[has]  # Adami eq. 27 (walls not accelerated)
            if self.eos.clamp_negative:
                p[wall] = np.maximum(p[wall], 0.0)
            rho[wall] = self.eos.density(p[wall])  # Adami eq. 28
        return rho, p

    def gradient_slots(self, kernel) -> np.ndarray:
        """Where a force pass should store its candidates' gradient factors of ``kernel``: one slot per
        candidate when the continuity density rate will need them (the density kernel, continuity form),
        else an empty array (nothing stored)."""
        if self.settings.density_form != "continuity" or kernel_args(kernel) != kernel_args(self.density_kernel):
            return np.empty(0)
        if not hasattr(self, "_stored_gradients"):
            self._stored_gradients = np.empty(len(self.lists.half_args[1]))  # slots of the half lists
        return self._stored_gradients

    @cached_property
    def density_rate(self):
        self.mark("density_rate")
        st = self.state
        delta = self.settings.density_diffusion
        smoothing_length = self.settings.smoothing_length
        coeff = 2.0 * delta * smoothing_length * float(self.eos.sound_speed)
        eta2 = (0.1 * smoothing_length) ** 2  # reference: eta = 0.1 h
        hydrostatic = np.zeros(3)  # a = rho0 g / c^2 of the hydrostatic correction (zeros: the plain form)
        gravity = self.settings.density_diffusion_gravity
        if gravity is not None:
            g = gravity(st.time)
            hydrostatic[:len(g)] = self.eos.rest_density * g / float(self.eos.sound_speed) ** 2
        if hasattr(self, "_stored_gradients"):  # filled by the (half-list) force pass of this context
            diffusion = (coeff if delta > 0.0 else 0.0, eta2, hydrostatic)  # in the same pass (coeff 0: none)
            return density_rate_symmetric(self.lists.half_args, self.fluid_rows, st.fluid, st.mass, st.velocity,
                                          st.density, self._stored_gradients, diffusion, numba.get_num_threads())
        rate = density_rate(self.lists.args, self.fluid_rows, st.mass, st.velocity,
                            kernel_args(self.density_kernel))
        if delta > 0.0:
            rate = rate + density_diffusion_rate(self.lists.args, self.fluid_rows, st.fluid, st.mass, st.density,
                                                 kernel_args(self.density_kernel), (coeff, eta2, hydrostatic))
        return rate

    @cached_property
    def viscous_velocity(self):
        """Adami eqs. 22-23: walls 2 v_w - v^_w with v^_w = sum_f v_f W / sum_f W (no-slip)."""
        self.mark("viscous_velocity")
        b, st = self.settings.boundary, self.state
        if b is None or np.all(st.fluid):
            return st.velocity
        if type(b) is not BoundaryAdami2012:
            return b.viscous_velocity(self)
        if not b.no_slip:
            return st.velocity
        if not hasattr(self, "_wall_sums"):
            self.density  # the wall sums are built with the wall pressure
        sum_w, sum_v = self._wall_sums
        out = st.velocity.copy()
        has = (~st.fluid) & (sum_w > 0.0)
        out[has] = 2.0 * st.velocity[has] - sum_v[has] / sum_w[has, None]
        return out
