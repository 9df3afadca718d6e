"""Grid (Eulerian) solutions of the comparison cases with py-pde, used as a library.

The SPH comparison cases (group "eulerian") are judged against exact solutions; py-pde solves the same
equations on grids so a reader sees both methods' errors side by side:

* channel flow (Morris, Fox & Zhu 1997): du/dt = nu d^2u/dy^2 + F on y in [0, L], u = 0 at y = 0 and
  u = 0 (Poiseuille) or u = V0 (Couette) at y = L; cell-centred grid, Dirichlet walls, explicit Euler
  at dt = 0.2 dy^2 / nu (py-pde's EulerSolver);
* diffusion: dT/dt = D lap T on a periodic square (py-pde's DiffusionPDE, Runge-Kutta);
* advection: dc/dt = -div(u c) with a prescribed velocity u(x, y, t) (py-pde's PDE class with the
  flow written as an expression; its central-difference operators and Runge-Kutta stepping).

Each function returns the fields at the requested times with the times py-pde actually reached (its
tracker stops on a step boundary; the fixed step is chosen to divide the end time), and the wall time of
the solve. py-pde compiles each equation for each grid with numba on first use (10-50 s here, more than
most solves), so ``_solve`` builds the stepper and runs one step first, then times the full solve: the
seconds returned are the stepping alone, the compilation is in ``compile_seconds`` (by cell count).
Channel flow uses py-pde's explicit Euler, diffusion and advection its Runge-Kutta 5(4), at fixed steps.
``backend`` is py-pde's: "auto" (numba where it can), "numba", or "numpy" (no compilation, slower steps;
the same operators, results equal to round-off: what the tests use on small grids).
"""

from __future__ import annotations

import math
import time
import warnings

import numpy as np


compile_seconds: dict[int, float] = {}


def _pde():
    import pde

    return pde


def _step(dt_max: float, t_end: float) -> float:
    """The largest step <= dt_max that divides t_end."""
    return t_end / math.ceil(t_end / dt_max - 1e-9)


def _solve(eq, field, t_end: float, dt: float, solver: str, times: list[float], backend: str = "auto"):
    """Build py-pde's fixed-step stepper (EulerSolver or RungeKuttaSolver) and run it once for one step on
    a copy, so numba compiles (timed into ``compile_seconds``); then advance ``field`` through ``times``
    and time only that. Returns ([(t, data)], seconds)."""
    pde = _pde()
    cls = {"euler": pde.EulerSolver, "runge-kutta": pde.RungeKuttaSolver}[solver]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        t0 = time.perf_counter()
        stepper = cls(eq, backend=backend, adaptive=False).make_stepper(field, dt=dt)
        stepper(field.copy(), 0.0, dt)
        compile_seconds[field.grid.num_cells] = time.perf_counter() - t0
        state = field.copy()
        t, out = 0.0, []
        t0 = time.perf_counter()
        for target in sorted(times):
            if target > t + 0.5 * dt:
                t = stepper(state, t, target)
            out.append((float(t), state.data.copy()))
        seconds = time.perf_counter() - t0
    return out, seconds


def channel_flow(kind: str, L: float, nu: float, F: float, V0: float, times: list[float], cells: int,
                 backend: str = "auto"):
    """(y, [(t, u)], seconds) for kind 'poiseuille' or 'couette' on ``cells`` cells."""
    pde = _pde()
    grid = pde.CartesianGrid([[0.0, L]], [cells])
    u = pde.ScalarField(grid, 0.0)
    bc = {"value": 0.0} if kind == "poiseuille" else [{"value": 0.0}, {"value": V0}]
    eq = pde.PDE({"u": f"{nu!r} * laplace(u) + {F!r}"}, bc=bc)
    dy = L / cells
    fields, seconds = _solve(eq, u, max(times), _step(0.2 * dy * dy / nu, max(times)), "euler", times, backend)
    return grid.axes_coords[0], fields, seconds


def diffusion(D: float, length: float, initial, times: list[float], cells: int, backend: str = "auto"):
    """(x, y, [(t, T)], seconds) for dT/dt = D lap T on the periodic square [0, length)^2.
    ``initial(x, y)`` gives T at t = 0 on cell centres."""
    pde = _pde()
    grid = pde.CartesianGrid([[0.0, length], [0.0, length]], [cells, cells], periodic=True)
    x, y = np.meshgrid(*grid.axes_coords, indexing="ij")
    field = pde.ScalarField(grid, initial(x, y))
    eq = pde.DiffusionPDE(diffusivity=D)
    dx = length / cells
    fields, seconds = _solve(eq, field, max(times), _step(0.1 * dx * dx / D, max(times)), "runge-kutta", times, backend)
    return x, y, fields, seconds


def advection(velocity_x: str, velocity_y: str, length: float, initial, times: list[float], cells: int,
              cfl: float = 0.25, u_max: float = 1.0, backend: str = "auto"):
    """(x, y, [(t, c)], seconds) for dc/dt = -div(u c), u given as py-pde expressions in x, y and t, on
    the periodic square [0, length)^2, at each of ``times``."""
    pde = _pde()
    grid = pde.CartesianGrid([[0.0, length], [0.0, length]], [cells, cells], periodic=True)
    x, y = np.meshgrid(*grid.axes_coords, indexing="ij")
    field = pde.ScalarField(grid, initial(x, y))
    rhs = f"-d_dx(({velocity_x}) * c) - d_dy(({velocity_y}) * c)"
    eq = pde.PDE({"c": rhs})
    dx = length / cells
    t_end = max(times)
    fields, seconds = _solve(eq, field, t_end, _step(cfl * dx / u_max, t_end), "runge-kutta", times, backend)
    return x, y, fields, seconds


def transported_exact(velocity, initial, x: np.ndarray, y: np.ndarray, t: float, dt: float):
    """The exact transported field c(x, t) = c0(X(0)) of a divergence-free flow: each point is traced
    back along dX/ds = u(X, s) from s = t to 0 by classical RK4 (``velocity(points, s)``, step <= dt)."""
    p = np.stack([x.ravel(), y.ravel()], 1)
    n = max(1, math.ceil(t / dt - 1e-9))
    h = -t / n
    s = t
    for _ in range(n):
        k1 = velocity(p, s)
        k2 = velocity(p + 0.5 * h * k1, s + 0.5 * h)
        k3 = velocity(p + 0.5 * h * k2, s + 0.5 * h)
        k4 = velocity(p + h * k3, s + h)
        p = p + h / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
        s += h
    return initial(p[:, 0], p[:, 1]).reshape(x.shape)


def observed_order(sizes, errors) -> float:
    """Least-squares slope of log(error) against log(size): the observed convergence order."""
    sizes, errors = np.asarray(sizes, float), np.asarray(errors, float)
    ok = errors > 0
    if ok.sum() < 2:
        return float("nan")
    return float(-np.polyfit(np.log(sizes[ok]), np.log(errors[ok]), 1)[0])
