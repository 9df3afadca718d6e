"""The control pipeline for one keyframe: target -> voxels -> Reeb graph -> skeletal particles -> RBF fit.

Returns everything the control effect, the report and the tests need, with the time of each stage.

``volume_sampling`` is the baseline the paper argues against (Thürey et al. 2006): control particles on
a regular lattice of spacing L through the target's volume, with no Reeb graph and no fit. Each
particle gets the radius h = L (control radius kappa L) and the weight that makes the Gaussians'
sum integrate to the target's mass, W = rho0 (L / (sqrt(pi) L))^d = rho0 pi^(-d/2) (equations.md §6:
M_i = W_i (sqrt(pi) h_i)^d = rho0 L^d, the mass of the particle's lattice cell).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from .rbf import Agreement, RBFFit, fit_rbf
from .reeb import ReebGraph, build_reeb_graph
from .skeleton import SkeletalParticles, place_skeletal_particles
from .targets import Target
from .voxels import VoxelGrid, voxelise


@dataclass
class KeyframeSkeleton:
    target: Target
    grid: VoxelGrid
    graph: ReebGraph | None  # None for volume sampling
    particles: SkeletalParticles
    fit: RBFFit
    timings: dict = field(default_factory=dict)


def skeletonise(target: Target, spacing: float, rest_density: float, max_arc_spacing: float,
                min_arc_length: float, contour_spacing: float | None, prune_length: float,
                fit_radii: bool = True, axis: int | None = None, conserve_mass: bool = False) -> KeyframeSkeleton:
    t0 = time.perf_counter()
    grid = voxelise(target, spacing)
    if not grid.mask.any():
        raise ValueError(f"target {target.name} holds no voxel at spacing {spacing} m (empty or too small)")
    graph = build_reeb_graph(grid, axis=axis, prune_length=prune_length)
    t1 = time.perf_counter()
    particles = place_skeletal_particles(graph, grid, max_arc_spacing, min_arc_length, contour_spacing)
    t2 = time.perf_counter()
    fit = fit_rbf(target, particles.position, rest_density, spacing, fit_radii=fit_radii, conserve_mass=conserve_mass)
    t3 = time.perf_counter()
    timings = {"reeb_graph": t1 - t0, "placement": t2 - t1, "rbf_fit_total": t3 - t2, **fit.timings}
    return KeyframeSkeleton(target, grid, graph, particles, fit, timings)


def volume_sampling(target: Target, spacing: float, rest_density: float, lattice_spacing: float) -> KeyframeSkeleton:
    """The Thürey et al. 2006 baseline (module doc): control particles at the centres of the lattice cells
    of side ``lattice_spacing`` that lie inside the target (at least one, the target's voxel nearest its
    centroid)."""
    t0 = time.perf_counter()
    grid = voxelise(target, spacing)
    if not grid.mask.any():
        raise ValueError(f"target {target.name} holds no voxel at spacing {spacing} m (empty or too small)")
    pts = volume_lattice(target, lattice_spacing)
    if not len(pts):
        occ = grid.occupied()
        pts = occ[[np.argmin(np.linalg.norm(occ - occ.mean(axis=0), axis=1))]]
    n, d = len(pts), target.dim
    radii = np.full(n, float(lattice_spacing))
    weights = np.full(n, rest_density * np.pi ** (-d / 2))
    fit = RBFFit(pts, radii, weights, 0.0, 0, Agreement(0.0, 0.0, 0.0, 0.0, 0.0), {}, 0, 0)
    particles = SkeletalParticles(pts, np.full(n, 3))  # origin 3: volume sample
    return KeyframeSkeleton(target, grid, None, particles, fit, {"placement": time.perf_counter() - t0})


def volume_lattice(target: Target, lattice_spacing: float) -> np.ndarray:
    """The centres of the lattice cells of side ``lattice_spacing`` over the target's bounds that lie inside it."""
    lo, hi = target.bounds()
    axes = [np.arange(lo[k] + 0.5 * lattice_spacing, hi[k], lattice_spacing) for k in range(target.dim)]
    pts = np.stack([g.ravel() for g in np.meshgrid(*axes, indexing="ij")], axis=1).reshape(-1, target.dim)
    return pts[target.inside(pts)] if len(pts) else pts


def spacing_for_count(target: Target, count: int, smallest: float) -> float:
    """The lattice spacing L >= ``smallest`` whose volume samples number closest to ``count`` (bisection on
    log L: the count falls as L grows), so the baseline can be matched on control-particle count."""
    lo, hi = target.bounds()
    a, b = np.log(smallest), np.log(float(np.max(hi - lo)))
    best = (abs(len(volume_lattice(target, np.exp(b))) - count), float(np.exp(b)))
    for _ in range(40):
        mid = 0.5 * (a + b)
        n = len(volume_lattice(target, np.exp(mid)))
        best = min(best, (abs(n - count), float(np.exp(mid))))
        if n > count:
            a = mid
        else:
            b = mid
    return best[1]


def groups_of(particles: np.ndarray, grid: VoxelGrid) -> np.ndarray:
    """Connected part of the target (scipy label of the voxel mask) holding each skeletal particle."""
    from scipy import ndimage

    labels, _ = ndimage.label(grid.mask)
    idx = np.floor((particles - grid.origin) / grid.spacing).astype(int)
    idx = np.clip(idx, 0, np.array(grid.mask.shape) - 1)
    g = labels[tuple(idx.T)]
    if np.any(g == 0):  # a particle on a boundary voxel just outside: take the nearest labelled voxel
        from scipy.spatial import cKDTree

        occ = np.argwhere(labels > 0)
        _, near = cKDTree(occ).query(idx[g == 0])
        g[g == 0] = labels[tuple(occ[near].T)]
    return g - 1
