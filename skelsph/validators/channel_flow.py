"""Validator: Transient plane Poiseuille or Couette flow (Morris, Fox & Zhu 1997) against the series solution,"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from reference.params import Param, positive

from skelsph.schema import CaseError
from skelsph import analytic
from skelsph.plotting import load_run, pyplot

from .base import GridSolution, Validator, figure_for, register, wall_metrics


TIME_LABELS = ("early", "mid", "steady")

@register
class ChannelFlowSeries(Validator):
    """Transient plane Poiseuille or Couette flow (Morris, Fox & Zhu 1997) against the series solution,
    with py-pde's grid solution of du/dt = nu d^2u/dy^2 + F beside it (skelsph.eulerian).

    The SPH profile is the mean u_x of each particle row (bins of one spacing across the channel), compared
    with the series at the observation's own time; u_ref = F L^2 / (8 nu) (Poiseuille) or V0 (Couette).
    At the ``times`` (nu t / L^2 = 0.0225, 0.1125, >= 1: labels early, mid, steady):
      rms_error_<label>, max_error_<label>            SPH: RMS and max |u - u_series| / u_ref
      grid_rms_error_<label>, grid_max_error_<label>  py-pde on the finest of ``grid_cells``
      grid_order                                      observed order of py-pde's steady RMS error over grid_cells
      grid_wall_seconds                               py-pde solve time on the finest grid (numba
                                                      compilation apart: compile_seconds in the grid table)
    """

    name = "channel_flow_series"
    requires = ("pde",)  # its py-pde grid solution (skelsph.eulerian)
    parameters = {
        "flow": Param("str", doc="poiseuille or couette", choices=("poiseuille", "couette")),
        "channel_width": Param("float", unit="m", doc="L: walls at y = lower, lower + L", check=positive),
        "wall_y": Param("float", 0.0, "m", "y of the lower wall"),
        "kinematic_viscosity": Param("float", unit="m^2/s", check=positive),
        "body_force": Param("float", 0.0, "m/s^2", "F along x (Poiseuille)"),
        "wall_speed": Param("float", 0.0, "m/s", "V0 of the upper wall (Couette)"),
        "times": Param("floats", doc="three comparison times (s): early, mid, steady"),
        "grid_cells": Param("floats", [16.0, 32.0, 64.0], doc="py-pde grid sizes across the channel ([]: no grid "
                            "solution; its gated metrics then fail as missing)"),
        "grid_backend": Param("str", "auto", doc="py-pde's backend (auto: numba, which compiles each grid's "
                              "stepper, 10-50 s; numpy: no compilation, slower steps)", choices=("auto", "numba", "numpy")),
    }
    metrics = tuple(f"{p}_{label}" for p in ("rms_error", "max_error", "grid_rms_error", "grid_max_error")
                    for label in TIME_LABELS) + ("grid_order", "grid_wall_seconds", "wall_crossings", "wall_penetrations")

    def __init__(self, params, case):
        super().__init__(params, case)
        if len(params["times"]) != 3:
            raise CaseError(case.file, "validation.times", params["times"], "give three times: early, mid, steady")

    @property
    def u_ref(self) -> float:
        p = self.params
        if p["flow"] == "poiseuille":
            return p["body_force"] * p["channel_width"] ** 2 / (8.0 * p["kinematic_viscosity"])
        return p["wall_speed"]

    def exact(self, y, t):
        p = self.params
        y = np.asarray(y) - p["wall_y"]
        if p["flow"] == "poiseuille":
            return analytic.poiseuille_series(y, t, p["channel_width"], p["kinematic_viscosity"], p["body_force"])
        return analytic.couette_series(y, t, p["channel_width"], p["kinematic_viscosity"], p["wall_speed"])

    def profile(self, state, spacing):
        f = state.fluid
        y, u = state.position[f, 1], state.velocity[f, 0]
        rows = np.floor((y - self.params["wall_y"]) / spacing).astype(int)
        order = np.unique(rows)
        ym = np.array([y[rows == r].mean() for r in order])
        um = np.array([u[rows == r].mean() for r in order])
        return ym, um

    def observe(self, sim):
        y, u = self.profile(sim.state, sim.spacing)
        return {"t": sim.state.time, "y": y.tolist(), "u": u.tolist()}

    def errors(self, y, u, t):
        e = np.abs(np.asarray(u) - self.exact(y, t)) / self.u_ref
        return float(np.sqrt(np.mean(e**2))), float(e.max())

    def companions(self, sim):
        """py-pde's solution on each of ``grid_cells``."""
        p = self.params
        return {f"grid_{int(n)}": GridSolution("channel_flow", {
            "kind": p["flow"], "L": p["channel_width"], "nu": p["kinematic_viscosity"], "F": p["body_force"],
            "V0": p["wall_speed"], "times": p["times"], "cells": int(n), "backend": p["grid_backend"]}) for n in p["grid_cells"]}

    def evaluate(self, sim, history, companions):
        p = self.params
        out = {}
        t_obs = np.array([h["t"] for h in history])
        for label, target in zip(TIME_LABELS, p["times"]):
            k = int(np.argmin(np.abs(t_obs - target)))
            h = history[k]
            out[f"rms_error_{label}"], out[f"max_error_{label}"] = self.errors(h["y"], h["u"], h["t"])
        out.update(wall_metrics(sim))
        cells = [int(c) for c in p["grid_cells"]]
        self.extra = {"grid": []}
        if cells:
            out.update(self._grid_metrics(cells, companions))
        return out

    def _grid_metrics(self, cells, companions) -> dict:
        """py-pde's errors against the series on each grid, the finest grid's as the grid metrics, and
        the observed order of the steady RMS error over the grids."""
        from skelsph import eulerian

        p = self.params
        out, steady_rms, table = {}, [], []
        for n in cells:
            y, fields, seconds = companions[f"grid_{n}"]
            errs = [self.errors(y + p["wall_y"], u, t) for t, u in fields]
            steady_rms.append(errs[-1][0])
            table.append({"cells": n, "wall_seconds": seconds, "compile_seconds": eulerian.compile_seconds.get(n),
                          "times": [t for t, _ in fields],
                          "errors": {**{f"rms_error_{lab}": e[0] for lab, e in zip(TIME_LABELS, errs)},
                                     **{f"max_error_{lab}": e[1] for lab, e in zip(TIME_LABELS, errs)}}})
        for label, (rms, mx) in zip(TIME_LABELS, errs):  # the finest grid (the last one solved)
            out[f"grid_rms_error_{label}"], out[f"grid_max_error_{label}"] = rms, mx
        out["grid_order"] = eulerian.observed_order(cells, steady_rms) if len(cells) > 1 else None
        out["grid_wall_seconds"] = seconds
        self.extra = {"grid": table, "grid_y": (y + p["wall_y"]).tolist(),
                      "grid_profiles": [(t, u.tolist()) for t, u in fields]}
        return out


@figure_for("channel_flow_series")
def channel_flow_figure(runs: list[Path], out: Path) -> Path:
    """Per channel-flow run: SPH row means, the series and py-pde's finest grid at the three comparison
    times; below, each method's RMS error at every grid size and the SPH one."""
    plt = pyplot()
    from skelsph import analytic

    fig, axes = plt.subplots(2, len(runs), figsize=(5.2 * len(runs), 8.0), squeeze=False)
    for col, run in enumerate(runs):
        metrics, case = load_run(run)
        v = case["validation"]
        obs = json.loads((run / "observations.json").read_text())
        info = metrics["validator_info"]
        L, nu = v["channel_width"], v["kinematic_viscosity"]
        wall = v.get("wall_y", 0.0)
        if v["flow"] == "poiseuille":
            u_ref = v["body_force"] * L**2 / (8 * nu)
            series = lambda y, t: analytic.poiseuille_series(y - wall, t, L, nu, v["body_force"])  # noqa: E731
        else:
            u_ref = v["wall_speed"]
            series = lambda y, t: analytic.couette_series(y - wall, t, L, nu, v["wall_speed"])  # noqa: E731
        ax = axes[0][col]
        t_obs = np.array([o["t"] for o in obs])
        yy = np.linspace(wall, wall + L, 200)
        grid = info.get("grid") or []  # empty: the run solved no grid (validation.grid_cells = [])
        for k, target in enumerate(v["times"]):
            o = obs[int(np.argmin(np.abs(t_obs - target)))]
            colour = f"C{k}"
            ax.plot(np.array(o["u"]) / u_ref, (np.array(o["y"]) - wall) / L, "o", ms=4, color=colour,
                    label=f"SPH, nu t / L^2 = {o['t'] * nu / L**2:.4g}")
            ax.plot(series(yy, o["t"]) / u_ref, (yy - wall) / L, "-", color=colour, lw=1)
            if grid:
                ax.plot(np.array(info["grid_profiles"][k][1]) / u_ref, (np.array(info["grid_y"]) - wall) / L, "x",
                        ms=4, color=colour)
        ax.plot([], [], "k-", lw=1, label="series (Morris 1997)")
        if grid:
            ax.plot([], [], "kx", label=f"py-pde, {grid[-1]['cells']} cells")
        ax.set_xlabel("u / u_ref")
        ax.set_ylabel("y / L")
        ax.set_title(f"{metrics['case']}", fontsize=10)
        ax.legend(fontsize=7)
        ax = axes[1][col]
        cells = [g["cells"] for g in grid]
        for k, label in enumerate(("early", "mid", "steady")):
            if grid:
                ax.loglog(cells, [g["errors"][f"rms_error_{label}"] for g in grid], "s--", color=f"C{k}",
                          label=f"py-pde {label}")
            n_sph = L / case.spacing
            ax.loglog([n_sph], [metrics["metrics"][f"rms_error_{label}"]["value"]], "o", ms=8, color=f"C{k}",
                      label=f"SPH {label}")
        ax.set_xlabel("cells or particles across the channel")
        ax.set_ylabel("RMS |u - u_series| / u_ref")
        ax.legend(fontsize=7, ncol=2)
    fig.tight_layout()
    path = out / "channel_flows.png"
    fig.savefig(path)
    plt.close(fig)
    return path
