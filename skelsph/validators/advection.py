"""Validator: A blob of smoke density carried by a prescribed divergence-free flow for a full period T, after"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from reference.params import Param, positive
from skelsph.plotting import load_run, pyplot

from .base import GridSolution, Validator, figure_for, register


@register
class AdvectionTransport(Validator):
    """A blob of smoke density carried by a prescribed divergence-free flow for a full period T, after
    which the exact field equals the initial one; at T/2 the exact field is the initial one traced back
    along the flow (eulerian.transported_exact: for the reversing vortex, the thin filament). The SPH
    side: particles carry the density (state.scalar) along RK4 trajectories; their volumes are constant,
    so mass (sum V c) and peak are conserved exactly. The grid side: py-pde's dc/dt = -div(u c) at each of
    ``grid_cells`` (central differences and Runge-Kutta steps; skelsph.eulerian).

    Metrics (SPH, at T): mass_change, peak_loss (the largest 1 - max c / max c(0) observed), l2_error (particles, against the
    exact field at their positions), sph_grid_l2_error (the particles' field on the finest grid by
    Shepard interpolation, against the exact field: what a reader of the SPH field on a grid sees).
    Grid (finest): grid_mass_change, grid_peak_loss, grid_l2_error at T, and grid_peak_loss_mid,
    grid_l2_error_mid at T/2; grid_wall_seconds. Every grid size in validator_info.

    A central-difference scheme adds no numerical diffusion, only dispersion; and for the reversing
    vortex (u(T - t) = -u(t)) its errors of the first half are undone in the second, so the mid-time
    numbers are the ones that show what the grid loses on the filament."""

    name = "advection_transport"
    requires = ("pde",)  # its py-pde grid solution (skelsph.eulerian)
    parameters = {
        "amplitude": Param("float", 1.0),
        "center": Param("vector", unit="m"),
        "width": Param("float", unit="m", check=positive),
        "length": Param("float", 1.0, "m", "side of the periodic square", check=positive),
        "grid_cells": Param("floats", [32.0, 64.0, 128.0]),
        "grid_backend": Param("str", "auto", doc="py-pde's backend (auto: numba, which compiles each grid's "
                              "stepper, 10-50 s; numpy: no compilation, slower steps)", choices=("auto", "numba", "numpy")),
    }
    metrics = ("mass_change", "peak_loss", "l2_error", "sph_grid_l2_error", "grid_mass_change", "grid_peak_loss",
               "grid_l2_error", "grid_peak_loss_mid", "grid_l2_error_mid", "grid_wall_seconds")

    def initial(self, x, y):
        p = self.params
        c = p["center"]
        return p["amplitude"] * np.exp(-((x - c[0]) ** 2 + (y - c[1]) ** 2) / (2.0 * p["width"] ** 2))

    def observe(self, sim):
        st = sim.state
        f = st.fluid
        if not hasattr(self, "mass0"):
            self.volume = st.mass[f] / self.case["fluid"]["rest_density"]
            self.mass0 = float(np.sum(self.volume * st.scalar[f]))
            self.peak0 = float(st.scalar[f].max())
        return {"t": st.time, "mass": float(np.sum(self.volume * st.scalar[f])), "peak": float(st.scalar[f].max())}

    @staticmethod
    def _errors(field, c0, exact):
        return {"mass_change": float(abs(field.sum() - c0.sum()) / c0.sum()),
                "peak_loss": float(1.0 - field.max() / exact.max()),
                "l2_error": float(np.sqrt(np.sum((field - exact) ** 2) / np.sum(exact**2)))}

    def companions(self, sim):
        """py-pde's dc/dt = -div(u c) to T/2 and T (the run's end) on each of ``grid_cells``."""
        p = self.params
        flow = next(e for e in sim.effects if e.prescribes_velocity)
        ux, uy = flow.expressions()
        L, T = p["length"], sim.state.time
        return {f"grid_{int(n)}": GridSolution("advection", {
            "velocity_x": ux, "velocity_y": uy, "length": L, "initial": self.initial, "times": [0.5 * T, T],
            "cells": int(n), "u_max": flow.speed_bound(L), "backend": p["grid_backend"]}) for n in p["grid_cells"]}

    def evaluate(self, sim, history, companions):
        from scipy.spatial import cKDTree

        from skelsph import eulerian
        from reference.smoothing_kernels import make_kernel

        p = self.params
        st = sim.state
        f = st.fluid
        x = st.position[f]
        c = st.scalar[f]
        exact = self.initial(x[:, 0], x[:, 1])
        out = {"mass_change": abs(float(np.sum(self.volume * c)) - self.mass0) / self.mass0,
               "peak_loss": max(1.0 - float(c.max()) / self.peak0, max(1.0 - h["peak"] / self.peak0 for h in history)),
               "l2_error": float(np.sqrt(np.sum((c - exact) ** 2) / np.sum(exact**2)))}
        flow = next(e for e in sim.effects if e.prescribes_velocity)
        L = p["length"]
        table = []
        for n in [int(v) for v in p["grid_cells"]]:
            gx, gy, fields, seconds = companions[f"grid_{n}"]
            c0 = self.initial(gx, gy)
            (t_mid, mid), (t_end, field) = fields[0], fields[-1]
            exact_mid = eulerian.transported_exact(flow.velocity, self.initial, gx, gy, t_mid, sim.time_settings["dt"])
            exact_end = eulerian.transported_exact(flow.velocity, self.initial, gx, gy, t_end, sim.time_settings["dt"])
            table.append({"cells": n, "t": t_end, "t_mid": t_mid, "wall_seconds": seconds,
                          "compile_seconds": eulerian.compile_seconds.get(n * n),
                          "errors": self._errors(field, c0, exact_end),
                          "errors_mid": self._errors(mid, c0, exact_mid)})
        finest = table[-1]
        out.update({"grid_mass_change": finest["errors"]["mass_change"], "grid_peak_loss": finest["errors"]["peak_loss"],
                    "grid_l2_error": finest["errors"]["l2_error"], "grid_peak_loss_mid": finest["errors_mid"]["peak_loss"],
                    "grid_l2_error_mid": finest["errors_mid"]["l2_error"], "grid_wall_seconds": finest["wall_seconds"]})
        # the particles' field on the finest grid (Shepard: sum V c W / sum V W), periodic
        kernel = make_kernel("wendland_c2", sim.settings.support_radius, 2)
        pts = np.stack([gx.ravel(), gy.ravel()], 1)
        tree = cKDTree(np.mod(x, L), boxsize=L)
        dist, idx = tree.query(pts, k=64, distance_upper_bound=kernel.support_radius)
        ok = np.isfinite(dist)
        w = np.where(ok, kernel.value(np.where(ok, dist, 0.0)), 0.0)
        idx = np.where(ok, idx, 0)
        num = (w * (self.volume[idx] * c[idx])).sum(1)
        den = (w * self.volume[idx]).sum(1)
        sph_grid = np.divide(num, den, out=np.zeros_like(num), where=den > 0)
        ex = exact_end.ravel()
        out["sph_grid_l2_error"] = float(np.sqrt(np.sum((sph_grid - ex) ** 2) / np.sum(ex**2)))
        self.extra = {"grid": table, "grid_field": np.round(field, 5).tolist(),  # for the figure
                      "grid_field_mid": np.round(mid, 5).tolist(), "exact_field_mid": np.round(exact_mid, 5).tolist(),
                      "sph_grid_field": np.round(sph_grid.reshape(gx.shape), 5).tolist()}
        return out


@figure_for("advection_transport")
def advection_figure(runs: list[Path], out: Path) -> Path:
    """Per advection run: the exact field and py-pde's at T/2, the SPH field (on the finest grid) and
    py-pde's at T, and each grid's peak loss and L2 error against its wall time beside the SPH run."""
    plt = pyplot()
    fig, axes = plt.subplots(len(runs), 5, figsize=(22, 4.3 * len(runs)), squeeze=False)
    for row, run in enumerate(runs):
        metrics, case = load_run(run)
        info = metrics["validator_info"]
        m = metrics["metrics"]
        n = info["grid"][-1]["cells"]
        ext = [0, case["validation"].get("length", 1.0)] * 2
        panels = ((info["exact_field_mid"], "exact, t = T/2"),
                  (info["grid_field_mid"], f"py-pde {n}^2, T/2: peak loss {m['grid_peak_loss_mid']['value']:.3f}"),
                  (info["sph_grid_field"], f"SPH at T: peak loss {m['peak_loss']['value']:.1e}"),
                  (info["grid_field"], f"py-pde {n}^2 at T: peak loss {m['grid_peak_loss']['value']:.2g}"))
        for ax, (field, title) in zip(axes[row][:4], panels):
            im = ax.imshow(np.array(field).T, origin="lower", extent=ext, vmin=-0.1, vmax=1, cmap="viridis")
            ax.set_title(f"{metrics['case']}\n{title}", fontsize=9)
            ax.set_xlabel("x (m)")
            ax.set_ylabel("y (m)")
        fig.colorbar(im, ax=axes[row][3], fraction=0.046)
        ax = axes[row][4]
        w = [g["wall_seconds"] for g in info["grid"]]
        for key, marker in (("peak_loss", "s--"), ("l2_error", "^--")):
            ax.loglog(w, [max(g["errors_mid"][key], 1e-16) for g in info["grid"]], marker, label=f"py-pde {key} (T/2)")
            ax.loglog(w, [max(g["errors"][key], 1e-16) for g in info["grid"]], marker, mfc="none", label=f"py-pde {key} (T)")
        ax.loglog([metrics["wall_seconds"]], [max(m["l2_error"]["value"], 1e-16)], "o", ms=8, label="SPH l2_error (T)")
        ax.loglog([metrics["wall_seconds"]], [max(m["peak_loss"]["value"], 1e-16)], "*", ms=10, label="SPH peak loss, mass change")
        for g, wall in zip(info["grid"], w):
            ax.annotate(f"{g['cells']}^2", (wall, max(g["errors_mid"]["l2_error"], 1e-16)), fontsize=7)
        ax.set_xlabel("wall time (s)")
        ax.set_ylabel("error (1e-16 = exactly zero)")
        ax.legend(fontsize=7)
    fig.tight_layout()
    path = out / "advection.png"
    fig.savefig(path)
    plt.close(fig)
    return path
