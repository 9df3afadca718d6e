"""Validator: 2D collapse of a water column (width a, height n^2 a) against Martin & Moyce 1952."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from reference import observables
from reference.params import Param, positive
from skelsph.schema import CaseError
from skelsph.data import load_data
from skelsph.plotting import load_run, pyplot

from .base import Validator, figure_for, register, wall_metrics


@register
class DamBreakMartinMoyce(Validator):
    """2D collapse of a water column (width a, height n^2 a) against Martin & Moyce 1952.

    Front: Z = x_front / a against T = t sqrt(2 g / a) (n^2 = 2). Because the experiment's t = 0 is
    uncertain (gate opening), one time shift s is fitted so that Z_data(T) ~ Z_sim(T - s) on the data
    with 0 < T and Z <= fit_z_max (the release row T = 0, Z = 1 matches by construction and would only
    lower the mean); pass needs s in the tolerance band (physically [0, 0.35]).
      front_shift, front_mean_abs_dz, front_max_abs_dz (after the shift),
      front_mean_abs_dz_unshifted, front_max_abs_dz_unshifted,
      front_speed_rel_error: |dZ/dT_sim / dZ/dT_data - 1| fitted over speed_z_range,
      residual_mean_abs_dh_unshifted, residual_max_abs_dh_unshifted: H = eta / (n^2 a) at the back wall
        against the data on the residual file's own time axis, T = t sqrt(2g/a), H_sim(T): the one a case
        gates (that file is a separate digitisation whose axis an independent run confirms unshifted, see
        its header; the front table's fitted shift is a property of that table's clock),
      residual_mean_abs_dh, residual_max_abs_dh: the same at the front's shifted times (H_sim(T - s)),
        reported beside it,
      wall_crossings, wall_penetrations.
    """

    name = "dam_break_martin_moyce"
    parameters = {
        "column_width": Param("float", unit="m", doc="a", check=positive),
        "height_ratio": Param("float", 2.0, doc="n^2 = initial height / a", check=positive),
        "gravity": Param("float", 9.81, "m/s^2", check=positive),
        "front_data": Param("str", doc="CSV (T, Z) in skelsph/cases/data"),
        "residual_data": Param("str", "", doc="CSV (T, H) in skelsph/cases/data; empty: not checked"),
        "fit_z_max": Param("float", math.inf, doc="front data with Z <= this enter the shift fit (m/a; e.g. "
                           "to leave out fronts near the far wall)", check=positive),
        "shift_search": Param("floats", [-1.0, 1.0], doc="interval searched for the shift s (T units)"),
        "speed_z_range": Param("floats", [2.0, 3.5], doc="Z range of the front-speed fit"),
    }
    metrics = (
        "front_shift", "front_mean_abs_dz", "front_max_abs_dz", "front_mean_abs_dz_unshifted",
        "front_max_abs_dz_unshifted", "front_speed_rel_error", "front_speed", "residual_mean_abs_dh",
        "residual_max_abs_dh", "residual_mean_abs_dh_unshifted", "residual_max_abs_dh_unshifted", "wall_crossings", "wall_penetrations",
    )

    def __init__(self, params, case):
        super().__init__(params, case)
        self.front, _ = load_data(params["front_data"], case.file, "validation.front_data")
        self.residual = None
        if params["residual_data"]:
            self.residual, _ = load_data(params["residual_data"], case.file, "validation.residual_data")
        b = case["boundary"]
        if b is None:
            raise CaseError(case.file, "boundary", "<missing>", "dam_break_martin_moyce needs a back wall and a floor")
        self.back_wall = b["container_lower"][0]
        self.floor = b["container_lower"][case.dim - 1]
        a, g = params["column_width"], params["gravity"]
        self.time_scale = math.sqrt(params["height_ratio"] * g / a)  # T = t sqrt(n^2 g / a)

    def observe(self, sim):
        dx = sim.spacing
        a = self.params["column_width"]
        st = sim.state
        x = observables.front_position(st, 0, self.back_wall, dx)
        eta = observables.column_height(st, 0, self.case.dim - 1, self.back_wall, self.floor, 2 * dx, dx)
        return {"t": st.time, "T": st.time * self.time_scale, "Z": x / a,
                "H": eta / (self.params["height_ratio"] * a)}

    @staticmethod
    def _speed(T, Z, lo, hi):
        sel = (Z >= lo) & (Z <= hi)
        if np.count_nonzero(sel) < 2:
            return math.nan
        return float(np.polyfit(T[sel], Z[sel], 1)[0])

    def evaluate(self, sim, history, companions):
        T = np.array([h["T"] for h in history])
        Z = np.maximum.accumulate(np.array([h["Z"] for h in history]))  # front position is monotone
        Hs = np.array([h["H"] for h in history])
        Td, Zd = self.front[:, 0], self.front[:, 1]
        sel = (Zd <= self.params["fit_z_max"]) & (Td > 0.0)
        Td, Zd = Td[sel], Zd[sel]

        def model(s):  # simulated Z at data times shifted by s; before release the front is at Z = 1
            return np.interp(Td - s, T, Z, left=1.0, right=np.nan)

        def cost(s):
            dz = model(s) - Zd
            return float(np.mean(dz**2)) if np.all(np.isfinite(dz)) else math.inf

        lo, hi = self.params["shift_search"]
        grid = np.linspace(lo, hi, int(round((hi - lo) / 0.002)) + 1)
        costs = np.array([cost(s) for s in grid])
        s_best = float(grid[int(np.argmin(costs))])
        from scipy.optimize import minimize_scalar

        res = minimize_scalar(cost, bounds=(max(lo, s_best - 0.004), min(hi, s_best + 0.004)), method="bounded")
        s = float(res.x) if res.fun <= costs.min() else s_best
        dz = np.abs(model(s) - Zd)
        dz0 = np.abs(model(0.0) - Zd)
        zlo, zhi = self.params["speed_z_range"]
        data_speed = self._speed(Td if len(Td) else self.front[:, 0], Zd, zlo, zhi)
        sim_speed = self._speed(T, Z, zlo, zhi)
        out = {
            "front_shift": s,
            "front_mean_abs_dz": float(dz.mean()),
            "front_max_abs_dz": float(dz.max()),
            "front_mean_abs_dz_unshifted": float(np.nanmean(dz0)),
            "front_max_abs_dz_unshifted": float(np.nanmax(dz0)),
            "front_speed": sim_speed,
            "front_speed_rel_error": abs(sim_speed / data_speed - 1.0),
            **wall_metrics(sim),
        }
        if self.residual is not None:
            Tr, Hr = self.residual[:, 0], self.residual[:, 1]
            within = (Tr > 0.0) & (Tr - s <= T.max())
            dh = np.abs(np.interp(Tr[within] - s, T, Hs, left=1.0) - Hr[within])  # the front's shift, as for Z
            out["residual_mean_abs_dh"] = float(dh.mean()) if len(dh) else math.nan
            out["residual_max_abs_dh"] = float(dh.max()) if len(dh) else math.nan
            within0 = (Tr > 0.0) & (Tr <= T.max())
            dh0 = np.abs(np.interp(Tr[within0], T, Hs, left=1.0) - Hr[within0])
            out["residual_mean_abs_dh_unshifted"] = float(dh0.mean()) if len(dh0) else math.nan
            out["residual_max_abs_dh_unshifted"] = float(dh0.max()) if len(dh0) else math.nan
        return out


@figure_for("dam_break_martin_moyce")
def dam_break_figure(runs: list[Path], out: Path) -> Path:
    plt = pyplot()
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(11.5, 4.6))
    data_plotted = False
    for run in runs:
        metrics, case = load_run(run)
        obs = json.loads((run / "observations.json").read_text())
        T = np.array([o["T"] for o in obs])
        Z = np.maximum.accumulate(np.array([o["Z"] for o in obs]))
        Hh = np.array([o["H"] for o in obs])
        s = metrics["metrics"]["front_shift"]["value"]
        label = f"{metrics['case']} (n={metrics['n_fluid']})"
        if not data_plotted:
            front, _ = load_data(case["validation"]["front_data"], "case", "front_data")
            ax1.plot(front[:, 0], front[:, 1], "ko", ms=5, mfc="none", label="Martin & Moyce 1952 (n²=2)")
            if case["validation"].get("residual_data"):
                res, _ = load_data(case["validation"]["residual_data"], "case", "residual_data")
                ax2.plot(res[:, 0], res[:, 1], "ko", ms=5, mfc="none", label="Martin & Moyce 1952 (n²=2)")
            data_plotted = True
        line, = ax1.plot(T, Z, "--", lw=1.2, label=f"{label}, raw")
        ax1.plot(T + s, Z, "-", lw=1.8, color=line.get_color(), label=f"{label}, shifted s = {s:.3f}")
        ax2.plot(T, Hh, "-", lw=1.8, color=line.get_color(), label=f"{label}, unshifted (gated)")
        ax2.plot(T + s, Hh, "--", lw=1.2, color=line.get_color(), label=f"{label}, at the front's shift s = {s:.3f}")
    ax1.set_xlabel(r"T = t $\sqrt{2g/a}$")
    ax1.set_ylabel("front Z = x / a")
    ax1.set_xlim(0, 3.5)
    ax1.set_ylim(1, 4.5)
    ax1.set_title("surge front")
    ax1.legend(fontsize=8)
    ax2.set_xlabel(r"T = t $\sqrt{2g/a}$")
    ax2.set_ylabel(r"residual height H = $\eta$ / (2a)")
    ax2.set_title("residual column at the back wall (gated on the data's axis, unshifted)")
    ax2.legend(fontsize=8)
    fig.tight_layout()
    path = out / "dam_break.png"
    fig.savefig(path)
    plt.close(fig)
    return path
