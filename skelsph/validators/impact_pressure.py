"""Validator: pressure on a wall face during a dam-break impact against measured probe series.

Made for SPHERIC test 2 (Kleefsman et al. 2005: a 3D dam break against a box obstacle), usable for any
case whose probes sit on a wall face and whose data are (t sqrt(g/H), p / (rho0 g H)) series.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
from scipy.spatial import cKDTree

from reference.params import Param, positive

from skelsph.schema import CaseError
from reference.smoothing_kernels import make_kernel
from skelsph.data import load_data
from skelsph.plotting import load_run, pyplot

from .base import Validator, figure_for, register, wall_metrics

# A probe is wet when fluid fills at least half of the part of its support the walls leave free:
# sum_fluid V_j W >= WET_FRACTION (1 - sum_wall dx^d W). On a flat wall the free part is half the support
# (the fluid sum of a submerged probe is 1/2), in a corner of floor and face a quarter; a dry probe reads
# 0 (atmospheric), as a dry sensor does.
WET_FRACTION = 0.5


def probe_pressure(state, probe: np.ndarray, kernel, fluid_tree: cKDTree, fluid_index: np.ndarray,
                   wall_tree: cKDTree | None, wall_volume: float) -> tuple[float, float]:
    """SPH estimate of the fluid pressure at ``probe`` (Pa): the Shepard-normalised interpolation
    sum_j V_j p_j W(x_p - x_j) / sum_j V_j W(x_p - x_j) over the fluid within the support, V_j = m_j / rho_j
    (Monaghan 2005 §2, normalised); 0 where the probe is dry (WET_FRACTION). Returns (pressure, the
    fluid's share of the free support)."""
    near = fluid_index[fluid_tree.query_ball_point(probe, kernel.support_radius)]
    free = 1.0
    if wall_tree is not None:
        walls = wall_tree.query_ball_point(probe, kernel.support_radius)
        if walls:
            r_w = np.linalg.norm(wall_tree.data[walls] - probe, axis=1)
            free = max(1.0 - wall_volume * float(kernel.value(r_w).sum()), 1e-12)
    if len(near) == 0:
        return 0.0, 0.0
    r = np.linalg.norm(state.position[near] - probe, axis=1)
    vw = state.mass[near] / state.density[near] * kernel.value(r)
    total = float(vw.sum())
    share = total / free
    if share < WET_FRACTION:
        return 0.0, share
    return float(np.dot(vw, state.pressure[near]) / total), share


def impact_time(t: np.ndarray, p: np.ndarray, threshold: float) -> float:
    """The time of the first sample of ``p`` at or above ``threshold`` (nan if none). Not interpolated
    from the sample before: a digitised record samples the quiet time before an impact sparsely and the
    rise densely (Kleefsman's P1: 0.03 at T = 1.575, then 0.447, 0.909, 1.435 at 1.672, 1.678, 1.684), so
    a line from the last quiet sample would put the rise 0.05 too early; the run samples every
    observe_interval, finer than the data's rise."""
    above = np.flatnonzero(p >= threshold)
    return float(t[above[0]]) if len(above) else math.nan


def record_interval(t: np.ndarray, t_impact: float, window: float) -> float:
    """The record's own sampling interval where it matters: the median spacing of its samples within
    ``window`` after its impact (the whole record's median where fewer than two lie there)."""
    sel = t[(t >= t_impact) & (t <= t_impact + window)] if math.isfinite(t_impact) else t
    return float(np.median(np.diff(sel if len(sel) >= 3 else t)))


def box_filter(t: np.ndarray, p: np.ndarray, width: float) -> np.ndarray:
    """p averaged over [t - width/2, t + width/2] (the piecewise-linear series' integral over the window,
    clipped at the ends): what a sensor that integrates over one sampling interval reads."""
    if width <= 0 or len(t) < 2:
        return p.copy()
    from scipy.integrate import cumulative_trapezoid

    c = cumulative_trapezoid(p, t, initial=0.0)
    lo, hi = np.maximum(t - width / 2, t[0]), np.minimum(t + width / 2, t[-1])
    span = hi - lo
    out = (np.interp(hi, t, c) - np.interp(lo, t, c)) / np.where(span > 0, span, 1.0)
    return np.where(span > 0, out, p)


def impulse(t: np.ndarray, p: np.ndarray, t_impact: float, window: float) -> float:
    """The pressure impulse of the first impact: the integral of p over [t_impact, t_impact + window]
    (the series piecewise linear; nan without an impact or when the series ends inside the window)."""
    if not math.isfinite(t_impact) or t_impact + window > t[-1] + 1e-12:
        return math.nan
    from scipy.integrate import cumulative_trapezoid

    c = cumulative_trapezoid(p, t, initial=0.0)
    return float(np.interp(t_impact + window, t, c) - np.interp(t_impact, t, c))


def first_peak(t: np.ndarray, p: np.ndarray, t_impact: float, window: float) -> float:
    """The largest value of ``p`` within ``window`` after ``t_impact`` (nan without an impact)."""
    if not math.isfinite(t_impact):
        return math.nan
    sel = (t >= t_impact) & (t <= t_impact + window)
    return float(p[sel].max()) if np.any(sel) else math.nan


@register
class ImpactPressure(Validator):
    """Pressure at probes on a wall face (an obstacle's upstream side) against measured series.

    Times are T = t sqrt(g/H), pressures P = p / (rho0 g H), H = ``column_height``. Each probe is a
    point on the face; the run samples it every ``time.observe_interval`` (probe_pressure: the SPH
    interpolation of the fluid's pressure, 0 when dry). The simulated series is first averaged over the
    record's own sampling interval after its impact (``filter = "record"``: box_filter, record_interval),
    so both sides are read at the same resolution. Per probe <name>:
      impact_time_<name>           T at which P first reaches ``impact_threshold``
      impact_time_rel_error_<name> |T_sim / T_data - 1|, the data's impact found the same way
      impact_lateness_<name>       T_sim / T_data - 1 (signed: > 0 late; the convergence ladder's metric)
      pressure_impulse_<name>      the integral of P over ``impulse_window`` (s) from the probe's own impact
      pressure_impulse_rel_error_<name> |I_sim / I_data - 1|: what a 4-sample rise can judge (a peak it cannot)
      first_peak_<name>            max P within ``peak_window`` after the impact
      first_peak_rel_error_<name>  |P_sim / P_data - 1| of the first peaks
      pressure_mean_abs_error_<name> mean |P_sim - P_data| at the data's times from its impact to the end
                                   of the run (reported: the flow after the first impact is not the check)
    and wall_crossings / wall_penetrations (the obstacle's faces included).
    """

    name = "impact_pressure"
    parameters = {
        "column_height": Param("float", unit="m", doc="H: pressure scale rho0 g H, time scale sqrt(H / g)",
                               check=positive),
        "gravity": Param("float", 9.81, "m/s^2", check=positive),
        "probes": Param("table", doc="{name = {position = [x, y, z] (m, on the wall face), data = CSV of "
                        "(t sqrt(g/H), p / (rho0 g H)) in skelsph/cases/data}}"),
        "impact_threshold": Param("float", 0.25, doc="P at which a probe counts as hit: above the dry "
                                  "probes' noise, below the first rise", check=positive),
        "peak_window": Param("float", 0.5, doc="the first peak is the max within this long after the impact "
                             "(T units)", check=positive),
        "impulse_window": Param("float", 0.1, "s", "the pressure impulse integrates over this long after the "
                                "impact", check=positive),
        "filter": Param("str", "record", doc="record: average the simulated series over the record's sampling "
                        "interval after its impact; none: read it as sampled", choices=("record", "none")),
    }
    base_metrics = ("impact_time", "impact_time_rel_error", "impact_lateness", "pressure_impulse",
                    "pressure_impulse_rel_error", "first_peak", "first_peak_rel_error", "pressure_mean_abs_error")

    @classmethod
    def metric_names(cls, params: dict) -> tuple[str, ...]:
        probes = params.get("probes") or {}
        return tuple(f"{m}_{p}" for p in probes for m in cls.base_metrics) + ("wall_crossings", "wall_penetrations")

    def __init__(self, params, case):
        super().__init__(params, case)
        if not params["probes"]:
            raise CaseError(case.file, "validation.probes", params["probes"], "name at least one probe")
        self._probes = {}
        for name, spec in params["probes"].items():
            key = f"validation.probes.{name}"
            if not isinstance(spec, dict) or set(spec) != {"position", "data"}:
                raise CaseError(case.file, key, spec, "expected {position = [x, y, z], data = \"file.csv\"}")
            pos = spec["position"]
            if (not isinstance(pos, list) or len(pos) != case.dim
                    or not all(isinstance(v, (int, float)) and math.isfinite(v) for v in pos)):
                raise CaseError(case.file, f"{key}.position", pos, f"expected {case.dim} finite numbers (m)")
            data, _ = load_data(spec["data"], case.file, f"{key}.data")
            self._probes[name] = (np.asarray(pos, float), data)
        self._time_scale = math.sqrt(params["gravity"] / params["column_height"])
        sph = case["sph"]
        self._kernel = make_kernel(sph["density_kernel"], case.support_radius, case.dim)
        self._wall_volume = case.spacing ** case.dim

    def observe(self, sim):
        st = sim.state
        fluid_index = np.flatnonzero(st.fluid)
        tree = cKDTree(st.position[fluid_index])
        wall_tree = cKDTree(st.position[~st.fluid]) if np.any(~st.fluid) else None
        scale = sim.settings.eos.rest_density * self.params["gravity"] * self.params["column_height"]
        out = {"t": st.time, "T": st.time * self._time_scale}
        for name, (pos, _) in self._probes.items():
            p, share = probe_pressure(st, pos, self._kernel, tree, fluid_index, wall_tree, self._wall_volume)
            out[f"P_{name}"] = p / scale
            out[f"wet_{name}"] = share
        return out

    def evaluate(self, sim, history, companions):
        T = np.array([h["T"] for h in history])
        out = {}
        thr, window = self.params["impact_threshold"], self.params["peak_window"]
        span = self.params["impulse_window"] * self._time_scale  # T units
        for name, (_, data) in self._probes.items():
            P = np.array([h[f"P_{name}"] for h in history])
            Td, Pd = data[:, 0], data[:, 1]
            ti_d = impact_time(Td, Pd, thr)
            if self.params["filter"] == "record":
                P = box_filter(T, P, record_interval(Td, ti_d, span))
            ti = impact_time(T, P, thr)
            pk, pk_d = first_peak(T, P, ti, window), first_peak(Td, Pd, ti_d, window)
            imp, imp_d = impulse(T, P, ti, span), impulse(Td, Pd, ti_d, span)
            after = (Td >= ti_d) & (Td <= T.max())
            out[f"impact_time_{name}"] = ti
            out[f"impact_time_rel_error_{name}"] = abs(ti / ti_d - 1.0) if math.isfinite(ti) else math.inf
            out[f"impact_lateness_{name}"] = ti / ti_d - 1.0 if math.isfinite(ti) else math.inf
            out[f"pressure_impulse_{name}"] = imp
            out[f"pressure_impulse_rel_error_{name}"] = abs(imp / imp_d - 1.0) if math.isfinite(imp) else math.inf
            out[f"first_peak_{name}"] = pk
            out[f"first_peak_rel_error_{name}"] = abs(pk / pk_d - 1.0) if math.isfinite(pk) else math.inf
            out[f"pressure_mean_abs_error_{name}"] = (float(np.mean(np.abs(np.interp(Td[after], T, P) - Pd[after])))
                                                      if np.any(after) else math.nan)
        out.update(wall_metrics(sim))
        return out


@figure_for("impact_pressure")
def impact_pressure_figure(runs: list[Path], out: Path) -> Path:
    """Each probe's simulated series beside its measured one, one panel per probe."""
    plt = pyplot()
    first_metrics, first_case = load_run(runs[0])
    probes = list(first_case["validation"]["probes"])
    fig, axes = plt.subplots(1, len(probes), figsize=(5.6 * len(probes), 4.4), squeeze=False)
    for k, name in enumerate(probes):
        ax = axes[0, k]
        spec = first_case["validation"]["probes"][name]
        data, _ = load_data(spec["data"], "case", f"validation.probes.{name}.data")
        ax.plot(data[:, 0], data[:, 1], "ko-", ms=4, mfc="none", lw=0.8, label="Kleefsman et al. 2005 (measured)")
        for run in runs:
            metrics, _ = load_run(run)
            obs = json.loads((run / "observations.json").read_text())
            T = np.array([o["T"] for o in obs])
            P = np.array([o[f"P_{name}"] for o in obs])
            m = metrics["metrics"]
            ax.plot(T, P, "-", lw=1.0, label=(f"{metrics['case']} (n={metrics['n_fluid']}): impact "
                                              f"{m[f'impact_time_{name}']['value']:.3f}, peak "
                                              f"{m[f'first_peak_{name}']['value']:.2f}"))
        ax.set_xlabel(r"T = t $\sqrt{g/H}$")
        ax.set_ylabel(r"p / ($\rho_0$ g H)")
        ax.set_title(f"probe {name} at {np.round(spec['position'], 4).tolist()} m")
        ax.set_xlim(0, max(3.0, float(T.max())))
        ax.legend(fontsize=8)
    fig.tight_layout()
    path = out / "impact_pressure.png"
    fig.savefig(path)
    plt.close(fig)
    return path
