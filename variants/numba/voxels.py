"""Compiled reference.control.voxels.colour_image: the fluid's voxel image, the cells whose centre has
colour c(x) = sum_j V_j W(x - x_j) >= 1/2 (Müller 2003 colour field at its half level).

The reference finds the (particle, cell centre) pairs with a k-d tree over every centre; the centres lie
on a regular grid, so here each particle visits only the cells of the box its support covers. The same
terms are summed (in another order: equal to rounding).
"""

from __future__ import annotations

import numpy as np

from .jit import njit
from .kernels import kernel_args, value


@njit
def _colour(points, volumes, origin, spacing, shape, kid, norm, support):
    """c at every cell centre origin + (index + 1/2) spacing of a grid of ``shape`` (row-major), 1."""
    n, d = points.shape
    size = 1
    for m in range(d):
        size *= shape[m]
    c = np.zeros(size)
    lo = np.empty(d, np.int64)
    span = np.empty(d, np.int64)
    for j in range(n):
        boxes = 1
        for m in range(d):  # cells whose centre may lie within support of x_j
            first = max(int(np.ceil((points[j, m] - support - origin[m]) / spacing - 0.5)), 0)
            last = min(int(np.floor((points[j, m] + support - origin[m]) / spacing - 0.5)), shape[m] - 1)
            lo[m], span[m] = first, max(last - first + 1, 0)
            boxes *= span[m]
        for b in range(boxes):
            idx, stride, rest, r2 = 0, 1, b, 0.0
            for m in range(d - 1, -1, -1):  # the b-th cell of the box; row-major index, last axis fastest
                cell = lo[m] + rest % span[m]
                rest //= span[m]
                idx += cell * stride
                stride *= shape[m]
                t = origin[m] + (cell + 0.5) * spacing - points[j, m]
                r2 += t * t
            r = np.sqrt(r2)
            if r < support:
                c[idx] += volumes[j] * value(kid, norm, support, r)
    return c


def colour_image(points: np.ndarray, volumes: np.ndarray, grid, kernel) -> np.ndarray:
    """reference.control.voxels.colour_image, compiled (same arguments, same boolean image)."""
    kid, norm, support = kernel_args(kernel)
    shape = np.asarray(grid.mask.shape, np.int64)
    c = _colour(np.ascontiguousarray(points, dtype=np.float64), np.ascontiguousarray(volumes, dtype=np.float64),
                np.asarray(grid.origin, np.float64), float(grid.spacing), shape, kid, norm, support)
    return (c >= 0.5).reshape(grid.mask.shape)
