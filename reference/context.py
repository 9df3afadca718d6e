"""StepContext: the quantities that several effects share within one force evaluation.

Each shared quantity (neighbour pairs, density, pressure, colour field, velocity seen by viscous terms)
is a lazily computed property: it is built on first use and at most once per context, and a context
lives for exactly one force evaluation. So a case that declares no effect needing neighbours runs no
neighbour search, and a case without surface tension never builds the colour field.
``ctx.computed`` lists what was built, in order, and ``settings.builds`` counts every build of every
context of a simulation (force evaluation, time-step rule, density rate, shifting, scalar rates alike),
so tests can prove both statements over whole steps.
"""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

from .neighbours import Pairs, find_pairs
from .smoothing_kernels import SmoothingKernel
from .state import ParticleState


@dataclass
class SPHSettings:
    """Discretisation settings shared by all effects of one simulation.

    support_radius : m (kernels vanish beyond it); smoothing_length = support_radius / 2
    density_kernel : kernel of the density summation (paper eq. (7): poly6)
    eos : equation of state object (reference.equation_of_state)
    boundary : wall model (reference.boundaries) or None
    periodic_lengths : (d,) periods, 0 for bounded axes, m
    periodic_lower : (d,) lower corner of the periodic box, m
    """

    dim: int
    support_radius: float
    density_kernel: SmoothingKernel | None
    eos: object | None
    boundary: object | None = None
    periodic_lengths: np.ndarray | None = None
    periodic_lower: np.ndarray | None = None
    colour_kernel: SmoothingKernel | None = None
    density_form: str = "summation"
    density_diffusion: float = 0.0  # delta of Molteni & Colagrossi 2009 (continuity form; 0: none)
    density_diffusion_gravity: object | None = None  # g(t) (m/s^2): the hydrostatic correction (below); None: off
    builds: Counter = field(default_factory=Counter)  # what every context of this simulation built, by name

    @property
    def smoothing_length(self) -> float:
        """Monaghan's smoothing length h^ = support / 2 (used by CFL and artificial viscosity), m."""
        return 0.5 * self.support_radius


class StepContext:
    """Shared, lazily built quantities for one evaluation of the accelerations of ``state``."""

    def __init__(self, state: ParticleState, settings: SPHSettings):
        self.state = state
        self.settings = settings
        self.computed: list[str] = []
        self._gradients: dict[tuple, np.ndarray] = {}

    def mark(self, name: str) -> None:
        self.computed.append(name)
        self.settings.builds[name] += 1  # counted over the whole step, whoever asks (forces, time step, rates)

    # ---- shortcuts -------------------------------------------------------------------------------
    @property
    def density_kernel(self) -> SmoothingKernel:
        return self.settings.density_kernel

    @property
    def eos(self):
        return self.settings.eos

    @property
    def smoothing_length(self) -> float:
        return self.settings.smoothing_length

    # ---- shared quantities ------------------------------------------------------------------------
    def max_fluid_norm(self, vectors: np.ndarray) -> float:
        """max_i |vectors_i| over the fluid particles (0 without fluid), in the vectors' units; the
        time-step limits take |v|_max and |a|_max from it."""
        rows = vectors[self.state.fluid]
        return float(np.sqrt((rows**2).sum(axis=1)).max()) if len(rows) else 0.0

    @cached_property
    def max_fluid_speed(self) -> float:
        """|v|_max over the fluid, m/s (acoustic CFL limit)."""
        return self.max_fluid_norm(self.state.velocity)

    @cached_property
    def pairs(self) -> Pairs:
        """All directed neighbour pairs within the support radius (self excluded), except pairs of two
        wall particles, which no quantity uses (walls take no forces; their fields come from fluid)."""
        self.mark("pairs")
        s = self.settings
        st = self.state
        active = None if np.all(st.fluid) else st.fluid
        return find_pairs(st.position, s.support_radius, s.periodic_lengths, s.periodic_lower, active)

    @cached_property
    def fluid_pairs(self) -> Pairs:
        """The pairs (i, j) whose first particle i is fluid: the only ones forces need, since walls do
        not move under forces. Sums over them give zero rows for wall particles."""
        self.mark("fluid_pairs")
        pairs = self.pairs
        keep = self.state.fluid[pairs.i]
        if np.all(keep):
            return pairs
        return Pairs(pairs.i[keep], pairs.j[keep], pairs.r_ij[keep], pairs.distance[keep], pairs.n)

    def kernel_gradient(self, kernel: SmoothingKernel) -> np.ndarray:
        """grad_i W_ij of ``kernel`` on ``fluid_pairs``, (m, d) in 1/m^(d+1); built once per kernel."""
        key = (kernel.name, kernel.support_radius)
        if key not in self._gradients:
            self.mark(f"gradient:{kernel.name}")
            pairs = self.fluid_pairs
            self._gradients[key] = kernel.gradient(pairs.r_ij, pairs.distance)
        return self._gradients[key]

    @cached_property
    def summation_density(self) -> np.ndarray:
        """(n,) rho_i = sum_j m_j W(x_i - x_j, h) over every neighbour, self term included, kg/m^3 (paper
        eq. (7), Müller 2003 eq. 3): the density of the summation form, and the DFSPH solver's."""
        self.mark("summation_density")
        pairs, st = self.pairs, self.state
        w0 = float(self.density_kernel.value(np.zeros(1))[0])
        return pairs.sum(st.mass[pairs.j] * self.density_kernel.value(pairs.distance), self_values=st.mass * w0)

    def adopt(self, name: str, value) -> None:
        """Take ``value`` as this evaluation's lazily built quantity ``name`` (e.g. ``summation_density``),
        made by another pass over the same neighbours (a compiled solver's set-up pass sums the density
        with its factors), so it is not built a second time; a quantity already built stays."""
        if not isinstance(getattr(type(self), name, None), cached_property):
            raise AttributeError(f"{type(self).__name__}.{name} is not a lazily built quantity")
        self.__dict__.setdefault(name, value)

    @cached_property
    def _density_pressure(self) -> tuple[np.ndarray, np.ndarray]:
        self.mark("density")
        st = self.state
        if self.settings.density_form == "continuity":
            rho = st.density.copy()  # integrated in time from density_rate
        else:
            rho = self.summation_density.copy()
        p = self.eos.pressure(rho)
        if self.settings.boundary is not None and not np.all(st.fluid):
            rho, p = self.settings.boundary.wall_pressure_density(self, rho, p)
        return rho, p

    @cached_property
    def density_rate(self) -> np.ndarray:
        """Continuity equation (Monaghan 1992 eq. 2.8; equations.md §2.1 alternative), kg/m^3/s:
        d rho_i/dt = sum_j m_j (v_i - v_j) . grad_i W(x_i - x_j, h); walls enter with their velocity.
        Zero on wall particles (their density comes from the boundary model)."""
        self.mark("density_rate")
        pairs = self.fluid_pairs
        v, m = self.state.velocity, self.state.mass
        grad = self.kernel_gradient(self.density_kernel)
        rate = pairs.sum(m[pairs.j] * np.einsum("ij,ij->i", v[pairs.i] - v[pairs.j], grad))
        if self.settings.density_diffusion > 0.0:
            rate = rate + self.density_diffusion_rate
        return rate

    @property
    def density_diffusion_rate(self) -> np.ndarray:
        """Density diffusion of delta-SPH (Molteni & Colagrossi 2009, eq. 7), kg/m^3/s, added to the
        continuity rate when ``settings.density_diffusion`` = delta > 0:
            D_i = 2 delta h c sum_j V_j (rho_j - rho_i - rho^H_ji) (-x_ij . grad_i W_ij) / (|x_ij|^2 + eta^2),
        over fluid neighbours j (walls take no part), h = support / 2 the smoothing length, c the sound
        speed, V_j = m_j / rho_j, eta = 0.1 h (their regularisation). It damps the density (pressure)
        noise of weakly compressible SPH. The plain form (rho^H_ji = 0) also diffuses a hydrostatic
        density gradient, which no long rest survives; with ``settings.density_diffusion_gravity`` (g at
        the step's time, m/s^2, a callable of t: the gravity effect's ramp included) it diffuses only the departure from hydrostatics (Fourtakas, Dominguez, Vacondio & Rogers 2019,
        Comput. Fluids 190:346-361, their density diffusion term): rho^H_ji = rho^H_j - rho^H_i = rho0 g . (x_j - x_i) / c^2, the hydrostatic density
        difference of the linearised equation of state (d rho = dp / c^2, dp = rho0 g . dx; its
        second-order term, of relative size g |x_ij| / c^2 < 1e-3 here, is left out)."""
        pairs = self.fluid_pairs
        st = self.state
        fluid_j = st.fluid[pairs.j]
        h = self.settings.smoothing_length
        c = float(self.eos.sound_speed)
        grad = self.kernel_gradient(self.density_kernel)
        rho = st.density
        i, j = pairs.i[fluid_j], pairs.j[fluid_j]
        xg = -np.einsum("ij,ij->i", pairs.r_ij[fluid_j], grad[fluid_j])  # -x_ij . grad_i W_ij >= 0
        difference = rho[j] - rho[i]
        gravity = self.settings.density_diffusion_gravity
        if gravity is not None:  # x_j - x_i = -r_ij
            difference = difference + pairs.r_ij[fluid_j] @ (self.eos.rest_density * gravity(st.time) / c**2)
        term = st.mass[j] / rho[j] * difference * xg / (pairs.distance[fluid_j] ** 2 + (0.1 * h) ** 2)
        return 2.0 * self.settings.density_diffusion * h * c * np.bincount(i, weights=term, minlength=st.n)

    @property
    def density(self) -> np.ndarray:
        """(n,) density, kg/m^3: summation for fluid, boundary model for walls."""
        return self._density_pressure[0]

    @property
    def pressure(self) -> np.ndarray:
        """(n,) pressure from the EOS (fluid) and the boundary model (walls), Pa."""
        return self._density_pressure[1]

    @cached_property
    def viscous_velocity(self) -> np.ndarray:
        """(n, d) velocity used by viscous terms; walls get the boundary model's no-slip velocity."""
        self.mark("viscous_velocity")
        if self.settings.boundary is None or np.all(self.state.fluid):
            return self.state.velocity
        return self.settings.boundary.viscous_velocity(self)

    @cached_property
    def colour_field(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Müller 2003 §3.3 colour field over fluid particles with the poly6 kernel.

        Returns (c, n, laplacian): c_i = sum_j V_j W_ij (self included), n_i = sum_j V_j grad W_ij
        (points into the fluid), laplacian_i = sum_j V_j lap W_ij (self included). Units 1, 1/m, 1/m^2.
        """
        self.mark("colour_field")
        st = self.state
        pairs = self.pairs
        kernel = self.settings.colour_kernel
        fluid_j = st.fluid[pairs.j]
        volume = st.mass / self.density
        Vj = np.where(fluid_j, volume[pairs.j], 0.0)
        self_volume = np.where(st.fluid, volume, 0.0)
        zero = np.zeros(1)
        c = pairs.sum(Vj * kernel.value(pairs.distance), self_volume * kernel.value(zero)[0])
        normal = pairs.sum(Vj[:, None] * kernel.gradient(pairs.r_ij, pairs.distance))
        lap = pairs.sum(Vj * kernel.laplacian(pairs.distance), self_volume * kernel.laplacian(zero)[0])
        return c, normal, lap

    def prepare_neighbours(self) -> None:
        """Build this evaluation's neighbour structure now (a stepper times it as its own phase)."""
        self.pairs  # noqa: B018 (a cached property: built once per evaluation)
