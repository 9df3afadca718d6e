"""Validator: A Gaussian blob of a passive scalar diffusing on the periodic square (static particles):"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from reference.params import Param, positive
from skelsph.output import load_state
from skelsph.plotting import load_run, pyplot

from .base import GridSolution, Validator, figure_for, register


@register
class DiffusionGaussian(Validator):
    """A Gaussian blob of a passive scalar diffusing on the periodic square (static particles):
    T(x, t) = A (w0^2 / w(t)^2)^(d/2) exp(-|x - c|^2 / (2 w(t)^2)),  w(t)^2 = w0^2 + 2 D t
    (the free-space solution; the periodic images are below 1e-30 for the declared sizes). py-pde's
    DiffusionPDE on the same square at ``grid_cells`` beside it (skelsph.eulerian).

    Metrics: l2_error (relative L2 over the particles at the end), peak_rel_error, scalar_total_change
    (|sum V T - sum V T(0)| / sum V T(0)), grid_l2_error (the finest grid), grid_order, grid_wall_seconds."""

    name = "diffusion_gaussian"
    requires = ("pde",)  # its py-pde grid solution (skelsph.eulerian)
    parameters = {
        "diffusivity": Param("float", unit="m^2/s", check=positive),
        "amplitude": Param("float", 1.0),
        "center": Param("vector", unit="m"),
        "width": Param("float", unit="m", doc="w0", check=positive),
        "length": Param("float", unit="m", doc="side of the periodic square (from the domain lower corner 0)", check=positive),
        "grid_cells": Param("floats", [32.0, 64.0, 128.0]),
        "grid_backend": Param("str", "auto", doc="py-pde's backend (auto: numba, which compiles each grid's "
                              "stepper, 10-50 s; numpy: no compilation, slower steps)", choices=("auto", "numba", "numpy")),
    }
    metrics = ("l2_error", "peak_rel_error", "scalar_total_change", "grid_l2_error", "grid_order", "grid_wall_seconds")

    def exact(self, x, t):
        p = self.params
        w2 = p["width"] ** 2 + 2.0 * p["diffusivity"] * t
        c = np.asarray(p["center"])
        r2 = sum((x[..., k] - c[k]) ** 2 for k in range(len(c)))
        return p["amplitude"] * (p["width"] ** 2 / w2) ** (len(c) / 2.0) * np.exp(-r2 / (2.0 * w2))

    def observe(self, sim):
        st = sim.state
        f = st.fluid
        volume = st.mass[f] / (st.density[f] if np.all(st.density[f] > 0) else self.case["fluid"]["rest_density"])
        if not hasattr(self, "total0"):
            self.total0 = float(np.sum(volume * st.scalar[f]))
        return {"t": st.time, "total": float(np.sum(volume * st.scalar[f])), "peak": float(st.scalar[f].max())}

    def initial(self, x, y):
        return self.exact(np.stack([x, y], -1), 0.0)

    def companions(self, sim):
        """py-pde's DiffusionPDE to the run's end time on each of ``grid_cells``."""
        p = self.params
        return {f"grid_{int(n)}": GridSolution("diffusion", {
            "D": p["diffusivity"], "length": p["length"], "initial": self.initial, "times": [sim.state.time],
            "cells": int(n), "backend": p["grid_backend"]}) for n in p["grid_cells"]}

    def evaluate(self, sim, history, companions):
        from skelsph import eulerian

        p = self.params
        st = sim.state
        f = st.fluid
        t = st.time
        ex = self.exact(st.position[f], t)
        out = {"l2_error": float(np.sqrt(np.sum((st.scalar[f] - ex) ** 2) / np.sum(ex**2))),
               "peak_rel_error": abs(float(st.scalar[f].max()) - float(ex.max())) / float(ex.max()),
               "scalar_total_change": max(abs(h["total"] - self.total0) for h in history) / abs(self.total0)}
        errors, cells, table = [], [int(c) for c in p["grid_cells"]], []
        for n in cells:
            x, y, fields, seconds = companions[f"grid_{n}"]
            tg, T = fields[-1]
            e = self.exact(np.stack([x, y], -1), tg)
            errors.append(float(np.sqrt(np.sum((T - e) ** 2) / np.sum(e**2))))
            table.append({"cells": n, "t": tg, "wall_seconds": seconds, "compile_seconds": eulerian.compile_seconds.get(n * n),
                          "errors": {"l2_error": errors[-1], "peak_rel_error": abs(float(T.max()) - float(e.max())) / float(e.max())}})
        out["grid_l2_error"], out["grid_order"], out["grid_wall_seconds"] = errors[-1], eulerian.observed_order(cells, errors), seconds
        mid = np.abs(x[:, 0] - p["center"][0]).argmin()  # the grid column through the centre, for the figure
        self.extra = {"grid": table, "grid_y": y[mid].tolist(), "grid_profile": T[mid].tolist()}
        return out


@figure_for("diffusion_gaussian")
def diffusion_figure(runs: list[Path], out: Path) -> Path:
    """The scalar through the blob's centre at the end: SPH particles, exact, py-pde's finest grid."""
    plt = pyplot()
    fig, axes = plt.subplots(1, len(runs), figsize=(5.4 * len(runs), 4.4), squeeze=False)
    for ax, run in zip(axes[0], runs):
        metrics, case = load_run(run)
        v = case["validation"]
        st = load_state(run / "state.npz")
        f = st.fluid
        c = np.asarray(v["center"])
        dx = case.spacing
        row = f & (np.abs(st.position[:, 0] - c[0]) < 0.5 * dx + 1e-12)
        ax.plot(st.position[row, 1], st.scalar[row], "o", ms=4, label="SPH (Cleary & Monaghan)")
        y = np.linspace(v.get("center")[1] - 0.3, v.get("center")[1] + 0.3, 300)
        w2 = v["width"] ** 2 + 2 * v["diffusivity"] * st.time
        amp = v.get("amplitude", 1.0) * v["width"] ** 2 / w2
        ax.plot(y, amp * np.exp(-((y - c[1]) ** 2) / (2 * w2)), "k-", lw=1, label="exact")
        info = metrics["validator_info"]
        ax.plot(info["grid_y"], info["grid_profile"], "x", ms=4, label=f"py-pde {info['grid'][-1]['cells']}^2")
        ax.set_xlabel("y (m) at x = centre")
        ax.set_ylabel("scalar")
        m = metrics["metrics"]
        ax.set_title(f"{metrics['case']}, t = {st.time:.3g} s: L2 SPH {m['l2_error']['value']:.3g}, "
                     f"grid {m['grid_l2_error']['value']:.3g}", fontsize=9)
        ax.legend(fontsize=8)
    fig.tight_layout()
    path = out / "diffusion.png"
    fig.savefig(path)
    plt.close(fig)
    return path
