"""Skeletal-particle control (the paper §4.2; Thürey et al. 2006; equations.md §5).

Skeletal (control) particles c, at x_c with velocity v_c and cut-off radius h_c = kappa h_i from the
RBF fit (A11, kappa = 2), move along keyframes or scripted paths (reference.control.motion). They are
not SPH particles: they live in this effect. With W the normalised poly6 kernel (2D/3D constants of
equations.md §3.1) and w^ = W / W(0) = (1 - r^2/h_c^2)^3 its dimensionless falloff (A2, A3):

  coverage (S20)   alpha_c = 1 - min(1, sum_i V_i W(|x_c - x_i|, h_c)),        V_i = m_i / rho_i
  attraction (S21) a^a_i = W_a sum_c alpha_c w^_ci (x_c - x_i) / |x_c - x_i|     W_a in m/s^2
  velocity (S22)   a^v_i = W_v sum_c w^_ci (v_c - u_i)                            W_v in 1/s

with u_i = v_i in the paper's plain form, or u_i = v~_i, the Shepard-filtered fluid velocity over the
radius h_f = filter_factor x support (Thürey's detail-preserving form, A4 (a)): only the coarse
velocity is steered. Time-step limit of the explicit velocity force: dt W_v max_i sum_c s_c w^_ci <= 1.
Control acts for start_time <= t < release_time (after it the fluid is left to the other effects).

Weighting (``weighting``): "uniform" gives every skeletal particle the global W_a and W_v (s_c = 1, the
form of Thürey et al. 2006); "fitted" is the paper's §4.1 ("the optimum weights ... are assigned to the
SPH system"): each skeletal particle's forces are scaled by its fitted RBF weight relative to the rest
density, s_c = W_c(t) / rho0, so a particle the fit gives zero weight pulls with nothing. W_c(t)
interpolates between keyframes as the positions do (reference.control.motion).

RBF shape force (``field_weight`` W_f, m/s^2; 0: off): the skeleton's own fitted density model
(paper §4.1) as the shape. With the fitted radii r_c = h_c / kappa and weights W_c(t) carried by the
motion,

  rho^(x) = sum_c W_c exp(-|x - x_c|^2 / r_c^2),   grad rho^ = sum_c 2 W_c exp(...) (x_c - x) / r_c^2,

a fluid particle below the level l rho0 (``field_level`` l, default 1/2: the half level, as the colour
field's) is pushed up the gradient, with the first-order distance to the level phi^ = (l rho0 - rho^) /
|grad rho^| (m) in the confinement's form below:

  a^f_i = W_f min(1, (phi^_i + dx/2) / dx) grad rho^_i / |grad rho^_i|      for phi^_i + dx/2 > 0.

Terms beyond 3 r_c are dropped (exp(-9) ~ 1e-4 of a centre's peak). It reads only what the skeleton and
its fit carry, so it moves with the skeleton and acts in every phase of the motion.

Methods (``method``, required; each row of the page names the one that produced it):
  published        the paper as written: fitted weights, attraction and velocity forces, nothing else
                   (the suite also checks its SPH is Müller 2003's)
  skeletal         anything the skeleton and its fit carry (the RBF shape force, contour particles,
                   either weighting, any gains); never the target's geometry while stepping
  distance_field   the skeletal forces plus the confinement below, which reads the target's signed
                   distance every step: distance-field feedback (as in level-set liquid control, e.g.
                   Shi & Yu 2005), not skeletal control; an upper bound beside the others
  volume_sampling  Thürey et al. 2006's baseline: control particles through the target's volume, uniform
                   gains, no fit and no other force

Confinement (distance_field only; ``confinement_weight`` W_s > 0): the keyframe's target itself,
through its signed distance phi (m, < 0 inside), holds the fluid in the shape. A fluid particle outside
the shape is pushed back along the distance's gradient,

  a^s_i = W_s b(t) min(1, phi'_i / dx) (-grad phi_i / |grad phi_i|)      for phi'_i > 0, else 0,

with phi' = phi + dx/2 (a particle stands for the cell of side dx around it, so its centre is held dx/2
inside the surface, as the lattice that fills the target places it; the push reaches W_s one spacing
farther out) and grad phi by central differences of step dx/4. The shape is the next keyframe's target.
b(t) = 1 while a keyframe's shape is held (two successive keyframes with the same target, and after the
last keyframe); b = 0 while the skeleton moves from one shape to another (confining the fluid to the
next shape early flings it ahead of the skeleton). Under scripted paths each group carries its part of
the target along its path (a point belongs to the group of its nearest skeletal particle), b = 1.
"""

from __future__ import annotations

import json
import time

import numpy as np
from scipy.spatial import cKDTree  # filtered velocity neighbours

from ..control.motion import KeyframeMotion, PathMotion
from ..control.pipeline import groups_of, skeletonise, spacing_for_count, volume_sampling
from ..control.targets import make_target
from ..params import EffectParamError, Param, non_negative, positive
from .base import Effect


# A keyframe's skeleton and RBF fit are a pure function of its target and the parameters above: a process
# that builds the same case again (a companion run without control, an equivalence test) reuses them.
# The skeletons are never modified (the motion copies their positions). This is the memo of a simulation
# built without one of its own (SimulationInfo.fit_cache); nothing outside this module replaces it.
PROCESS_FITS: dict[str, object] = {}

METHODS = ("published", "skeletal", "distance_field", "volume_sampling")
FIELD_CUTOFF = 3.0  # RBF terms beyond FIELD_CUTOFF r_c are dropped (exp(-9) ~ 1e-4 of the peak)


def check_method(p: dict) -> None:
    """Refuse a parameter set its ``method`` does not allow (module doc): the target's geometry while
    stepping only under distance_field; volume placement only under volume_sampling; the published method
    and the baseline with none of the suite's additions."""
    method = p["method"]
    rules = [
        ("confinement_weight", p["confinement_weight"] > 0, method == "distance_field",
         "the confinement reads the target's geometry while stepping: method = \"distance_field\" only"),
        ("confinement_weight", p["confinement_weight"] <= 0, method != "distance_field",
         "method = \"distance_field\" needs a confinement_weight > 0"),
        ("placement", p["placement"] == "volume", method == "volume_sampling",
         "volume placement is the baseline: method = \"volume_sampling\" only"),
        ("placement", p["placement"] != "volume", method != "volume_sampling",
         "method = \"volume_sampling\" places its particles through the volume (placement = \"volume\")"),
        ("field_weight", p["field_weight"] > 0, method in ("skeletal", "distance_field"),
         "the RBF shape force is the suite's skeletal extension, not part of the published method or the baseline"),
        ("weighting", p["weighting"] != "fitted", method != "published",
         "the published method scales each skeletal particle by its fitted weight (weighting = \"fitted\")"),
        ("weighting", p["weighting"] != "uniform", method != "volume_sampling",
         "volume sampling has no fit: weighting = \"uniform\""),
    ]
    for key, applies, allowed, reason in rules:
        if applies and not allowed:
            raise EffectParamError(key, p[key], f"{reason} (method = {method!r})")


def _checked_keyframe_times(keyframes: list) -> list[float]:
    """The keyframes' times (s), once each has a finite time and a target table, strictly increasing."""
    if not keyframes:
        raise EffectParamError("keyframes", [], "at least one keyframe is needed")
    for n, k in enumerate(keyframes):
        for key in ("time", "target"):
            if key not in k:
                raise EffectParamError(f"keyframes[{n}].{key}", "<missing>", "required key is missing")
        if isinstance(k["time"], bool) or not isinstance(k["time"], (int, float)) or not np.isfinite(k["time"]):
            raise EffectParamError(f"keyframes[{n}].time", k["time"], "expected a finite number (s)")
        if not isinstance(k["target"], dict) or "type" not in k["target"]:
            raise EffectParamError(f"keyframes[{n}].target", k["target"], "expected a table with a type")
    times = [float(k["time"]) for k in keyframes]
    if times != sorted(times) or len(set(times)) != len(times):
        raise EffectParamError("keyframes.time", times, "keyframe times must be strictly increasing")
    return times


class SkeletalControl(Effect):
    name = "skeletal_control"
    parameters = {
        "keyframes": Param("tables", doc="[{time (s), target {type, ...}}], at least one"),
        "paths": Param("tables", [], doc="[{group, offsets [[m..]..], start (s), end (s)}]: scripted paths"),
        "attraction_weight": Param("float", unit="m/s^2", doc="W_a", check=non_negative),
        "velocity_weight": Param("float", unit="1/s", doc="W_v", check=non_negative),
        "mode": Param("str", "plain", choices=("plain", "detail_preserving")),
        "weighting": Param("str", "uniform", doc="s_c: uniform (1) or fitted (W_c / rho0, the paper)",
                           choices=("uniform", "fitted")),
        "method": Param("str", doc="the control method this row runs (module doc)", choices=METHODS),
        "confinement_weight": Param("float", 0.0, "m/s^2", "W_s of the confinement (distance_field only)",
                                    check=non_negative),
        "field_weight": Param("float", 0.0, "m/s^2", "W_f of the RBF shape force (0: off)", check=non_negative),
        "field_level": Param("float", 0.5, doc="l: the RBF shape is rho^ >= l rho0",
                             check=lambda v: None if 0 < v < 1 else "must lie in (0, 1)"),
        "easing": Param("str", "linear", doc="keyframe interpolation", choices=("linear", "smoothstep")),
        "filter_factor": Param("float", 2.0, doc="h_f / support radius for the filtered velocity", check=positive),
        "kappa": Param("float", 2.0, doc="h_c = kappa h_i", check=positive),
        "voxel_spacing": Param("float", 0.0, "m", "voxel size of the targets (0: the particle spacing)", check=non_negative),
        "max_arc_spacing": Param("float", unit="m", doc="L_max", check=positive),
        "min_arc_length": Param("float", 0.0, "m", "L_min", check=non_negative),
        "contour_spacing": Param("float", 0.0, "m", "d_c (0: no contour particles)", check=non_negative),
        "prune_length": Param("float", 0.0, "m", "leaf arcs shorter than this are pruned", check=non_negative),
        "fit_radii": Param("bool", True, doc="joint SLSQP fit of the RBF radii"),
        "fit_mass": Param("str", "free", doc="free (the paper) or conserved: the fit keeps the target's mass, so the "
                          "counts n_i sum to its lattice cells (reference.control.rbf)", choices=("free", "conserved")),
        "placement": Param("str", "skeleton", doc="skeleton (the paper) or volume (Thürey et al. 2006's "
                           "volume sampling, the baseline: reference.control.pipeline)", choices=("skeleton", "volume")),
        "volume_spacing": Param("float", 0.0, "m", "lattice spacing of volume sampling (0: max_arc_spacing)",
                                check=non_negative),
        "volume_count": Param("str", "lattice", doc="lattice (the lattice of volume_spacing) or skeleton (the spacing "
                              "whose samples match the skeleton's particle count)", choices=("lattice", "skeleton")),
        "reeb_axis": Param("int", -1, doc="height axis of the Reeb graph (-1: the principal axis)",
                           check=lambda v: None if v >= -1 else "must be -1 or an axis index"),
        "start_time": Param("float", 0.0, "s", check=non_negative),
        "release_time": Param("float", float("inf"), "s", "control stops at this time"),
    }

    def __init__(self, params, info):
        super().__init__(params, info)
        p = params
        self._fits = info.fit_cache if getattr(info, "fit_cache", None) is not None else PROCESS_FITS
        self.W_a, self.W_v = p["attraction_weight"], p["velocity_weight"]
        check_method(p)
        self.method = p["method"]
        self.W_s = p["confinement_weight"]
        self.W_f, self.field_level = p["field_weight"], p["field_level"]
        self.spacing, self.support_radius = info.spacing, info.support_radius
        self.fitted = p["weighting"] == "fitted"
        self.rest_density = info.rest_density
        self.detail_preserving = p["mode"] == "detail_preserving"
        self.filter_radius = p["filter_factor"] * info.support_radius
        spacing = p["voxel_spacing"] or info.spacing
        times = _checked_keyframe_times(p["keyframes"])
        self.skeletons = []
        self.fits_reused = 0  # keyframes whose skeleton and fit this process had made already (no set-up cost here)
        for n, k in enumerate(p["keyframes"]):
            self.skeletons.append(self._keyframe_skeleton(n, k, p, info, spacing))
        radii = [s.fit.control_radii(p["kappa"]) for s in self.skeletons]
        weights = [s.fit.weights for s in self.skeletons]
        if p["paths"]:
            last = self.skeletons[-1]
            groups = groups_of(last.particles.position, last.grid)
            self.motion = PathMotion(last.particles.position, radii[-1], groups, p["paths"], weights[-1])
        else:
            self.motion = KeyframeMotion(times, [s.particles.position for s in self.skeletons], radii, p["easing"],
                                         weights)
        self.keyframe_times = times
        self.start_time, self.release_time = p["start_time"], p["release_time"]
        self.seconds = 0.0  # CPU time (this thread) spent in this effect: the control overhead
        self._kernel_constant = (4.0 / np.pi) if info.dim == 2 else (315.0 / (64.0 * np.pi))  # poly6, see _normalised_poly6

    def _keyframe_skeleton(self, n: int, k: dict, p: dict, info, spacing: float):
        """Keyframe n's skeleton and RBF fit (or its volume sampling), from the fit cache when it holds them."""
        try:
            args = (spacing, info.rest_density, p["max_arc_spacing"], p["min_arc_length"],
                    p["contour_spacing"] or None, p["prune_length"], p["fit_radii"])
            conserve = p["fit_mass"] == "conserved"
            axis = None if p["reeb_axis"] < 0 else p["reeb_axis"]
            volume = p["placement"] == "volume"
            lattice = p["volume_spacing"] or p["max_arc_spacing"]
            skeleton_key = json.dumps([k["target"], info.dim, args, axis, conserve], sort_keys=True, default=str)
            if volume and p["volume_count"] == "skeleton":  # as many samples as the skeleton has particles
                count = self._built(skeleton_key, lambda t: skeletonise(t, *args, axis=axis, conserve_mass=conserve),
                                    k["target"], info.dim).particles.n
                lattice = json.dumps(["count", count])
            key = json.dumps([k["target"], info.dim, args, axis, conserve] + (["volume", lattice] if volume else []),
                             sort_keys=True, default=str)
            self.fits_reused += key in self._fits
            if volume:
                build = (lambda t: volume_sampling(t, spacing, info.rest_density, spacing_for_count(t, count, spacing))) \
                    if p["volume_count"] == "skeleton" else (lambda t: volume_sampling(t, spacing, info.rest_density, lattice))
            else:
                build = lambda t: skeletonise(t, *args, axis=axis, conserve_mass=conserve)  # noqa: E731
            return self._built(key, build, k["target"], info.dim)
        except KeyError as exc:
            raise EffectParamError(f"keyframes[{n}].target", k["target"], f"missing key {exc}") from None
        except (ValueError, TypeError, FileNotFoundError, OSError) as exc:
            raise EffectParamError(f"keyframes[{n}].target", k["target"], str(exc)) from None

    def _built(self, key: str, build, spec: dict, dim: int):
        """The skeleton memoised under ``key`` (in the simulation's fit cache), built from ``spec`` if absent."""
        if key not in self._fits:
            target = make_target(spec, dim)
            if target.dim != dim:
                raise ValueError(f"a {target.dim}D target in a {dim}D case")
            self._fits[key] = build(target)
        return self._fits[key]

    def info(self, fluid_mass: float) -> dict:
        """Per keyframe: Reeb graph, skeletal particles, RBF fit (lambda, timings, solver agreement)
        and the fluid particles the fit says each keyframe carries (sum of n_i)."""
        out = []
        for t, sk in zip(sorted(k["time"] for k in self.params["keyframes"]), self.skeletons):
            a = sk.fit.agreement
            g = sk.graph
            out.append({
                "time": t, "target": sk.target.name,
                "reeb_nodes": len(g.nodes) if g else 0, "reeb_arcs": len(g.arcs) if g else 0,
                "reeb_loops": g.n_loops if g else 0,
                "reeb_maxima": g.count("maximum") if g else 0, "reeb_minima": g.count("minimum") if g else 0,
                "skeletal_particles": int(sk.particles.n),
                "skeletal_nodes_arcs_contours": [int(np.count_nonzero(sk.particles.origin == k)) for k in (0, 1, 2)],
                "volume_samples": int(np.count_nonzero(sk.particles.origin == 3)),
                "rbf_lambda": sk.fit.lam, "rbf_samples": sk.fit.n_samples,
                "ridge_negative_weights": sk.fit.negative_ridge_weights,
                "objective_rel_diff": a.objective_rel_diff,
                "weight_diff_cvxpy": a.max_weight_diff_cvxpy, "weight_diff_nnls": a.max_weight_diff_nnls,
                "fluid_particles_from_fit": float(sk.fit.particle_counts(fluid_mass).sum()),
                "zero_weight_particles": int(np.count_nonzero(sk.fit.weights <= 1e-9 * sk.fit.weights.max())),
                "target_lattice_cells": int(sk.grid.mask.sum()),
                "control_radius_range": [float(sk.fit.control_radii(self.params["kappa"]).min()),
                                         float(sk.fit.control_radii(self.params["kappa"]).max())],
                "seconds": sk.timings,  # of the fit when it was made (see fits_reused)
                "skeletal_positions": sk.particles.position.tolist(),
                "skeletal_origin": sk.particles.origin.tolist(),
            })
        return {"keyframes": out, "control_particles": int(self.motion.n), "mode": self.params["mode"],
                "method": self.method, "weighting": self.params["weighting"], "confinement_weight": self.W_s,
                "field_weight": self.W_f,
                "placement": self.params["placement"],
                "setup_seconds_per_keyframe": [float(sum(v for k, v in sk.timings.items() if k in
                                                         ("reeb_graph", "placement", "rbf_fit_total")))
                                               for sk in self.skeletons],
                "fits_reused": self.fits_reused,
                "control_seconds": self.seconds}

    def state_dict(self) -> dict:
        return {"seconds": self.seconds}  # the motion is a function of time; the pair cache lives one step

    def load_state_dict(self, d: dict) -> None:
        self.seconds = d.get("seconds", 0.0)

    def initial_density(self, x: np.ndarray) -> np.ndarray:
        """The fitted RBF density rho^(x) of the skeletal particles at the start (kg/m^3): the first
        keyframe's fit, or for scripted paths the last keyframe's fit moved to the paths' start."""
        if isinstance(self.motion, PathMotion):
            fit = self.skeletons[-1].fit
            centres, _, _ = self.motion.state(self.start_time)
            from ..control.rbf import design_matrix

            return design_matrix(np.asarray(x, float), centres, fit.radii) @ fit.weights
        return self.skeletons[0].fit.density(x)

    def initial_fit(self):
        """The RBF fit that describes the fluid at the start (see initial_density)."""
        return self.skeletons[-1].fit if isinstance(self.motion, PathMotion) else self.skeletons[0].fit

    def initial_bounds(self):
        centres, _, radii = self.motion.state(self.start_time)
        reach = 2.0 * float(np.max(radii)) / self.params["kappa"]
        return centres.min(axis=0) - reach, centres.max(axis=0) + reach

    def active(self, t: float) -> bool:
        return self.start_time <= t < self.release_time

    def _normalised_poly6(self, r, h):
        """Normalised poly6 W(r, h) (1/m^d): 4/(pi h^8)(h^2-r^2)^3 in 2D, 315/(64 pi h^9)(h^2-r^2)^3 in 3D."""
        return self._poly6_peak(h) * np.clip(1.0 - (r / h) ** 2, 0.0, None) ** 3

    def _poly6_peak(self, h):
        """W(0, h) = 4/(pi h^2) (2D), 315/(64 pi h^3) (3D), so that W = W(0) w^."""
        return self._kernel_constant / h**self.dim

    def control_pairs(self, ctx):
        """(x_c, v_c, h_c, c, i, [x_c - x_i per axis], distance, falloff w^) for control particles c
        and fluid particles i within h_c; built once per StepContext."""
        cached = getattr(self, "_pairs_cache", None)
        if cached is not None and cached[0] is ctx:
            return cached[1]
        result = self._control_pairs(ctx)
        self._pairs_cache = (ctx, result)
        return result

    @staticmethod
    def pairs_within(xc: np.ndarray, hc: np.ndarray, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(c, j): every control particle c and point x_j with |x_c - x_j| < h_c. Skeletal particles are
        few (tens to hundreds), so every distance is computed directly, in chunks of points that keep the
        temporary arrays below ~1e6 entries (a variant may compile this)."""
        chunk = max(1, 1_000_000 // max(len(xc), 1))
        cs, js = [], []
        for start in range(0, len(x), chunk):
            block = x[start:start + chunk]
            d2 = sum((xc[:, k, None] - block[None, :, k]) ** 2 for k in range(x.shape[1]))  # |x_c - x_j|^2
            c, j = np.nonzero(d2 < hc[:, None] ** 2)
            cs.append(c)
            js.append(j + start)
        return np.concatenate(cs), np.concatenate(js)

    def _control_pairs(self, ctx):
        xc, vc, hc = self.motion.state(ctx.state.time)
        fluid = np.flatnonzero(ctx.state.fluid)
        x = ctx.state.position[fluid]
        c, j = self.pairs_within(xc, hc, x)
        # per-axis 1-D arrays (numpy is slow on trailing axes of length 2 or 3)
        d = [xc[c, k] - x[j, k] for k in range(self.dim)]  # x_c - x_i
        dist2 = sum(dk * dk for dk in d)
        q = 1.0 - dist2 / hc[c] ** 2
        w_hat = q * q * q
        return xc, vc, hc, c, fluid[j], d, np.sqrt(dist2), w_hat

    def filtered_velocity(self, ctx, particles: np.ndarray) -> np.ndarray:
        """Shepard average v~_i = sum_j V_j v_j W_ij / sum_j V_j W_ij over radius h_f (fluid only)."""
        st = ctx.state
        fluid = np.flatnonzero(st.fluid)
        tree = cKDTree(st.position[fluid])
        volume = st.mass / ctx.density
        out = np.zeros((len(particles), self.dim))
        for n, (i, neigh) in enumerate(zip(particles, tree.query_ball_point(st.position[particles], r=self.filter_radius))):
            j = fluid[np.asarray(neigh)]
            r = np.linalg.norm(st.position[j] - st.position[i], axis=1)
            w = volume[j] * self._normalised_poly6(r, self.filter_radius)
            out[n] = (w[:, None] * st.velocity[j]).sum(axis=0) / w.sum()
        return out

    def scales(self, t: float) -> np.ndarray:
        """s_c: 1 (uniform weighting) or W_c(t) / rho0 (fitted weighting, the paper)."""
        if self.fitted:
            return self.motion.weights_at(t) / self.rest_density
        return np.ones(self.motion.n)

    def _confinement_setup(self):
        """The keyframes' targets and their specs (to tell a held shape from a change), once."""
        if getattr(self, "_shape", None) is None:
            frames = sorted(self.params["keyframes"], key=lambda k: k["time"])
            self._shape = {"targets": [sk.target for sk in self.skeletons],
                           "specs": [json.dumps(k["target"], sort_keys=True) for k in frames]}
        return self._shape

    def held_shape(self, x: np.ndarray, t: float):
        """(target, points, b(t)): the shape the confinement holds at time t, the points x expressed in
        that target's frame, and the blend b (module doc). Under paths a point belongs to the group of
        its nearest skeletal particle and is moved back by that group's offset."""
        shape = self._confinement_setup()
        if isinstance(self.motion, PathMotion):
            moved, _, _ = self.motion.state(t)
            _, near = cKDTree(moved).query(x)
            return shape["targets"][-1], x - (moved - self.motion.final)[near], 1.0
        times = self.motion.times
        if len(times) == 1 or t >= times[-1]:
            return shape["targets"][-1], x, 1.0
        k, _, _ = self.motion._segment(t)
        held = shape["specs"][k] == shape["specs"][k + 1] or t <= times[0]
        return shape["targets"][k + 1], x, 1.0 if held else 0.0

    def coverage_deficits(self, x: np.ndarray, volume: np.ndarray, t: float) -> np.ndarray:
        """alpha_c = 1 - min(1, sum_i V_i W(|x_c - x_i|, h_c)) (S20) of every skeletal particle at time t,
        for fluid points x of volumes V (m^d)."""
        xc, _, hc = self.motion.state(t)
        c, j = self.pairs_within(xc, hc, x)
        q = 1.0 - ((xc[c] - x[j]) ** 2).sum(axis=1) / hc[c] ** 2
        coverage = np.bincount(c, weights=volume[j] * q**3, minlength=len(xc)) * self._poly6_peak(hc)
        return 1.0 - np.minimum(1.0, coverage)

    def field_state(self, t: float):
        """(x_c, r_c, W_c) of the skeleton's RBF density model at time t: the fitted radii are the control
        radii / kappa."""
        xc, _, hc = self.motion.state(t)
        return xc, hc / self.params["kappa"], self.motion.weights_at(t)

    def field(self, x: np.ndarray, t: float) -> tuple[np.ndarray, np.ndarray]:
        """(rho^, grad rho^) at the points x (kg/m^3, kg/m^4; module doc), from the skeleton alone."""
        xc, rc, wc = self.field_state(t)
        c, j = self.pairs_within(xc, FIELD_CUTOFF * rc, x)
        d = xc[c] - x[j]  # x_c - x
        e = wc[c] * np.exp(-np.einsum("ij,ij->i", d, d) / rc[c] ** 2)
        rho = np.bincount(j, weights=e, minlength=len(x))
        grad = np.stack([np.bincount(j, weights=2.0 * e * d[:, k] / rc[c] ** 2, minlength=len(x))
                         for k in range(self.dim)], axis=1)
        return rho, grad

    def shape_force(self, x: np.ndarray, t: float) -> np.ndarray:
        """a^f (m/s^2) at the points x (the RBF shape force, module doc); zero where W_f = 0."""
        a = np.zeros_like(x)
        if self.W_f <= 0 or not len(x):
            return a
        rho, grad = self.field(x, t)
        norm = np.linalg.norm(grad, axis=1)
        gap = self.field_level * self.rest_density - rho  # > 0 below the level
        out = np.flatnonzero((norm > 0) & (gap > -0.5 * self.spacing * norm))  # phi^ + dx/2 > 0
        phi = gap[out] / norm[out] + 0.5 * self.spacing
        a[out] = (self.W_f * np.minimum(1.0, phi / self.spacing) / norm[out])[:, None] * grad[out]
        return a

    def confinement(self, x: np.ndarray, t: float) -> np.ndarray:
        """a^s (m/s^2) at the points x (see the module doc); zero where W_s = 0."""
        a = np.zeros_like(x)
        if self.W_s <= 0 or not len(x):
            return a
        target, p, blend = self.held_shape(x, t)
        if blend <= 0:
            return a
        # phi' = phi + dx/2: a particle's centre stays dx/2 inside, its cell (not its centre) meets the surface
        phi = target.signed_distance(p) + 0.5 * self.spacing
        out = np.flatnonzero(phi > 0)
        if not len(out):
            return a
        eps = 0.25 * self.spacing
        grad = np.empty((len(out), self.dim))
        for k in range(self.dim):
            step = np.zeros(self.dim)
            step[k] = eps
            grad[:, k] = (target.signed_distance(p[out] + step) - target.signed_distance(p[out] - step)) / (2 * eps)
        norm = np.linalg.norm(grad, axis=1)
        push = self.W_s * blend * np.minimum(1.0, phi[out] / self.spacing) / np.where(norm > 0, norm, np.inf)
        a[out] = -push[:, None] * grad
        return a

    def acceleration(self, ctx):
        t0 = time.thread_time()
        a = np.zeros_like(ctx.state.position)
        if not self.active(ctx.state.time):
            self.seconds += time.thread_time() - t0
            return a
        st = ctx.state
        xc, vc, hc, c, i, d, dist, w_hat = self.control_pairs(ctx)
        if len(c):
            volume = st.mass[i] / ctx.density[i]
            coverage = np.bincount(c, weights=volume * w_hat, minlength=len(xc)) * self._poly6_peak(hc)
            alpha = 1.0 - np.minimum(1.0, coverage)
            s = self.scales(st.time)[c]
            # a^a + a^v per pair: W_a s_c alpha_c w^ (x_c - x_i)/|x_c - x_i| + W_v s_c w^ (v_c - u_i)
            attraction = self.W_a * s * alpha[c] * w_hat / np.maximum(dist, 1e-12 * hc[c])  # 0 pull at x_c
            if self.detail_preserving:
                touched, inverse = np.unique(i, return_inverse=True)
                u = self.filtered_velocity(ctx, touched)[inverse]
            else:
                u = st.velocity[i]
            drag = self.W_v * s * w_hat
            for k in range(self.dim):
                pair = attraction * d[k] + drag * (vc[c, k] - u[:, k])
                a[:, k] = np.bincount(i, weights=pair, minlength=st.n)
        fluid = np.flatnonzero(st.fluid)
        if self.W_f > 0:
            a[fluid] += self.shape_force(st.position[fluid], st.time)
        if self.W_s > 0:
            a[fluid] += self.confinement(st.position[fluid], st.time)
        self.seconds += time.thread_time() - t0
        return a

    def time_step_limits(self, ctx, coefficients):
        if self.W_v <= 0 or not self.active(ctx.state.time):
            return {}
        t0 = time.thread_time()
        _, _, _, c, i, _, _, w_hat = self.control_pairs(ctx)
        limits = {}
        if len(i):
            drag = np.bincount(i, weights=self.scales(ctx.state.time)[c] * w_hat).max()
            if drag > 0:
                limits["control_velocity"] = 1.0 / (self.W_v * drag)
        self.seconds += time.thread_time() - t0
        return limits
