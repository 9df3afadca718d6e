"""The control pipeline for one keyframe: target -> voxels -> Reeb graph -> skeletal particles -> RBF fit.

Returns everything the control effect, the report and the tests need, with the time of each stage.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from .rbf import RBFFit, fit_rbf
from .reeb import ReebGraph, build_reeb_graph
from .skeleton import SkeletalParticles, place_skeletal_particles
from .targets import Target
from .voxels import VoxelGrid, voxelise


@dataclass
class KeyframeSkeleton:
    target: Target
    grid: VoxelGrid
    graph: ReebGraph
    particles: SkeletalParticles
    fit: RBFFit
    timings: dict = field(default_factory=dict)


def skeletonise(target: Target, spacing: float, rest_density: float, max_arc_spacing: float,
                min_arc_length: float, contour_spacing: float | None, prune_length: float,
                fit_radii: bool = True, axis: int | None = None) -> KeyframeSkeleton:
    t0 = time.perf_counter()
    grid = voxelise(target, spacing)
    if not grid.mask.any():
        raise ValueError(f"target {target.name} holds no voxel at spacing {spacing} m (empty or too small)")
    graph = build_reeb_graph(grid, axis=axis, prune_length=prune_length)
    t1 = time.perf_counter()
    particles = place_skeletal_particles(graph, grid, max_arc_spacing, min_arc_length, contour_spacing)
    t2 = time.perf_counter()
    fit = fit_rbf(target, particles.position, rest_density, spacing, fit_radii=fit_radii)
    t3 = time.perf_counter()
    timings = {"reeb_graph": t1 - t0, "placement": t2 - t1, "rbf_fit_total": t3 - t2, **fit.timings}
    return KeyframeSkeleton(target, grid, graph, particles, fit, timings)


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
