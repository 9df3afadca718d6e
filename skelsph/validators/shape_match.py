"""Validator: How well the fluid takes the shape of a control target (sphere keyframe, hand, letters)."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from reference.params import Param

from skelsph.schema import CaseError
from skelsph.output import load_state
from skelsph.plotting import load_run, pyplot

from .base import CaseWithout, Validator, figure_for, register, wall_metrics


@register
class ShapeMatch(Validator):
    """How well the fluid takes the shape of a control target (sphere keyframe, hand, letters).

    The target is voxelised at dx/2 (``voxel_fraction`` x dx: finer than a finger's gap at every tier);
    the fluid's image on the same voxels is the half level of its colour field, c(x) = sum_j V_j W(x -
    x_j) >= 1/2 with the case's density kernel and V_j = m_j / rho_j (reference.control.voxels.colour_image).
    At each observation: IoU with the voxelised target of the last keyframe. Metrics, at the observation
    nearest to ``metric_time`` (default: the last keyframe time):
      iou                 voxel intersection over union with the target
      part_iou_min        the worst IoU of the target's parts, each within its own region, the regions
                          disjoint: a voxel belongs to the part nearest to it (a hand's finger capsules and
                          its palm; a text's letters, by the distance transform) and to none farther than
                          dx from every part, so a finger's region holds no palm and no neighbour; every
                          part's IoU is in validator_info.parts (absent: one part)
      density_inside_mean the mean rho / rho0 of the fluid particles inside the target (and its max,
      density_inside_max  below): the colour weight V = m / rho fills a voxel with compressed fluid as
                          with fluid at rest, so a shape held by compression must show here
      iou_start           iou at the start (the shape is formed in flight, not built in place)
      iou_later           iou at ``later`` seconds after the metric time (absent when later = 0)
      chamfer_over_dx     symmetric Chamfer distance (fluid particles vs target voxel centres) / dx
      inside_fraction     fraction of fluid particles with signed distance <= dx/2
      surface_chamfer_over_dx  symmetric Chamfer distance between the surfaces (the boundary voxels of the
                          fluid's image and of the target's) / dx, reported
      coverage_deficit    the mean over the skeletal particles of the control's alpha_c = 1 - min(1,
                          coverage_c) at the metric time (skeletal_control), reported: where the skeleton
                          still pulls
      misplaced_fraction  (1/2) sum_c |N_c - T_c| / sum_c T_c at the metric time: N_c the fluid particles
                          nearest to skeletal particle c, T_c the particles at rest that fill the target's
                          voxels nearest to c; 0 for a perfect fill, reported: where the fluid went
      fit_count_error     (1/2) sum_c |n_c - T_c| / sum_c T_c, n_c = W_c (sqrt(pi) r_c)^d / m the count the
                          fit gives c (the paper's n_i), reported: how well the fit apportions the fluid
      mass_change         |M(t) - M(0)| / M(0) over the fluid (exactly 0: particles keep their mass)
      control_share       the control effect's own wall time / the wall time of the steps, reported
      iou_uncontrolled    iou of the same case run with the control effect removed (0: not run)
    """

    name = "shape_match"
    parameters = {
        "metric_time": Param("float", -1.0, "s", "when the shape metrics are taken (<0: last keyframe time)"),
        "compare_uncontrolled": Param("bool", True, doc="also run the case without control and report its IoU"),
        "later": Param("float", 0.0, "s", "iou_later is taken this long after the metric time (0: not taken)"),
        "voxel_fraction": Param("float", 0.5, doc="voxel side / dx of the metric's images",
                                check=lambda v: None if 0 < v <= 1 else "must lie in (0, 1]"),
    }
    metrics = ("iou", "part_iou_min", "iou_later", "iou_start", "density_inside_mean", "density_inside_max",
               "chamfer_over_dx", "surface_chamfer_over_dx", "inside_fraction", "coverage_deficit",
               "misplaced_fraction", "fit_count_error", "mass_change", "control_share", "iou_uncontrolled",
               "wall_crossings", "wall_penetrations")

    def __init__(self, params, case):
        super().__init__(params, case)
        self.mass0 = None

    def _control(self, sim):
        c = sim.effect("skeletal_control")
        if c is None:
            raise CaseError(self.case.file, "validation.type", self.name, "shape_match needs a skeletal_control effect")
        return c

    def _target(self, sim):
        if not hasattr(self, "_target_obj"):
            from reference.control.targets import make_target

            spec = sorted(self.case.effect("skeletal_control")["keyframes"], key=lambda k: k["time"])[-1]
            self._target_obj = make_target(spec["target"], self.case.dim)
            self._keyframe_time = float(spec["time"])
        return self._target_obj

    def shape_metrics(self, state, spacing, kernel, variant="reference"):
        """The shape metrics of ``state`` against the last keyframe's target; the fluid's colour image by
        the run's variant (``variants``: the reference's k-d tree, or its compiled twin; equal to rounding)."""
        from scipy import ndimage

        from reference.control.voxels import chamfer, iou
        from variants import get_variant

        target = self._target(None)
        f = state.fluid
        pts = state.position[f]
        voxel = self.params["voxel_fraction"] * spacing
        lo, hi = target.bounds()
        lo = np.minimum(lo, pts.min(axis=0)) - 2 * spacing
        hi = np.maximum(hi, pts.max(axis=0)) + 2 * spacing
        grid, regions = self._target_voxels(target, lo, hi, voxel, spacing)
        fluid = get_variant(variant).colour_image(pts, state.mass[f] / state.density[f], grid, kernel)
        inside_pts = grid.centres()[grid.mask.ravel()]
        parts = [iou(fluid & region, grid.mask & region) for region in regions]
        centres = grid.centres()
        surfaces = [centres[(m & ~ndimage.binary_erosion(m)).ravel()] for m in (fluid, grid.mask)]
        sd = target.signed_distance(pts)
        rho = state.density[f][sd <= 0] / self.case["fluid"]["rest_density"]
        return {
            "iou": iou(fluid, grid.mask), "parts": parts,
            "surface_chamfer_over_dx": chamfer(*surfaces) / spacing if all(len(x) for x in surfaces) else math.inf,
            "chamfer_over_dx": chamfer(pts, inside_pts) / spacing,
            "inside_fraction": float(np.mean(sd <= 0.5 * spacing)),
            "density_inside_mean": float(rho.mean()) if len(rho) else math.nan,
            "density_inside_max": float(rho.max()) if len(rho) else math.nan,
        }

    def _target_voxels(self, target, lo, hi, voxel, spacing):
        """(the target's voxel grid over [lo, hi], its parts' regions), kept for the last box asked: once
        the fluid lies within the target's box the box stops changing and neither is made again."""
        from reference.control.voxels import voxelise_inside

        key = (tuple(np.round(lo, 12)), tuple(np.round(hi, 12)), voxel)
        if getattr(self, "_voxels", (None,))[0] != key:
            def inside(centres):  # outside the target's box is outside the target: it is asked nothing there
                near = _near_box(centres, target, voxel)
                out = np.zeros(len(centres), bool)
                out[near] = target.inside(centres[near])
                return out

            grid = voxelise_inside(inside, lo, hi, voxel, self.case.dim)
            self._voxels = (key, grid, self._part_regions(target, grid, spacing))
        return self._voxels[1], self._voxels[2]

    @staticmethod
    def _part_regions(target, grid, spacing):
        """Disjoint boolean voxel regions of the target's parts (see part_iou_min): each voxel within dx
        of a part goes to its nearest part (a hand's palm is a part with no region of its own)."""
        from scipy import ndimage

        centres = grid.centres()
        if hasattr(target, "fingers"):
            from reference.control.targets import capsule_distance

            near = np.flatnonzero(_near_box(centres, target, spacing + grid.spacing))  # none beyond is within dx
            dist = np.stack([capsule_distance(centres[near], a, b, r) for a, b, r in target.segments])
            nearest = np.full(len(centres), -1)
            nearest[near] = np.where(dist.min(axis=0) <= spacing, np.argmin(dist, axis=0), -1)
            first = len(target.segments) - len(target.fingers())  # the fingers are the last segments
            return [(nearest == k).reshape(grid.mask.shape) for k in range(first, len(target.segments))]
        labels, n = ndimage.label(grid.mask)
        if n < 2:
            return []
        far, index = ndimage.distance_transform_edt(labels == 0, return_indices=True)
        nearest = labels[tuple(index)]
        close = far * grid.spacing <= spacing
        return [(nearest == k) & close for k in range(1, n + 1)]

    def control_diagnostics(self, sim) -> dict:
        """coverage_deficit, misplaced_fraction and fit_count_error (class doc), and the per-skeletal-particle
        figures behind them."""
        from scipy.spatial import cKDTree

        from reference.control.voxels import voxelise

        control = self._control(sim)
        st = sim.state
        f = np.flatnonzero(st.fluid)
        alpha = control.coverage_deficits(st.position[f], st.mass[f] / st.density[f], st.time)
        xc, rc, wc = control.field_state(st.time)
        particle_volume = float(np.mean(st.mass[f])) / self.case["fluid"]["rest_density"]
        if not hasattr(self, "_target_cells"):
            grid = voxelise(self._target(None), self.params["voxel_fraction"] * sim.spacing)
            self._target_cells = (grid.occupied(), grid.spacing ** self.case.dim)
        cells, cell_volume = self._target_cells
        tree = cKDTree(xc)
        expected = np.bincount(tree.query(cells)[1], minlength=len(xc)) * cell_volume / particle_volume  # T_c
        held = np.bincount(tree.query(st.position[f])[1], minlength=len(xc))  # N_c
        carried = wc * (np.sqrt(np.pi) * rc) ** self.case.dim / float(np.mean(st.mass[f]))  # n_c
        total = max(expected.sum(), 1e-300)
        return {"coverage_deficit": float(alpha.mean()),
                "misplaced_fraction": float(0.5 * np.abs(held - expected).sum() / total),
                "fit_count_error": float(0.5 * np.abs(carried - expected).sum() / total),
                "skeletal": {"alpha": alpha.round(4).tolist(), "held": held.tolist(),
                             "expected": expected.round(2).tolist(), "carried": carried.round(2).tolist()}}

    def observe(self, sim):
        f = sim.state.fluid
        if self.mass0 is None:
            self.mass0 = float(sim.state.mass[f].sum())
        out = {"t": sim.state.time, "mass": float(sim.state.mass[f].sum())}
        if not np.all(sim.state.density[f] > 0):  # before the first force evaluation
            sim.state.density[f] = sim.settings.eos.rest_density
        out.update(self.shape_metrics(sim.state, sim.spacing, sim.settings.density_kernel, sim.variant))
        out.update(self.control_diagnostics(sim))
        return out

    def evaluate(self, sim, history, companions):
        t_m = self.metric_time()
        self.extra = {**(self.extra or {}), "metric_time": t_m}
        at = min(history, key=lambda h: abs(h["t"] - t_m))
        control = self._control(sim)
        out = {k: at[k] for k in ("iou", "chamfer_over_dx", "inside_fraction", "density_inside_mean",
                                  "density_inside_max", "coverage_deficit", "misplaced_fraction",
                                  "fit_count_error")}
        out["iou_start"] = history[0]["iou"]
        self.extra["skeletal"] = at.get("skeletal")
        out["surface_chamfer_over_dx"] = at.get("surface_chamfer_over_dx", math.nan)
        if at.get("parts"):  # targets of one part report none (a gate on it then fails as missing)
            out["part_iou_min"] = min(at["parts"])
        self.extra["parts"] = at.get("parts", [])
        if self.params["later"] > 0:
            t_l = t_m + self.params["later"]
            if history[-1]["t"] < t_l - 1e-9:
                raise CaseError(self.case.file, "validation.later", self.params["later"],
                                f"the run ends at {history[-1]['t']:.3g} s, before metric time + later = {t_l:.3g} s")
            out["iou_later"] = min(history, key=lambda h: abs(h["t"] - t_l))["iou"]
        out["mass_change"] = abs(history[-1]["mass"] - self.mass0) / self.mass0
        step = sim.stats.step_seconds
        out["control_share"] = sim.stats.effect_seconds.get(control.name, 0.0) / step if step > 0 else math.nan
        out["iou_uncontrolled"] = self._uncontrolled_iou(companions["uncontrolled"]) if "uncontrolled" in companions else 0.0
        out.update(wall_metrics(sim))
        return out

    def metric_time(self) -> float:
        self._target(None)
        return self.params["metric_time"] if self.params["metric_time"] >= 0 else self._keyframe_time

    def companions(self, sim):
        """The same case, same initial state (also when the fluid comes from the control fit), with the
        control effect removed, run to the metric time."""
        if not self.params["compare_uncontrolled"]:
            return {}
        return {"uncontrolled": CaseWithout("skeletal_control", self.metric_time())}

    def _uncontrolled_iou(self, unc):
        """IoU of the uncontrolled companion run at the metric time."""
        f = unc.state.fluid  # kept for the report's side-by-side view (metrics.json validator_info)
        self.extra = {**(self.extra or {}), "uncontrolled": {
            "time": float(unc.state.time), "position": unc.state.position[f].round(6).tolist()}}
        return self.shape_metrics(unc.state, unc.spacing, unc.settings.density_kernel, unc.variant)["iou"]


@figure_for("shape_match")
def control_figure(runs: list[Path], out: Path) -> Path:
    """Per control run: the final fluid against the last keyframe's target with its skeletal particles
    (3D: projected on x-z), and the IoU over time."""
    plt = pyplot()
    from reference.control.targets import make_target
    from reference.control.voxels import voxelise

    has_unc = [bool((load_run(r)[0].get("validator_info") or {}).get("uncontrolled")) for r in runs]
    rows = 3 if any(has_unc) else 2
    fig, axes = plt.subplots(rows, len(runs), figsize=(4.2 * len(runs), 3.8 * rows), squeeze=False)
    for col, run in enumerate(runs):
        metrics, case = load_run(run)
        control = next(e for e in case["effects"] if e["type"] == "skeletal_control")
        last = sorted(control["keyframes"], key=lambda k: k["time"])[-1]
        dim = case["case"]["dimension"]
        occ = voxelise(make_target(last["target"], dim), case.spacing).occupied()
        axes_2d = (0, 1) if dim == 2 else (0, 2)
        _final_panel(axes[0][col], metrics, load_state(run / "state.npz"), occ, axes_2d)
        _iou_panel(axes[1][col], metrics, json.loads((run / "observations.json").read_text()))
        if rows == 3:
            _uncontrolled_panel(axes[2][col], (metrics.get("validator_info") or {}).get("uncontrolled"), occ, axes_2d)
    fig.tight_layout()
    path = out / "control_shapes.png"
    fig.savefig(path)
    plt.close(fig)
    return path


def _final_panel(ax, metrics: dict, st, occ, axes_2d) -> None:
    """The final fluid (and walls) over the target's voxels, with the last keyframe's skeletal particles."""
    a, b = axes_2d
    ax.plot(occ[:, a], occ[:, b], "s", color="0.85", ms=3, label="target voxels")
    f = st.fluid
    ax.plot(st.position[f, a], st.position[f, b], ".", ms=1.5, color="tab:blue", label="fluid")
    if (~f).any():
        ax.plot(st.position[~f, a], st.position[~f, b], ".", ms=1, color="0.4", label="wall")
    kf = metrics.get("effects_info", {}).get("skeletal_control", {}).get("keyframes", [])
    if kf:
        sk = np.array(kf[-1]["skeletal_positions"])
        ax.plot(sk[:, a], sk[:, b], "r*", ms=6, label="skeletal particles")
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)" if b == 1 else "z (m)")
    iou = metrics["metrics"]["iou"]["value"]
    t_m = (metrics.get("validator_info") or {}).get("metric_time")
    when = f" at t = {t_m:.2f} s" if t_m is not None else ""
    ax.set_title(f"{metrics['case']}: final state, t = {st.time:.2f} s\nIoU {iou:.3f}{when}", fontsize=10)
    ax.legend(fontsize=7, loc="best")


def _iou_panel(ax, metrics: dict, obs: list[dict]) -> None:
    """IoU with the last keyframe over time, the uncontrolled run's and the gate."""
    ax.plot([o["t"] for o in obs], [o["iou"] for o in obs], "-o", ms=3, label="controlled")
    unc = metrics["metrics"].get("iou_uncontrolled", {}).get("value")
    if unc is not None:
        ax.axhline(unc, color="tab:red", ls="--", label=f"no control: {unc:.2f}")
    tol = metrics["metrics"]["iou"]["tolerance"]
    if tol and tol.get("min") is not None:
        ax.axhline(tol["min"], color="k", ls=":", label=f"gate {tol['min']}")
    ax.set_xlabel("t (s)")
    ax.set_ylabel("IoU with the last keyframe")
    ax.set_ylim(0, 1)
    ax.legend(fontsize=8)


def _uncontrolled_panel(ax, unc: dict | None, occ, axes_2d) -> None:
    """The same case without control at its metric time, over the target's voxels (blank without it)."""
    if not unc:
        ax.set_axis_off()
        return
    a, b = axes_2d
    up = np.array(unc["position"])
    ax.plot(occ[:, a], occ[:, b], "s", color="0.85", ms=3, label="target voxels")
    ax.plot(up[:, a], up[:, b], ".", ms=1.5, color="tab:red", label="fluid, no control")
    ax.set_aspect("equal")  # limits: target and uncontrolled fluid both in view
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)" if b == 1 else "z (m)")
    ax.set_title(f"the same case without control, t = {unc['time']:.2f} s", fontsize=10)
    ax.legend(fontsize=7, loc="best")


def _near_box(centres, target, margin):
    """Which of ``centres`` lie in the target's bounding box widened by ``margin`` (m)."""
    lo, hi = target.bounds()
    return np.all((centres >= lo - margin) & (centres <= hi + margin), axis=1)
