"""Skeletal particles from a Reeb graph (paper §2, §4; equations.md §7.3).

* nodes: one particle per critical node, at the centroid of its slice component;
* arcs: an arc of length L gets n = ceil(L / L_max) - 1 interior particles at equal arc length, so
  their spacing is <= L_max; arcs shorter than L_min get none (the paper states both a minimum (§4)
  and a maximum (§5) threshold; we use both, equations.md A12);
* contours (optional): the union of the slice components' contours, i.e. the boundary voxels of the
  shape (``mask & ~binary_erosion(mask)``), thinned to spacing >= d_c (sampling every slice keeps the
  caps of the shape, where slice contours are short).

Placement is deterministic. Fewer particles (a larger L_max or d_c) give a low-resolution preview.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import ndimage

from .reeb import ReebGraph
from .voxels import VoxelGrid


@dataclass
class SkeletalParticles:
    position: np.ndarray  # (N, d), m
    origin: np.ndarray  # (N,) 0 node, 1 arc, 2 contour

    @property
    def n(self) -> int:
        return len(self.position)


def points_along(polyline: np.ndarray, n: int) -> np.ndarray:
    """n points at equal arc length strictly inside the polyline (excluding its ends)."""
    seg = np.linalg.norm(np.diff(polyline, axis=0), axis=1)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    targets = s[-1] * np.arange(1, n + 1) / (n + 1)
    return np.stack([np.interp(targets, s, polyline[:, k]) for k in range(polyline.shape[1])], axis=1)


def thin(points: np.ndarray, spacing: float) -> np.ndarray:
    """Greedy deterministic thinning: in lexicographic order, keep a point when it is >= spacing from all
    kept points. Each point is tested only against its candidates within the spacing (scipy's cKDTree)."""
    from scipy.spatial import cKDTree

    ordered = points[np.lexsort(points.T[::-1])]
    near = cKDTree(ordered).query_ball_point(ordered, r=spacing * (1 + 1e-9))  # a superset of those closer
    kept = np.zeros(len(ordered), bool)
    for a, p in enumerate(ordered):
        kept[a] = all(np.linalg.norm(p - ordered[b]) >= spacing for b in near[a] if kept[b])
    return ordered[kept].reshape(-1, points.shape[1])


def place_skeletal_particles(graph: ReebGraph, grid: VoxelGrid | None = None, max_arc_spacing: float = np.inf,
                             min_arc_length: float = 0.0, contour_spacing: float | None = None) -> SkeletalParticles:
    pos, origin = [], []
    for node_id in sorted(graph.nodes):
        pos.append(graph.nodes[node_id].position)
        origin.append(0)
    for arc in sorted(graph.arcs, key=lambda a: (a.lower, a.upper)):
        L = arc.length
        if L < min_arc_length or not np.isfinite(max_arc_spacing):
            continue
        n = int(np.ceil(L / max_arc_spacing)) - 1
        if n > 0:
            for p in points_along(arc.polyline, n):
                pos.append(p)
                origin.append(1)
    if contour_spacing is not None:
        if grid is None:
            raise ValueError("contour particles need the voxel grid")
        boundary = grid.mask & ~ndimage.binary_erosion(grid.mask)
        centres = grid.centres()[boundary.ravel()]
        for p in thin(centres, contour_spacing):
            pos.append(p)
            origin.append(2)
    return SkeletalParticles(np.array(pos), np.array(origin))
