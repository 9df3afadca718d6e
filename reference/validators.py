"""Validators: named checks that compare a run with an exact solution or literature data.

A case's ``[validation]`` table names one validator, its parameters (data files, geometry) and the
tolerances of its metrics, so the tests, the CLI and the report read the same numbers. A validator
``observe``s the simulation every ``time.observe_interval`` (observations are saved with the run) and
``evaluate``s the run at the end into named metric values. Figures are drawn from the saved
observations and state, never from a live simulation.
"""

from __future__ import annotations

import math

import numpy as np

from . import analytic, observables
from .case import DATA_DIR
from .params import CaseError, Param, non_negative, positive


def load_data(file: str, case_file: str, key: str) -> tuple[np.ndarray, str]:
    """A literature CSV from reference/cases/data (``#`` header lines hold source and convention)."""
    path = DATA_DIR / file
    if not path.exists():
        raise CaseError(case_file, key, file, f"reference data file not found in {DATA_DIR}")
    lines = path.read_text().splitlines()
    header = " ".join(line[1:].strip() for line in lines if line.startswith("#"))
    body = [line for line in lines if line.strip() and not line.startswith("#")][1:]  # drop column names
    try:
        data = np.loadtxt(body, delimiter=",", ndmin=2)
    except ValueError as exc:
        raise CaseError(case_file, key, file, f"reference data is not a numeric CSV ({exc})") from None
    return data, header


class Validator:
    name = "validator"
    parameters: dict[str, Param] = {}
    metrics: tuple[str, ...] = ()

    def __init__(self, params: dict, case):
        self.params = params
        self.case = case

    def observe(self, sim) -> dict:
        return {"t": sim.state.time}

    def evaluate(self, sim, history: list[dict]) -> dict[str, float]:
        raise NotImplementedError


class FreeFallExact(Validator):
    """Gravity only: every particle follows x0 + v0 t + g t^2/2 (analytic.free_fall)."""

    name = "free_fall_exact"
    metrics = ("position_rel_error", "velocity_rel_error", "neighbour_searches")

    def __init__(self, params, case):
        super().__init__(params, case)
        self.initial = None

    def observe(self, sim):
        if self.initial is None:
            self.initial = (sim.state.position.copy(), sim.state.velocity.copy(), sim.state.time)
        return {"t": sim.state.time}

    def evaluate(self, sim, history):
        x0, v0, t0 = self.initial
        g = next(e for e in sim.effects if e.name == "gravity").g
        t = sim.state.time - t0
        x, v = analytic.free_fall(x0, v0, g, t)
        f = sim.state.fluid
        dx = np.abs(sim.state.position[f] - x[f]).max() / np.abs(x[f]).max()
        dv = np.abs(sim.state.velocity[f] - v[f]).max() / np.abs(v[f]).max()
        return {"position_rel_error": float(dx), "velocity_rel_error": float(dv),
                "neighbour_searches": float(sim.stats.neighbour_searches)}


class HydrostaticExact(Validator):
    """Fluid at rest in a walled tank: p = rho0 g (H - y) with H the fill height.

    Metrics (all pressures relative to rho0 g H, evaluated on the final state; speed over the
    observations after ``settle_time``):
      pressure_l1           mean |p - p_exact| over fluid particles
      pressure_linf_interior max |p - p_exact| over fluid more than 2 support radii below the surface
      bottom_pressure_error |mean p - mean p_exact| over the fluid layer within dx of the floor
      max_speed             max |v| / sqrt(g H)
      wall_crossings        fluid particles ever found beyond a wall
    """

    name = "hydrostatic_exact"
    parameters = {
        "fill_height": Param("float", unit="m", doc="H: initial height of the fluid column", check=positive),
        "settle_time": Param("float", 0.0, "s", "observations after this time count for max_speed", check=non_negative),
    }
    metrics = ("pressure_l1", "pressure_linf_interior", "bottom_pressure_error", "max_speed", "wall_crossings")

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

    def errors(self, state, rho0, g, support):
        """Pressure errors of ``state`` relative to rho0 g H (pure function of the state)."""
        y = state.position[state.fluid, self.up] - self.floor
        p = state.pressure[state.fluid]
        scale = rho0 * g * self.H
        exact = analytic.hydrostatic_pressure(self.H - y, rho0, g)
        err = np.abs(p - exact) / scale
        interior = y < self.H - 2.0 * support
        bottom = y < self.case["sph"]["spacing"]
        return {
            "pressure_l1": float(err.mean()),
            "pressure_linf_interior": float(err[interior].max()),
            "bottom_pressure_error": float(abs(p[bottom].mean() - exact[bottom].mean()) / scale),
        }

    def evaluate(self, sim, history):
        g = float(np.linalg.norm(next(e for e in sim.effects if e.name == "gravity").g))
        out = self.errors(sim.state, sim.settings.eos.rest_density, g, sim.settings.support_radius)
        settled = [h["max_speed"] for h in history if h["t"] >= self.params["settle_time"]]
        out["max_speed"] = float(max(settled) / math.sqrt(g * self.H)) if settled else math.nan
        out["wall_crossings"] = float(sim.n_wall_crossings)
        return out


class DamBreakMartinMoyce(Validator):
    """2D collapse of a water column (width a, height n^2 a) against Martin & Moyce 1952.

    Front: Z = x_front / a against T = t sqrt(2 g / a) (n^2 = 2). Because the experiment's t = 0 is
    uncertain (gate opening), one time shift s is fitted so that Z_data(T) ~ Z_sim(T - s) on the data
    with Z <= fit_z_max; pass needs s in the tolerance band (physically [0, 0.35]).
      front_shift, front_mean_abs_dz, front_max_abs_dz (after the shift),
      front_mean_abs_dz_unshifted, front_max_abs_dz_unshifted,
      front_speed_rel_error: |dZ/dT_sim / dZ/dT_data - 1| fitted over speed_z_range,
      residual_mean_abs_dh, residual_max_abs_dh: H = eta / (n^2 a) at the back wall against the data,
      wall_crossings.
    """

    name = "dam_break_martin_moyce"
    parameters = {
        "column_width": Param("float", unit="m", doc="a", check=positive),
        "height_ratio": Param("float", 2.0, doc="n^2 = initial height / a", check=positive),
        "gravity": Param("float", 9.81, "m/s^2", check=positive),
        "front_data": Param("str", doc="CSV (T, Z) in reference/cases/data"),
        "residual_data": Param("str", "", doc="CSV (T, H) in reference/cases/data; empty: not checked"),
        "fit_z_max": Param("float", 3.8, doc="front data with Z <= this enter the shift fit", check=positive),
        "shift_search": Param("floats", [-1.0, 1.0], doc="interval searched for the shift s (T units)"),
        "speed_z_range": Param("floats", [2.0, 3.5], doc="Z range of the front-speed fit"),
    }
    metrics = (
        "front_shift", "front_mean_abs_dz", "front_max_abs_dz", "front_mean_abs_dz_unshifted",
        "front_max_abs_dz_unshifted", "front_speed_rel_error", "front_speed", "residual_mean_abs_dh",
        "residual_max_abs_dh", "wall_crossings",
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

    def evaluate(self, sim, history):
        T = np.array([h["T"] for h in history])
        Z = np.maximum.accumulate(np.array([h["Z"] for h in history]))  # front position is monotone
        Hs = np.array([h["H"] for h in history])
        Td, Zd = self.front[:, 0], self.front[:, 1]
        sel = Zd <= self.params["fit_z_max"]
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
            "wall_crossings": float(sim.n_wall_crossings),
        }
        if self.residual is not None:
            Tr, Hr = self.residual[:, 0], self.residual[:, 1]
            within = Tr <= T.max()
            dh = np.abs(np.interp(Tr[within], T, Hs) - Hr[within])
            out["residual_mean_abs_dh"] = float(dh.mean()) if len(dh) else math.nan
            out["residual_max_abs_dh"] = float(dh.max()) if len(dh) else math.nan
        return out


class ShapeMatch(Validator):
    """How well the fluid takes the shape of a control target (sphere keyframe, hand, letters).

    The fluid's voxel image (cells of size dx) is the half level of its colour field,
    c(x) = sum_j V_j W(x - x_j) >= 1/2 with the case's density kernel and V_j = m_j / rho_j
    (reference.control.voxels.colour_image). At each observation: IoU with the voxelised target of
    the last keyframe. Metrics, at the observation nearest to ``metric_time`` (default: the last
    keyframe time):
      iou                 voxel intersection over union with the target
      chamfer_over_dx     symmetric Chamfer distance (fluid particles vs target voxel centres) / dx
      inside_fraction     fraction of fluid particles with signed distance <= dx/2
      mass_change         |M(t) - M(0)| / M(0) over the fluid (exactly 0: particles keep their mass)
      control_overhead    CPU time in the control effect / CPU time of everything else, over the run
                          (= time with control / the same steps without it - 1, measured in one run,
                          in thread CPU time so that other processes on the machine perturb it less)
      iou_uncontrolled    iou of the same case run with the control effect removed (0: not run)
    """

    name = "shape_match"
    parameters = {
        "metric_time": Param("float", -1.0, "s", "when the shape metrics are taken (<0: last keyframe time)"),
        "compare_uncontrolled": Param("bool", True, doc="also run the case without control and report its IoU"),
    }
    metrics = ("iou", "chamfer_over_dx", "inside_fraction", "mass_change", "control_overhead", "iou_uncontrolled",
               "wall_crossings")

    def __init__(self, params, case):
        super().__init__(params, case)
        self.mass0 = None

    def _control(self, sim):
        c = next((e for e in sim.effects if e.name == "skeletal_control"), None)
        if c is None:
            raise CaseError(self.case.file, "validation.type", self.name, "shape_match needs a skeletal_control effect")
        return c

    def _target(self, sim):
        if not hasattr(self, "_target_obj"):
            from .control.targets import make_target

            spec = sorted(self.case.effect("skeletal_control")["keyframes"], key=lambda k: k["time"])[-1]
            self._target_obj = make_target(spec["target"], self.case.dim)
            self._keyframe_time = float(spec["time"])
        return self._target_obj

    def shape_metrics(self, state, spacing, kernel):
        from .control.voxels import chamfer, colour_image, iou, voxelise_inside

        target = self._target(None)
        f = state.fluid
        pts = state.position[f]
        lo, hi = target.bounds()
        lo = np.minimum(lo, pts.min(axis=0)) - 2 * spacing
        hi = np.maximum(hi, pts.max(axis=0)) + 2 * spacing
        grid = voxelise_inside(target.inside, lo, hi, spacing, self.case.dim)
        fluid = colour_image(pts, state.mass[f] / state.density[f], grid, kernel)
        inside_pts = grid.centres()[grid.mask.ravel()]
        return {
            "iou": iou(fluid, grid.mask),
            "chamfer_over_dx": chamfer(pts, inside_pts) / spacing,
            "inside_fraction": float(np.mean(target.signed_distance(pts) <= 0.5 * spacing)),
        }

    def observe(self, sim):
        f = sim.state.fluid
        if self.mass0 is None:
            self.mass0 = float(sim.state.mass[f].sum())
        out = {"t": sim.state.time, "mass": float(sim.state.mass[f].sum())}
        if not np.all(sim.state.density[f] > 0):  # before the first force evaluation
            sim.state.density[f] = sim.settings.eos.rest_density
        out.update(self.shape_metrics(sim.state, sim.spacing, sim.settings.density_kernel))
        return out

    def evaluate(self, sim, history):
        self._target(sim)
        t_m = self.params["metric_time"] if self.params["metric_time"] >= 0 else self._keyframe_time
        at = min(history, key=lambda h: abs(h["t"] - t_m))
        control = self._control(sim)
        total = getattr(sim, "cpu_seconds", math.nan)  # CPU time of the run loop, same clock as control.seconds
        out = {k: at[k] for k in ("iou", "chamfer_over_dx", "inside_fraction")}
        out["mass_change"] = abs(history[-1]["mass"] - self.mass0) / self.mass0
        out["control_overhead"] = control.seconds / (total - control.seconds) if control else math.nan
        out["iou_uncontrolled"] = self._uncontrolled_iou(t_m) if self.params["compare_uncontrolled"] else 0.0
        out["wall_crossings"] = float(sim.n_wall_crossings)
        return out

    def _uncontrolled_iou(self, t_m):
        """The same case, same initial state (also when the fluid comes from the control fit), with the
        control effect removed; its IoU at the metric time."""
        from .build import build
        from .case import Case

        data = {**self.case.data, "validation": None}
        sim = build(Case(self.case.name + "_uncontrolled", self.case.file, self.case.tier, data))
        sim.effects = [e for e in sim.effects if e.name != "skeletal_control"]
        while sim.state.time < t_m - 1e-12:
            sim.step(t_m)
        f = sim.state.fluid  # kept for the report's side-by-side view (metrics.json validator_info)
        self.extra = {**(getattr(self, "extra", None) or {}), "uncontrolled": {
            "time": float(sim.state.time), "position": sim.state.position[f].round(6).tolist()}}
        return self.shape_metrics(sim.state, sim.spacing, sim.settings.density_kernel)["iou"]


class Stability(Validator):
    """What a hard case must keep: finite values, exact mass, no wall crossing, bounded kinetic energy
    (and, after ``settle_time``, not growing), bounded density error, no collapsing time step.

    Metrics (tolerances in the case):
      nonfinite_values       non-finite entries in any observed state (0)
      mass_change            max_t |M(t) - M(0)| / M(0) of the fluid (exactly 0: masses are constants)
      wall_crossings         fluid particles through a walled side (observables.wall_crossings)
      kinetic_energy_max     max_t KE / (M U^2 / 2), U = ``reference_speed`` (m/s)
      kinetic_energy_growth  mean KE over the last third of [settle_time, end] / mean over the first third
      density_error_max      max over observations from ``density_from`` of max_i |rho_i / rho0 - 1|
      smallest_dt            the smallest step the time-step rule chose (s)
      viscous_limit_fraction steps governed by the viscous limit / all steps
    """

    name = "stability"
    parameters = {
        "reference_speed": Param("float", unit="m/s", doc="U of the kinetic-energy scale M U^2 / 2", check=positive),
        "settle_time": Param("float", -1.0, "s", "kinetic_energy_growth measured after this (< 0: not measured)"),
        "density_from": Param("float", 0.0, "s", "density_error_max measured from this time on", check=non_negative),
    }
    metrics = ("nonfinite_values", "mass_change", "wall_crossings", "kinetic_energy_max", "kinetic_energy_growth",
               "density_error_max", "smallest_dt", "viscous_limit_fraction")

    def __init__(self, params, case):
        super().__init__(params, case)
        self.mass0 = None
        self.nonfinite = 0

    def observe(self, sim):
        st = sim.state
        f = st.fluid
        mass = float(st.mass[f].sum())
        if self.mass0 is None:
            self.mass0 = mass
        self.nonfinite += int(sum(np.count_nonzero(~np.isfinite(getattr(st, k)))
                                  for k in ("position", "velocity", "density", "pressure")))
        rho0 = self.case["fluid"]["rest_density"]
        err = float(np.abs(st.density[f] / rho0 - 1.0).max()) if np.any(f) else 0.0
        return {"t": st.time, "kinetic_energy": observables.kinetic_energy(st), "mass": mass,
                "density_error": err, "max_speed": observables.max_speed(st)}

    def evaluate(self, sim, history):
        p = self.params
        t = np.array([h["t"] for h in history])
        ke = np.array([h["kinetic_energy"] for h in history])
        mass = np.array([h["mass"] for h in history])
        scale = 0.5 * self.mass0 * p["reference_speed"] ** 2
        out = {
            "nonfinite_values": float(self.nonfinite),
            "mass_change": float(np.abs(mass - self.mass0).max() / self.mass0),
            "wall_crossings": float(sim.n_wall_crossings),
            "kinetic_energy_max": float(ke.max() / scale),
            "smallest_dt": float(sim.stats.smallest_dt),
            "viscous_limit_fraction": sim.stats.limit_counts.get("viscous", 0) / max(sim.n_steps, 1),
        }
        late = t >= p["density_from"]
        out["density_error_max"] = float(max(h["density_error"] for h, m in zip(history, late) if m)) if late.any() else math.nan
        if p["settle_time"] >= 0:
            t0, t1 = p["settle_time"], t[-1]
            third = (t1 - t0) / 3.0
            first = ke[(t >= t0) & (t < t0 + third)]
            last = ke[t >= t1 - third]
            out["kinetic_energy_growth"] = float(last.mean() / first.mean()) if first.size and first.mean() > 0 else math.nan
        return out


class DropletOscillation(Stability):
    """A 2D or 3D droplet started as an ellipse (ellipsoid) oscillates in its n = 2 mode. Rayleigh (1879),
    Lamb (1932 §275): 2D (a cylinder) omega^2 = n (n^2 - 1) sigma / (rho R^3) = 6 sigma / (rho R^3);
    3D omega^2 = n (n - 1) (n + 2) sigma / (rho R^3) = 8 sigma / (rho R^3). The period is measured from
    the zero crossings of the deformation D = (I_xx - I_yy) / (I_xx + I_yy) of the particles' second
    moments, after ``skip_time``.

    Extra metrics: period_rel_error |T - T_Rayleigh| / T_Rayleigh; deformation_amplitude_ratio (last
    half-period's |D| peak / the first one: < 1 when viscosity damps, > 1 when it grows)."""

    name = "droplet_oscillation"
    parameters = {
        **Stability.parameters,
        "radius": Param("float", unit="m", doc="R of the circle (sphere) of equal area (volume)", check=positive),
        "surface_tension": Param("float", unit="N/m", doc="sigma, as in the surface-tension effect", check=positive),
        "skip_time": Param("float", 0.0, "s", "zero crossings before this are ignored", check=non_negative),
    }
    metrics = Stability.metrics + ("period_rel_error", "period", "rayleigh_period", "deformation_amplitude_ratio")

    def observe(self, sim):
        out = super().observe(sim)
        x = sim.state.position[sim.state.fluid]
        c = x.mean(axis=0)
        ixx, iyy = float(((x[:, 0] - c[0]) ** 2).sum()), float(((x[:, 1] - c[1]) ** 2).sum())
        out["deformation"] = (ixx - iyy) / (ixx + iyy)
        return out

    def rayleigh_period(self) -> float:
        p = self.params
        rho = self.case["fluid"]["rest_density"]
        factor = 6.0 if self.case.dim == 2 else 8.0
        return 2.0 * math.pi / math.sqrt(factor * p["surface_tension"] / (rho * p["radius"] ** 3))

    def evaluate(self, sim, history):
        out = super().evaluate(sim, history)
        t = np.array([h["t"] for h in history])
        d = np.array([h["deformation"] for h in history])
        keep = t >= self.params["skip_time"]
        t, d = t[keep], d[keep]
        sign = np.sign(d)
        idx = np.flatnonzero(sign[:-1] * sign[1:] < 0)
        crossings = t[idx] - d[idx] * (t[idx + 1] - t[idx]) / (d[idx + 1] - d[idx])
        t_r = self.rayleigh_period()
        out["rayleigh_period"] = t_r
        if len(crossings) >= 3:
            period = 2.0 * float(np.mean(np.diff(crossings)))
            out["period"] = period
            out["period_rel_error"] = abs(period - t_r) / t_r
            first = np.abs(d[t <= crossings[0]]).max()
            last = np.abs(d[t >= crossings[-2]]).max()
            out["deformation_amplitude_ratio"] = float(last / first) if first > 0 else math.nan
        else:
            out["period"] = out["period_rel_error"] = out["deformation_amplitude_ratio"] = math.nan
        return out


TIME_LABELS = ("early", "mid", "steady")


class ChannelFlowSeries(Validator):
    """Transient plane Poiseuille or Couette flow (Morris, Fox & Zhu 1997) against the series solution,
    with py-pde's grid solution of du/dt = nu d^2u/dy^2 + F beside it (reference.eulerian).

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
    parameters = {
        "flow": Param("str", doc="poiseuille or couette", choices=("poiseuille", "couette")),
        "channel_width": Param("float", unit="m", doc="L: walls at y = lower, lower + L", check=positive),
        "wall_y": Param("float", 0.0, "m", "y of the lower wall"),
        "kinematic_viscosity": Param("float", unit="m^2/s", check=positive),
        "body_force": Param("float", 0.0, "m/s^2", "F along x (Poiseuille)"),
        "wall_speed": Param("float", 0.0, "m/s", "V0 of the upper wall (Couette)"),
        "times": Param("floats", doc="three comparison times (s): early, mid, steady"),
        "grid_cells": Param("floats", [16.0, 32.0, 64.0], doc="py-pde grid sizes across the channel"),
    }
    metrics = tuple(f"{p}_{label}" for p in ("rms_error", "max_error", "grid_rms_error", "grid_max_error")
                    for label in TIME_LABELS) + ("grid_order", "grid_wall_seconds", "wall_crossings")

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

    def evaluate(self, sim, history):
        from . import eulerian

        p = self.params
        out = {}
        t_obs = np.array([h["t"] for h in history])
        for label, target in zip(TIME_LABELS, p["times"]):
            k = int(np.argmin(np.abs(t_obs - target)))
            h = history[k]
            out[f"rms_error_{label}"], out[f"max_error_{label}"] = self.errors(h["y"], h["u"], h["t"])
        steady_rms, table = [], []
        cells = [int(c) for c in p["grid_cells"]]
        for n in cells:
            y, fields, seconds = eulerian.channel_flow(p["flow"], p["channel_width"], p["kinematic_viscosity"],
                                                       p["body_force"], p["wall_speed"], p["times"], n)
            errs = [self.errors(y + p["wall_y"], u, t) for t, u in fields]
            steady_rms.append(errs[-1][0])
            table.append({"cells": n, "wall_seconds": seconds, "compile_seconds": eulerian.compile_seconds.get(n),
                          "times": [t for t, _ in fields],
                          "errors": {**{f"rms_error_{lab}": e[0] for lab, e in zip(TIME_LABELS, errs)},
                                     **{f"max_error_{lab}": e[1] for lab, e in zip(TIME_LABELS, errs)}}})
        for label, (rms, mx) in zip(TIME_LABELS, errs):  # the finest grid (the last one solved)
            out[f"grid_rms_error_{label}"], out[f"grid_max_error_{label}"] = rms, mx
        out["grid_order"] = eulerian.observed_order(cells, steady_rms)
        out["wall_crossings"] = float(sim.n_wall_crossings)
        out["grid_wall_seconds"] = seconds
        self.extra = {"grid": table, "grid_y": (y + p["wall_y"]).tolist(),
                      "grid_profiles": [(t, u.tolist()) for t, u in fields]}
        return out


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

    def evaluate(self, sim, history):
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


class DiffusionGaussian(Validator):
    """A Gaussian blob of a passive scalar diffusing on the periodic square (static particles):
    T(x, t) = A (w0^2 / w(t)^2)^(d/2) exp(-|x - c|^2 / (2 w(t)^2)),  w(t)^2 = w0^2 + 2 D t
    (the free-space solution; the periodic images are below 1e-30 for the declared sizes). py-pde's
    DiffusionPDE on the same square at ``grid_cells`` beside it (reference.eulerian).

    Metrics: l2_error (relative L2 over the particles at the end), peak_rel_error, scalar_total_change
    (|sum V T - sum V T(0)| / sum V T(0)), grid_l2_error (the finest grid), grid_order, grid_wall_seconds."""

    name = "diffusion_gaussian"
    parameters = {
        "diffusivity": Param("float", unit="m^2/s", check=positive),
        "amplitude": Param("float", 1.0),
        "center": Param("vector", unit="m"),
        "width": Param("float", unit="m", doc="w0", check=positive),
        "length": Param("float", unit="m", doc="side of the periodic square (from the domain lower corner 0)", check=positive),
        "grid_cells": Param("floats", [32.0, 64.0, 128.0]),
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

    def evaluate(self, sim, history):
        from . import eulerian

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
            x, y, fields, seconds = eulerian.diffusion(p["diffusivity"], p["length"],
                                                      lambda x, y: self.exact(np.stack([x, y], -1), 0.0), [t], n)
            tg, T = fields[-1]
            e = self.exact(np.stack([x, y], -1), tg)
            errors.append(float(np.sqrt(np.sum((T - e) ** 2) / np.sum(e**2))))
            table.append({"cells": n, "t": tg, "wall_seconds": seconds, "compile_seconds": eulerian.compile_seconds.get(n * n),
                          "errors": {"l2_error": errors[-1], "peak_rel_error": abs(float(T.max()) - float(e.max())) / float(e.max())}})
        out["grid_l2_error"], out["grid_order"], out["grid_wall_seconds"] = errors[-1], eulerian.observed_order(cells, errors), seconds
        mid = np.abs(x[:, 0] - p["center"][0]).argmin()  # the grid column through the centre, for the figure
        self.extra = {"grid": table, "grid_y": y[mid].tolist(), "grid_profile": T[mid].tolist()}
        return out


class AdvectionTransport(Validator):
    """A blob of smoke density carried by a prescribed divergence-free flow for a full period T, after
    which the exact field equals the initial one; at T/2 the exact field is the initial one traced back
    along the flow (eulerian.transported_exact: for the reversing vortex, the thin filament). The SPH
    side: particles carry the density (state.scalar) along RK4 trajectories; their volumes are constant,
    so mass (sum V c) and peak are conserved exactly. The grid side: py-pde's dc/dt = -div(u c) at each of
    ``grid_cells`` (central differences and Runge-Kutta steps; reference.eulerian).

    Metrics (SPH, at T): mass_change, peak_loss (the largest 1 - max c / max c(0) observed), l2_error (particles, against the
    exact field at their positions), sph_grid_l2_error (the particles' field on the finest grid by
    Shepard interpolation, against the exact field: what a reader of the SPH field on a grid sees).
    Grid (finest): grid_mass_change, grid_peak_loss, grid_l2_error at T, and grid_peak_loss_mid,
    grid_l2_error_mid at T/2; grid_wall_seconds. Every grid size in validator_info.

    A central-difference scheme adds no numerical diffusion, only dispersion; and for the reversing
    vortex (u(T - t) = -u(t)) its errors of the first half are undone in the second, so the mid-time
    numbers are the ones that show what the grid loses on the filament."""

    name = "advection_transport"
    parameters = {
        "amplitude": Param("float", 1.0),
        "center": Param("vector", unit="m"),
        "width": Param("float", unit="m", check=positive),
        "length": Param("float", 1.0, "m", "side of the periodic square", check=positive),
        "grid_cells": Param("floats", [32.0, 64.0, 128.0]),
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

    def evaluate(self, sim, history):
        from scipy.spatial import cKDTree

        from . import eulerian
        from .smoothing_kernels import make_kernel

        p = self.params
        st = sim.state
        f = st.fluid
        x = st.position[f]
        c = st.scalar[f]
        exact = self.initial(x[:, 0], x[:, 1])
        out = {"mass_change": abs(float(np.sum(self.volume * c)) - self.mass0) / self.mass0,
               "peak_loss": max(1.0 - float(c.max()) / self.peak0, max(1.0 - h["peak"] / self.peak0 for h in history)),
               "l2_error": float(np.sqrt(np.sum((c - exact) ** 2) / np.sum(exact**2)))}
        flow = next(e for e in sim.effects if hasattr(e, "expressions"))
        ux, uy = flow.expressions()
        L, T = p["length"], st.time
        table = []
        for n in [int(v) for v in p["grid_cells"]]:
            gx, gy, fields, seconds = eulerian.advection(ux, uy, L, self.initial, [0.5 * T, T], n,
                                                         u_max=flow.speed_bound(L))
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


VALIDATORS: dict[str, type[Validator]] = {
    v.name: v for v in (FreeFallExact, HydrostaticExact, DamBreakMartinMoyce, ShapeMatch, Stability,
                        DropletOscillation, ChannelFlowSeries, TaylorGreenDecay,
                        DiffusionGaussian, AdvectionTransport)
}
