"""The Simulation: a particle state, its settings, effects, constraints and integrator, and one step.

    dt    = stepper.step(sim, t_limit)   # reference.steppers: accelerations, time step, kick, drift
    penetrations |= fluid beyond a wall  # what the walls let through, before any constraint acts
    state <- constraints(state)          # wall collision (optional), domain box
    crossings |= fluid beyond a wall     # what remains beyond it (0 by construction with wall collision)

The Simulation knows nothing of case files, runs or validation: the suite (``skelsph.build``) makes
one from a case, and the run loop (``skelsph.run``) drives it. Its complete mutable state (particle
arrays, time, counters, the integrator's cache and each effect's and constraint's own state) is
``state_dict()``; ``load_state_dict()`` puts it back into a freshly built Simulation, so checkpoints
are explicit arrays, not a pickle of the object graph.
"""

from __future__ import annotations

import math
from collections.abc import MutableMapping
from dataclasses import dataclass
from time import perf_counter

import numpy as np

from .context import SPHSettings, StepContext
from .integrate import rebuild_leapfrog_cache
from .observables import wall_crossings
from .state import ParticleState


@dataclass
class SimulationInfo:
    """What an effect may need to know when it is built: dimension, rest density (kg/m^3), support
    radius (m), initial particle spacing (m), the name of the density kernel (its lattice sum sets the
    particle mass, m = rho0 / sum_j W_ij on the lattice) and ``fit_cache``: a mapping in which the
    skeletal control memoises each keyframe's skeleton and RBF fit (a pure function of its key), given by
    whoever builds the simulation (None: the control's own per-process memo)."""

    dim: int
    rest_density: float
    support_radius: float
    spacing: float
    density_kernel: str = "wendland_c2"
    fit_cache: MutableMapping | None = None


class SimulationStats:
    """Counters that prove which shared quantities were built (tests read them). ``builds`` is the
    settings' count of every context's builds, so a search made anywhere in a step is counted."""

    def __init__(self, builds=None):
        self.builds = builds if builds is not None else {}
        self.force_evaluations = 0
        self.limit = ""  # the limit that governed the last step
        self.dt_chosen = 0.0  # the last step the time-step rule chose (before landing on the end time), s
        self.limit_counts: dict[str, int] = {}  # steps governed by each limit
        self.smallest_dt = math.inf  # smallest chosen step, s
        self.step_seconds = 0.0  # wall seconds inside step(), s
        self.effect_seconds: dict[str, float] = {}  # wall seconds in each effect's acceleration and time-step limit, s

    @property
    def neighbour_searches(self) -> int:
        return self.builds.get("pairs", 0)

    @property
    def colour_field_builds(self) -> int:
        return self.builds.get("colour_field", 0)

    def record(self, ctx):
        self.force_evaluations += 1

    _SCALARS = ("force_evaluations", "limit", "dt_chosen", "smallest_dt", "step_seconds")  # with the tables below

    def state_dict(self) -> dict:
        return {**{k: getattr(self, k) for k in self._SCALARS}, "limit_counts": dict(self.limit_counts),
                "effect_seconds": dict(self.effect_seconds), "builds": dict(self.builds)}

    def load_state_dict(self, d: dict) -> None:
        for k in self._SCALARS:
            if k in d:  # a checkpoint of an older version may lack one
                setattr(self, k, d[k])
        self.limit_counts = dict(d["limit_counts"])
        self.effect_seconds = dict(d.get("effect_seconds", {}))
        self.builds.clear()
        self.builds.update(d.get("builds", {}))


class BodyAcceleration:
    """g f(t) of the gravity effect (zero without one), m/s^2: the wall boundary extrapolates pressure
    with it (Adami et al. 2012, eq. 27)."""

    def __init__(self, gravity, dim: int):
        self.gravity, self.dim = gravity, dim

    def __call__(self, time: float) -> np.ndarray:
        if self.gravity is None:
            return np.zeros(self.dim)
        return self.gravity.g * self.gravity.factor(time)


_STATE_ARRAYS = ("position", "velocity", "mass", "kind", "density", "pressure", "scalar")


class Simulation:
    """Everything needed to advance a particle system: state, settings, effects, constraints, integrator.

    time_settings: the time-step rule's settings (step, dt, cfl_number, viscous_number, force_number,
    max_dt; reference.timestep). spacing: initial particle spacing, m. walls: (container_lower,
    container_upper, walled sides[, obstacle boxes]) or None; fluid found beyond a walled side or inside
    an obstacle is recorded in ``crossed``.
    context_class: the StepContext a variant compiles parts of; implementations: which code runs each effect.
    stepper: how one step advances (reference.steppers: the weakly compressible integrators or DFSPH);
    ``pressure_solver`` is the stepper when it solves for the pressure, else None.
    """

    def __init__(self, state: ParticleState, settings: SPHSettings, effects, constraints, time_settings: dict,
                 stepper, spacing: float, walls=None, context_class=StepContext,
                 implementations: dict | None = None, variant: str = "reference"):
        self.state = state
        self.settings = settings
        self.effects = effects
        self.constraints = constraints
        self.time_settings = time_settings
        self.stepper = stepper
        self.pressure_solver = stepper if stepper.incompressible else None
        self.spacing = spacing
        self.context_class = context_class
        self.implementations = implementations or {e.name: "reference" for e in effects}
        self.variant = variant
        self.previous_acceleration = None  # leapfrog's a^n (and the context it came from)
        self.previous_context = None
        self.previous_evaluation = None  # (velocity, density) the previous evaluation saw
        self.stats = SimulationStats(settings.builds)
        self.n_steps = 0
        self.crossed = np.zeros(state.n, dtype=bool)  # fluid ever found beyond a wall after the constraints
        self.penetrated = np.zeros(state.n, dtype=bool)  # ... before them
        self._walls = walls

    def effect(self, name: str):
        """The declared effect of that name (its case-file type), or None."""
        return next((e for e in self.effects if e.name == name), None)

    def step(self, t_limit: float) -> float:
        """One step, never past ``t_limit`` (s); returns the step taken (s)."""
        t0 = perf_counter()
        dt = self.stepper.step(self, t_limit)
        st = self.stats
        st.limit_counts[st.limit] = st.limit_counts.get(st.limit, 0) + 1
        st.smallest_dt = min(st.smallest_dt, st.dt_chosen)
        if self._walls is not None:
            self.penetrated |= self._through_walls()
        for c in self.constraints:
            c.apply(self.state)
        if self._walls is not None:
            self.crossed |= self._through_walls()
        self.n_steps += 1
        self.stats.step_seconds += perf_counter() - t0
        return dt

    def _through_walls(self) -> np.ndarray:
        lower, upper, sides, *rest = self._walls
        return wall_crossings(self.state, lower, upper, sides, margin=0.5 * self.spacing,
                              obstacles=rest[0] if rest else ())

    @property
    def n_wall_crossings(self) -> int:
        return int(self.crossed.sum())

    @property
    def n_wall_penetrations(self) -> int:
        return int(self.penetrated.sum())

    @property
    def n_wall_contacts(self) -> int:
        return sum(c.n_contacts for c in self.constraints)

    @property
    def n_left_domain(self) -> int:
        return sum(c.n_left for c in self.constraints)

    # -- explicit state, for checkpoints ---------------------------------------------------------------
    def state_dict(self) -> dict:
        """Every array and counter that the next steps depend on (numpy arrays, numbers, dicts)."""
        st = self.state
        d = {f"state.{k}": getattr(st, k).copy() for k in _STATE_ARRAYS}
        d.update({"state.time": st.time, "n_steps": self.n_steps, "crossed": self.crossed.copy(),
                  "penetrated": self.penetrated.copy(),
                  "stats": self.stats.state_dict()})
        if self.previous_acceleration is not None:  # leapfrog: a^n and what its evaluation saw
            d["previous_acceleration"] = self.previous_acceleration.copy()
            d["previous_evaluation"] = tuple(a.copy() for a in self.previous_evaluation)
        d["effects"] = {e.name: e.state_dict() for e in self.effects}
        d["constraints"] = [c.state_dict() for c in self.constraints]
        if self.pressure_solver is not None:
            d["pressure_solver"] = self.pressure_solver.state_dict()
        return d

    def load_state_dict(self, d: dict) -> None:
        """Put back what ``state_dict`` saved into a Simulation built from the same case."""
        st = self.state

        def put_back():
            for k in _STATE_ARRAYS:
                setattr(st, k, np.array(d[f"state.{k}"]))

        put_back()
        st.time = d["state.time"]
        self.n_steps = d["n_steps"]
        self.crossed = np.array(d["crossed"])
        self.penetrated = np.array(d["penetrated"])
        for e in self.effects:
            e.load_state_dict(d["effects"].get(e.name, {}))
        for c, cd in zip(self.constraints, d["constraints"]):
            c.load_state_dict(cd)
        if self.pressure_solver is not None:
            self.pressure_solver.load_state_dict(d["pressure_solver"])
        if "previous_acceleration" in d:  # leapfrog: a^n and its context, rebuilt as the step left them
            self.previous_evaluation = tuple(np.array(a) for a in d["previous_evaluation"])
            rebuild_leapfrog_cache(self)
            self.previous_acceleration = np.array(d["previous_acceleration"])
            put_back()
        self.stats.load_state_dict(d["stats"])
