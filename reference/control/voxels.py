"""Voxelisation of targets and particle clouds on a regular grid (cell centres), and the shape metrics
computed from voxels: IoU, symmetric Chamfer distance, inside fraction."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree


@dataclass
class VoxelGrid:
    mask: np.ndarray  # bool, shape (nx, ny[, nz])
    origin: np.ndarray  # lower corner of cell (0, 0[, 0]), m
    spacing: float  # m

    def centres(self) -> np.ndarray:
        axes = [self.origin[k] + (np.arange(n) + 0.5) * self.spacing for k, n in enumerate(self.mask.shape)]
        grids = np.meshgrid(*axes, indexing="ij")
        return np.stack([g.ravel() for g in grids], axis=1)

    def occupied(self) -> np.ndarray:
        return self.centres()[self.mask.ravel()]


MAX_VOXELS = 2e8  # refused before allocating: a target at a far too fine voxel spacing
VOXEL_BYTES = 8 * 4 + 1  # the centres (d <= 3 float64) plus the mask, per voxel


def voxelise_inside(inside, lower, upper, spacing, dim) -> VoxelGrid:
    lower, upper = np.asarray(lower, float), np.asarray(upper, float)
    shape = np.maximum(np.ceil((upper - lower) / spacing).astype(int), 1)
    count = float(np.prod(shape.astype(float)))
    if count > MAX_VOXELS:
        raise ValueError(f"voxel spacing {spacing:g} m would need {count:.3g} voxels "
                         f"(about {count * VOXEL_BYTES / 2**30:.3g} GiB; limit {MAX_VOXELS:.0e})")
    grid = VoxelGrid(np.zeros(shape, bool), lower, float(spacing))
    grid.mask = inside(grid.centres()).reshape(shape)
    return grid


def voxelise(target, spacing: float, pad: int = 2) -> VoxelGrid:
    lo, hi = target.bounds()
    return voxelise_inside(target.inside, lo - pad * spacing, hi + pad * spacing, spacing, target.dim)


def colour_image(points: np.ndarray, volumes: np.ndarray, grid: VoxelGrid, kernel) -> np.ndarray:
    """The fluid's voxel image: cells whose centre has colour c(x) = sum_j V_j W(x - x_j) >= 1/2,
    the half level of the SPH indicator (Müller 2003 colour field). On a perfect lattice filling a
    sphere of radius 7.4 dx it reproduces the sphere with IoU 0.96 (Wendland C2, support 3 dx),
    where nearest-particle occupancy reaches only 0.80."""
    centres = grid.centres()
    near = cKDTree(points).sparse_distance_matrix(cKDTree(centres), kernel.support_radius, output_type="ndarray")
    c = np.bincount(near["j"], weights=volumes[near["i"]] * kernel.value(near["v"]), minlength=len(centres))
    return (c >= 0.5).reshape(grid.mask.shape)


def particle_occupancy(points: np.ndarray, grid: VoxelGrid, radius: float) -> np.ndarray:
    """Cells of ``grid`` whose centre lies within ``radius`` of a particle (the fluid's voxel image)."""
    tree = cKDTree(points)
    d, _ = tree.query(grid.centres(), k=1, distance_upper_bound=radius)
    return np.isfinite(d).reshape(grid.mask.shape)


def iou(a: np.ndarray, b: np.ndarray) -> float:
    union = np.count_nonzero(a | b)
    return float(np.count_nonzero(a & b) / union) if union else 1.0


def chamfer(a_points: np.ndarray, b_points: np.ndarray) -> float:
    """Symmetric Chamfer distance: mean nearest distance a->b plus b->a, halved (m)."""
    da, _ = cKDTree(b_points).query(a_points)
    db, _ = cKDTree(a_points).query(b_points)
    return float(0.5 * (da.mean() + db.mean()))
