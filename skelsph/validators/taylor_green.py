"""Validator: 2D Taylor-Green vortex on the periodic square: |u|_max(t) = U e^{bt}, mean kinetic energy per unit"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from reference.params import Param, non_negative, positive
from skelsph.data import load_data
from skelsph.plotting import load_run, pyplot

from .base import Validator, figure_for, register


@register
class TaylorGreenDecay(Validator):
    """2D Taylor-Green vortex on the periodic square: |u|_max(t) = U e^{bt}, mean kinetic energy per unit
    mass E(t) = (U^2 / 4) e^{2bt}, b = -8 pi^2 nu / L^2 (U = 1, L = 1, Re = U L / nu). The exact decay is
    read from the case's data file (t, umax_over_U, Ekin_mean).

    Metrics: umax_rel_error (|u|_max / U against the data at ``check_time``), energy_rel_error (E at
    check_time), decay_rate_rel_error (least-squares slope of log E over [fit_start, check_time] against
    2b), umax_rel_error_max (the worst over all observations up to check_time), umode_rel_error (the
    least-squares amplitude of the Taylor-Green mode fitted to all particle velocities, against the exact
    U e^{bt}: the vortex without its noise) and noise_over_umode (the mass-weighted RMS of what the mode
    leaves, over its amplitude)."""

    name = "taylor_green_decay"
    parameters = {
        "data": Param("str", doc="CSV of the exact decay (t, umax_over_U, Ekin_mean)"),
        "amplitude": Param("float", 1.0, "m/s", "U", check=positive),
        "check_time": Param("float", 2.0, "s", check=positive),
        "fit_start": Param("float", 0.25, "s", check=non_negative),
        "wavelength": Param("float", 1.0, "m", "L of the vortex", check=positive),
    }
    metrics = ("umax_rel_error", "energy_rel_error", "decay_rate_rel_error", "umax_rel_error_max", "exact_decay_rate",
               "decay_rate", "umode_rel_error", "noise_over_umode")

    def __init__(self, params, case):
        super().__init__(params, case)
        self.data, self.header = load_data(params["data"], case.file, "validation.data")

    def observe(self, sim):
        st = sim.state
        f = st.fluid
        v = st.velocity[f]
        speed2 = v[:, 0] ** 2 + v[:, 1] ** 2
        m = st.mass[f]
        k = 2.0 * np.pi / self.params["wavelength"]
        x = st.position[f]
        shape = np.stack([-np.cos(k * x[:, 0]) * np.sin(k * x[:, 1]), np.sin(k * x[:, 0]) * np.cos(k * x[:, 1])], 1)
        mode = float(np.sum(m[:, None] * v * shape) / np.sum(m[:, None] * shape * shape))  # least-squares U(t)
        noise = float(np.sqrt(np.sum(m * ((v - mode * shape) ** 2).sum(1)) / m.sum()))
        return {"t": st.time, "umax": float(np.sqrt(speed2.max())), "energy": float(0.5 * np.sum(m * speed2) / m.sum()),
                "umode": mode, "noise": noise}

    def evaluate(self, sim, history, companions):
        p = self.params
        U = p["amplitude"]
        t = np.array([h["t"] for h in history])
        umax = np.array([h["umax"] for h in history]) / U
        energy = np.array([h["energy"] for h in history]) / U**2
        td, ud, ed = self.data[:, 0], self.data[:, 1], self.data[:, 2]
        rate_exact = float(np.polyfit(td[td > 0], np.log(ed[td > 0]), 1)[0])  # 2b from the data
        k = int(np.argmin(np.abs(t - p["check_time"])))
        u_ex = float(np.exp(np.interp(t[k], td, np.log(ud))))
        e_ex = float(np.exp(np.interp(t[k], td, np.log(ed))))
        fit = (t >= p["fit_start"]) & (t <= p["check_time"] + 1e-9)
        rate = float(np.polyfit(t[fit], np.log(energy[fit]), 1)[0])
        upto = t <= p["check_time"] + 1e-9
        u_all = np.exp(np.interp(t[upto], td, np.log(ud)))
        return {"umax_rel_error": abs(umax[k] - u_ex) / u_ex, "energy_rel_error": abs(energy[k] - e_ex) / e_ex,
                "decay_rate_rel_error": abs(rate - rate_exact) / abs(rate_exact), "decay_rate": rate,
                "exact_decay_rate": rate_exact, "umax_rel_error_max": float(np.max(np.abs(umax[upto] - u_all) / u_all)),
                "umode_rel_error": abs(history[k]["umode"] / U - u_ex) / u_ex,
                "noise_over_umode": history[k]["noise"] / abs(history[k]["umode"])}


@figure_for("taylor_green_decay")
def taylor_green_figure(runs: list[Path], out: Path) -> Path:
    """u_max and kinetic energy against time for each Taylor-Green run, with the exact decay."""
    plt = pyplot()
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.4))
    exact_drawn = False
    for k, run in enumerate(runs):
        metrics, case = load_run(run)
        obs = json.loads((run / "observations.json").read_text())
        t = np.array([o["t"] for o in obs])
        if not exact_drawn:
            data, _ = load_data(case["validation"]["data"], str(run / "case.toml"), "validation.data")
            axes[0].semilogy(data[:, 0], data[:, 1], "k-", lw=1.2, label="exact")
            axes[1].semilogy(data[:, 0], data[:, 2], "k-", lw=1.2, label="exact")
            exact_drawn = True
        m = metrics["metrics"]
        t_check = case["validation"].get("check_time", 2.0)
        label = (f"{metrics['case']}: at t = {t_check:g} s u_max err {m['umax_rel_error']['value']:.3f}, "
                 f"rate err {m['decay_rate_rel_error']['value']:.3f}")
        axes[0].semilogy(t, [o["umax"] for o in obs], "-", color=f"C{k}", label=label)
        if "umode" in obs[0]:
            axes[0].semilogy(t, [o["umode"] for o in obs], ":", color=f"C{k}", label=f"{metrics['case']}: mode amplitude")
        axes[1].semilogy(t, [o["energy"] for o in obs], "-", color=f"C{k}", label=metrics["case"])
    t_max = max(json.loads((run / "observations.json").read_text())[-1]["t"] for run in runs)
    for ax in axes:
        ax.set_xlim(0.0, 1.05 * t_max)
    axes[0].set_ylabel("u_max / U")
    axes[1].set_ylabel("mean kinetic energy per mass / U^2")
    for ax in axes:
        ax.set_xlabel("t (s)")
        ax.legend(fontsize=7)
    fig.suptitle("Taylor-Green vortex, Re = 100")
    fig.tight_layout()
    path = out / "taylor_green.png"
    fig.savefig(path)
    plt.close(fig)
    return path
