"""Figures of the control pipeline of a case, drawn from the skeletons its skeletal_control effect built
(reference.control: voxels -> Reeb graph -> skeletal particles -> RBF fit): the target with its Reeb
graph and skeletal particles, and a slice of the fitted RBF density against the target.

3D targets are shown projected on the x-z plane (the voxels' maximum along y) for the Reeb graph, and
cut by the plane y = centre of the target for the RBF slice.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

NODE_STYLE = {"minimum": ("v", "tab:blue"), "maximum": ("^", "tab:red"), "split": ("D", "tab:purple"),
              "merge": ("s", "tab:green"), "regular": ("o", "0.3")}
ORIGIN_STYLE = {0: ("node", "*", "gold"), 1: ("arc", "o", "tab:orange"), 2: ("contour", "P", "tab:cyan")}


def control_skeletons(case_name: str, tier: str = "coarse"):
    """(case, the skeletal_control effect) of ``case_name`` built by the reference (fits included)."""
    from skelsph.build import build
    from skelsph.case import load_case

    case = load_case(case_name, tier=tier)
    sim = build(case)
    return case, sim.effect("skeletal_control")


def _axes_of(dim):
    return (0, 1) if dim == 2 else (0, 2)


def _mask_image(grid, dim):
    """(image, extent) of the voxel mask in the figure's plane (3D: projected along y)."""
    m = grid.mask if dim == 2 else grid.mask.any(axis=1)
    a, b = _axes_of(dim)
    lo = grid.origin[[a, b]]
    hi = lo + np.array(m.shape) * grid.spacing
    return m.T, (lo[0], hi[0], lo[1], hi[1])


def reeb_axes(ax, skeleton, dim, title):
    grid, graph, parts = skeleton.grid, skeleton.graph, skeleton.particles
    a, b = _axes_of(dim)
    img, extent = _mask_image(grid, dim)
    ax.imshow(img, origin="lower", extent=extent, cmap="Greys", vmin=0, vmax=3, interpolation="nearest")
    for arc in graph.arcs:
        ax.plot(arc.polyline[:, a], arc.polyline[:, b], "-", color="tab:gray", lw=1.5)
    seen = set()
    for node in graph.nodes.values():
        kind = node.kind.split("+")[0]
        marker, colour = NODE_STYLE.get(kind, NODE_STYLE["regular"])
        ax.plot(node.position[a], node.position[b], marker, color=colour, ms=8, mec="k",
                label=f"Reeb {kind}" if kind not in seen else None)
        seen.add(kind)
    for origin, (label, marker, colour) in ORIGIN_STYLE.items():
        sel = parts.origin == origin
        if sel.any():
            ax.plot(parts.position[sel, a], parts.position[sel, b], marker, color=colour, ms=6, mec="k", mew=0.5,
                    label=f"skeletal particles on {label}s ({int(sel.sum())})")
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)" if dim == 2 else "z (m)")
    ax.set_title(title, fontsize=10)
    ax.legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.16), ncol=2, framealpha=0.85)


def reeb_figure(items: list[tuple[str, object, int]], out: Path) -> Path:
    """One panel per (title, skeleton, dim): target voxels, Reeb graph nodes and arcs, skeletal particles."""
    fig, axes = plt.subplots(1, len(items), figsize=(5.2 * len(items), 5.6), squeeze=False)
    for ax, (title, sk, dim) in zip(axes[0], items):
        reeb_axes(ax, sk, dim, title)
    fig.tight_layout()
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return out


def rbf_slice_axes(ax, skeleton, dim, rest_density, title):
    grid, fit = skeleton.grid, skeleton.fit
    a, b = _axes_of(dim)
    lo = grid.origin
    hi = lo + np.array(grid.mask.shape) * grid.spacing
    u = np.linspace(lo[a], hi[a], 160)
    v = np.linspace(lo[b], hi[b], 160)
    U, V = np.meshgrid(u, v)
    pts = np.zeros((U.size, dim))
    pts[:, a], pts[:, b] = U.ravel(), V.ravel()
    if dim == 3:
        pts[:, 1] = 0.5 * (lo[1] + hi[1])
    rho = (fit.density(pts) / rest_density).reshape(U.shape)
    cs = ax.contourf(U, V, rho, levels=np.linspace(0, max(1.2, float(rho.max())), 13), cmap="Blues")
    plt.colorbar(cs, ax=ax, label="RBF density / rest density")
    mask = grid.mask if dim == 2 else grid.mask[:, grid.mask.shape[1] // 2, :]
    gu = lo[a] + (np.arange(mask.shape[0]) + 0.5) * grid.spacing
    gv = lo[b] + (np.arange(mask.shape[1]) + 0.5) * grid.spacing
    ax.contour(gu, gv, mask.T.astype(float), levels=[0.5], colors="tab:red", linewidths=1.5)
    ax.contour(U, V, rho, levels=[0.5], colors="k", linewidths=1, linestyles="--")
    ax.plot([], [], "-", color="tab:red", label="target boundary")
    ax.plot([], [], "--", color="k", label="RBF density = rest / 2")
    ax.plot(fit.centres[:, a], fit.centres[:, b], ".", color="tab:orange", ms=4, label="centres")
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)" if dim == 2 else "z (m)")
    ax.set_title(title, fontsize=10)
    ax.legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.16), ncol=2, framealpha=0.85)


def rbf_slice_figure(items: list[tuple[str, object, int, float]], out: Path) -> Path:
    """One panel per (title, skeleton, dim, rest density): the fitted RBF density in the plane."""
    fig, axes = plt.subplots(1, len(items), figsize=(5.6 * len(items), 5.6), squeeze=False)
    for ax, (title, sk, dim, rho0) in zip(axes[0], items):
        rbf_slice_axes(ax, sk, dim, rho0, title)
    fig.tight_layout()
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return out


def agreement_rows(metrics: dict) -> list[dict]:
    """The SLSQP / cvxpy / NNLS agreement of every keyframe fit in a run's metrics.json."""
    rows = []
    for k in metrics.get("effects_info", {}).get("skeletal_control", {}).get("keyframes", []):
        rows.append({"case": metrics["case"], "time": k["time"], "target": k["target"],
                     "skeletal_particles": k["skeletal_particles"], "samples": k["rbf_samples"],
                     "lambda": k["rbf_lambda"], "objective_rel_diff": k["objective_rel_diff"],
                     "weight_diff_cvxpy": k["weight_diff_cvxpy"], "weight_diff_nnls": k["weight_diff_nnls"],
                     "seconds": k["seconds"]})
    return rows
