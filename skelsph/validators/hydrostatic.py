"""Validator: Fluid at rest in a walled tank against the exact hydrostatic column of its equation of state."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from reference import observables
from reference.params import Param, non_negative, positive
from skelsph.schema import CaseError
from skelsph import analytic
from skelsph.output import load_state
from skelsph.plotting import load_run, pyplot

from .base import Validator, figure_for, register, wall_metrics


def column_density(case_data: dict, eos):
    """rho(p) of the exact column: the case's equation of state, or rho0 for an incompressible solver
    (a stepper that solves for the pressure, reference.steppers: p = rho0 g (H - y) exactly)."""
    from reference.steppers import STEPPERS

    if STEPPERS[(case_data.get("pressure_solver") or {}).get("type", "weakly_compressible")].incompressible:
        return lambda p: np.full_like(np.asarray(p, dtype=np.float64), eos.rest_density)
    return eos.density


def interpolate_fluid(state, values: np.ndarray, kernel) -> np.ndarray:
    """The SPH interpolant of a fluid quantity at each fluid particle, Shepard-normalised over the fluid
    (sum_j V_j f_j W_ij / sum_j V_j W_ij, V_j = m_j / rho_j, j = i included): exact for a constant field."""
    from scipy.spatial import cKDTree

    x = state.position[state.fluid]
    volume = state.mass[state.fluid] / state.density[state.fluid]
    pairs = cKDTree(x).query_pairs(kernel.support_radius, output_type="ndarray")
    n = len(x)
    i = np.concatenate([pairs[:, 0], pairs[:, 1], np.arange(n)])
    j = np.concatenate([pairs[:, 1], pairs[:, 0], np.arange(n)])
    w = volume[j] * kernel.value(np.linalg.norm(x[i] - x[j], axis=1))
    return np.bincount(i, w * values[j], n) / np.bincount(i, w, n)


@register
class HydrostaticExact(Validator):
    """Fluid at rest in a walled tank: dp/dy = -rho(p) g, whose exact solution for the case's equation of
    state holding the mass rho0 H per unit floor area (H the fill height) is
    analytic.hydrostatic_pressure_compressible; for the ideal-gas EOS p = k (rho - rho0),
    p(y) = rho0 k ((1 + g H / k) exp(-g y / k) - 1), within rho0 g H (g H / 2k) of rho0 g (H - y).
    With the incompressible solver (pressure_solver.type = 'dfsph') the exact column is rho0 g (H - y).

    Metrics (all pressures relative to rho0 g H, evaluated on the final state; speed over the
    observations after ``settle_time``):
      pressure_l1           mean |p - p_exact| over fluid particles
      pressure_linf_interior max |p - p_exact| over fluid more than 2 support radii below the surface
      bottom_pressure_error |mean p - mean p_exact| over the fluid layer within dx of the floor
      max_speed             max |v| / sqrt(g H)
      wall_crossings        fluid particles ever found beyond a wall
      pressure_l1_interpolated, pressure_linf_interior_interpolated (reported, not gated): the same errors
                            of the pressure's SPH interpolant over the fluid, sum_j V_j p_j W_ij / sum_j V_j W_ij
                            (the density kernel, V_j = m_j / rho_j). The particle values are what the gates
                            judge; the interpolant shows how much of their error is a mode the SPH gradient
                            cannot see. An incompressible solver's pressure is a Lagrange multiplier, and
                            the checkerboard kappa_i = (-1)^(i+j) of a lattice has sum_j grad W_ij
                            sin(k . x_ij) = 0 at k = pi / dx: it exerts no force and changes no density, so
                            no density tolerance removes it; reference.steppers.dfsph's source filter keeps the
                            solve from building it (see hydrostatic_column_2d_dfsph.toml).
    """

    name = "hydrostatic_exact"
    parameters = {
        "fill_height": Param("float", unit="m", doc="H: initial height of the fluid column", check=positive),
        "settle_time": Param("float", 0.0, "s", "observations after this time count for max_speed", check=non_negative),
        "gravity": Param("float", 0.0, "m/s^2", "|g| of the exact solution, stated apart from the gravity effect "
                         "so a wrong g in the effect is caught (0: the effect's)", check=non_negative),
    }
    metrics = ("pressure_l1", "pressure_linf_interior", "bottom_pressure_error", "max_speed", "wall_crossings",
               "wall_penetrations", "pressure_l1_interpolated", "pressure_linf_interior_interpolated")

    def observe(self, sim):
        return {"t": sim.state.time, "max_speed": observables.max_speed(sim.state),
                "kinetic_energy": observables.kinetic_energy(sim.state)}

    def __init__(self, params, case):
        super().__init__(params, case)
        b = case["boundary"]
        if b is None:
            raise CaseError(case.file, "boundary", "<missing>", "hydrostatic_exact needs a walled container")
        self.up = case.dim - 1
        self.floor = b["container_lower"][self.up]
        self.H = params["fill_height"]
        dx, factor = case.spacing, case["sph"]["support_factor"]
        if 0.5 * dx >= self.H - 2.0 * factor * dx:  # the lowest row sits 0.5 dx above the floor
            raise CaseError(case.file, "sph.spacing", dx,
                            f"no fluid lies more than 2 support radii ({2.0 * factor * dx:.4g} m) below the surface "
                            f"of the {self.H:g} m column, where pressure_linf_interior is measured: use a spacing "
                            f"below {self.H / (2.0 * factor + 0.5):.4g} m")

    def errors(self, state, eos, g, support, kernel=None):
        """Pressure errors of ``state`` relative to rho0 g H (pure function of the state), against the exact
        column of the case's equation of state ``eos`` (analytic.hydrostatic_pressure_compressible); with
        ``kernel`` (a reference.smoothing_kernels kernel) also those of the pressure's interpolant."""
        y = state.position[state.fluid, self.up] - self.floor
        p = state.pressure[state.fluid]
        rho0 = eos.rest_density
        scale = rho0 * g * self.H
        exact = analytic.hydrostatic_pressure_compressible(y, self.H, rho0, g, column_density(self.case.data, eos))
        err = np.abs(p - exact) / scale
        interior = y < self.H - 2.0 * support
        bottom = y < self.case.spacing
        out = {
            "pressure_l1": float(err.mean()),
            "pressure_linf_interior": float(err[interior].max()),
            "bottom_pressure_error": float(abs(p[bottom].mean() - exact[bottom].mean()) / scale),
        }
        if kernel is not None:
            smooth = np.abs(interpolate_fluid(state, p, kernel) - exact) / scale
            out["pressure_l1_interpolated"] = float(smooth.mean())
            out["pressure_linf_interior_interpolated"] = float(smooth[interior].max())
        return out

    def evaluate(self, sim, history, companions):
        g = self.params["gravity"] or float(np.linalg.norm(sim.effect("gravity").g))
        out = self.errors(sim.state, sim.settings.eos, g, sim.settings.support_radius, sim.settings.density_kernel)
        settled = [h["max_speed"] for h in history if h["t"] >= self.params["settle_time"]]
        out["max_speed"] = float(max(settled) / math.sqrt(g * self.H)) if settled else math.nan
        out.update(wall_metrics(sim))
        return out


@figure_for("hydrostatic_exact")
def hydrostatic_figure(runs: list[Path], out: Path) -> Path:
    plt = pyplot()
    fig, axes = plt.subplots(1, len(runs), figsize=(5.2 * len(runs), 4.6), squeeze=False)
    for ax, run in zip(axes[0], runs):
        metrics, case = load_run(run)
        st = load_state(run / "state.npz")
        up = case["case"]["dimension"] - 1
        H = case["validation"]["fill_height"]
        g = abs(next(e for e in case["effects"] if e["type"] == "gravity")["acceleration"][up])
        rho0 = case["fluid"]["rest_density"]
        floor = case["boundary"]["container_lower"][up]
        y = st.position[st.fluid, up] - floor
        p = st.pressure[st.fluid]
        ax.plot(p / (rho0 * g * H), (H - y) / H, ".", ms=2.5, alpha=0.6, label="SPH fluid particles")
        from reference.equation_of_state import EQUATIONS_OF_STATE

        eos_params = dict(case["fluid"]["eos"])
        eos = EQUATIONS_OF_STATE[eos_params.pop("type")](rest_density=rho0, **eos_params)
        yy = np.linspace(0.0, H, 200)
        exact = analytic.hydrostatic_pressure_compressible(yy, H, rho0, g, column_density(case, eos))
        ax.plot(exact / (rho0 * g * H), (H - yy) / H, "k-", lw=1.5, label="exact column of the case's EOS")
        ax.plot((H - yy) / H, (H - yy) / H, "k:", lw=1.0, label=r"incompressible $\rho_0 g (H - y)$")
        ax.invert_yaxis()
        l1 = metrics["metrics"]["pressure_l1"]["value"]
        ax.set_title(f"{metrics['case']} ({metrics['tier']}, n={metrics['n_fluid']}), final state t = {st.time:.2f} s\n"
                     f"L1 error {100 * l1:.2f} % of $\\rho_0 g H$ (at t = {st.time:.2f} s)", fontsize=10)
        ax.set_xlabel(r"pressure / $\rho_0 g H$")
        ax.set_ylabel("depth (H - y) / H")
        ax.legend(loc="lower left", fontsize=9)
    fig.tight_layout()
    path = out / "hydrostatic_pressure.png"
    fig.savefig(path)
    plt.close(fig)
    return path
