"""Target shapes (keyframes): an inside test and a signed distance (negative inside, m).

* ``sphere`` (a disk in 2D) and ``box``: exact signed distances.
* ``hand``: union of capsules (palm, four fingers, thumb), exact capsule distances, min over capsules.
* ``letters``: 2D from matplotlib's TextPath with an even-odd fill (so counters such as the hole of
  "P" stay empty); 3D by extrusion along z. Signed distance from a fine voxel grid (scipy EDT).
* ``mesh``: any closed surface mesh that pyvista reads (STL, OBJ, PLY), 3D; inside by pyvista's
  enclosed-point test, distance by VTK's implicit distance.

Nothing is downloaded. All lengths in m.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy import ndimage


class Target:
    dim: int
    name = "target"

    def signed_distance(self, x: np.ndarray) -> np.ndarray:
        raise NotImplementedError

    def inside(self, x: np.ndarray) -> np.ndarray:
        return self.signed_distance(x) <= 0.0

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        raise NotImplementedError

    def volume(self, spacing: float) -> float:
        """Volume (area in 2D) by voxel count at ``spacing``, m^d."""
        from .voxels import voxelise

        grid = voxelise(self, spacing)
        return float(grid.mask.sum() * spacing**self.dim)


@dataclass
class Sphere(Target):
    center: np.ndarray
    radius: float
    name = "sphere"

    def __post_init__(self):
        self.center = np.asarray(self.center, float)
        self.dim = len(self.center)

    def signed_distance(self, x):
        return np.linalg.norm(np.asarray(x) - self.center, axis=-1) - self.radius

    def bounds(self):
        return self.center - self.radius, self.center + self.radius

    def exact_volume(self) -> float:
        return np.pi * self.radius**2 if self.dim == 2 else 4.0 / 3.0 * np.pi * self.radius**3


@dataclass
class Box(Target):
    lower: np.ndarray
    upper: np.ndarray
    name = "box"

    def __post_init__(self):
        self.lower, self.upper = np.asarray(self.lower, float), np.asarray(self.upper, float)
        self.dim = len(self.lower)

    def signed_distance(self, x):
        c, h = 0.5 * (self.lower + self.upper), 0.5 * (self.upper - self.lower)
        q = np.abs(np.asarray(x) - c) - h
        outside = np.linalg.norm(np.maximum(q, 0.0), axis=-1)
        inside = np.minimum(q.max(axis=-1), 0.0)
        return outside + inside

    def bounds(self):
        return self.lower.copy(), self.upper.copy()


def capsule_distance(x, a, b, radius):
    """Signed distance to the capsule of radius ``radius`` around segment [a, b]."""
    ab = b - a
    t = np.clip(((x - a) @ ab) / (ab @ ab), 0.0, 1.0)
    closest = a + t[..., None] * ab
    return np.linalg.norm(x - closest, axis=-1) - radius


class Hand(Target):
    """A procedural hand of size ``scale`` (m, palm width ~ scale), fingers up (+y in 2D, +z in 3D),
    centred at ``center``: the palm is a wide capsule, four fingers and a thumb are capsules that start
    inside the palm, so the union is one connected shape with five finger tips."""

    name = "hand"

    def __init__(self, center, scale: float):
        self.center = np.asarray(center, float)
        self.dim = len(self.center)
        s = float(scale)
        self.scale = s
        up = np.zeros(self.dim)
        up[-1] = 1.0
        side = np.zeros(self.dim)
        side[0] = 1.0
        c = self.center
        # (start, end, radius) in units of scale; fingers spread along x, point along up
        segs = [(c - 0.25 * s * up - 0.18 * s * side, c - 0.25 * s * up + 0.18 * s * side, 0.30 * s),  # palm (lower)
                (c + 0.05 * s * up - 0.18 * s * side, c + 0.05 * s * up + 0.18 * s * side, 0.30 * s)]  # palm (upper)
        for k, (dx, length) in enumerate([(-0.30, 0.55), (-0.10, 0.65), (0.10, 0.62), (0.30, 0.50)]):
            base = c + 0.2 * s * up + dx * s * side
            segs.append((base, base + length * s * up, 0.085 * s))
        thumb_base = c - 0.15 * s * up - 0.35 * s * side
        thumb_tip = thumb_base + 0.45 * s * (0.6 * up - 0.8 * side)
        segs.append((thumb_base, thumb_tip, 0.095 * s))
        self.segments = segs

    def fingers(self) -> list:
        """(start, end, radius) of the five fingers: four, then the thumb."""
        return self.segments[2:]

    def signed_distance(self, x):
        x = np.asarray(x, float)
        return np.min([capsule_distance(x, a, b, r) for a, b, r in self.segments], axis=0)

    def bounds(self):
        pts = np.array([p for a, b, r in self.segments for p in (a - r, a + r, b - r, b + r)])
        return pts.min(axis=0), pts.max(axis=0)


class _VoxelSDF(Target):
    """Signed distance from an inside test sampled on a fine grid (resolution ``resolution``, m)."""

    def _build_sdf(self, resolution):
        from .voxels import voxelise_inside

        lo, hi = self.bounds()
        pad = 4 * resolution
        grid = voxelise_inside(self._inside_exact, lo - pad, hi + pad, resolution, self.dim)
        inside = ndimage.distance_transform_edt(grid.mask) * resolution
        outside = ndimage.distance_transform_edt(~grid.mask) * resolution
        self._sdf_grid = grid
        self._sdf_values = np.where(grid.mask, -inside + 0.5 * resolution, outside - 0.5 * resolution)

    def signed_distance(self, x):
        x = np.asarray(x, float)
        g = self._sdf_grid
        idx = np.floor((x - g.origin) / g.spacing).astype(int)
        shape = np.array(g.mask.shape)
        inb = np.all((idx >= 0) & (idx < shape), axis=-1)
        out = np.empty(len(x))
        ii = np.clip(idx, 0, shape - 1)
        out[:] = self._sdf_values[tuple(ii.T)]
        # points outside the grid: distance to the grid box is a lower bound; add it
        box_lo, box_hi = g.origin, g.origin + shape * g.spacing
        extra = np.linalg.norm(np.maximum(np.maximum(box_lo - x, x - box_hi), 0.0), axis=-1)
        out[~inb] = np.maximum(out[~inb], 0.0) + extra[~inb]
        return out

    def inside(self, x):
        return self._inside_exact(np.asarray(x, float))


class Letters(_VoxelSDF):
    """Text as a target: matplotlib TextPath polygons filled even-odd, of cap height ``height`` (m),
    lower-left at ``origin``; in 3D extruded over ``depth`` along z (letters stand in the x-y plane)."""

    name = "letters"

    def __init__(self, text: str, origin, height: float, depth: float = 0.0, resolution: float | None = None):
        from matplotlib.font_manager import FontProperties
        from matplotlib.path import Path as MplPath
        from matplotlib.textpath import TextPath

        if not text.strip():
            raise ValueError("letters target: text is empty")
        self.origin = np.asarray(origin, float)
        self.dim = len(self.origin)
        self.text, self.height, self.depth = text, float(height), float(depth)
        path = TextPath((0, 0), text, size=1.0, prop=FontProperties(family="DejaVu Sans", weight="bold"))
        polys = path.to_polygons()
        verts = np.concatenate(polys)
        lo, hi = verts.min(axis=0), verts.max(axis=0)
        scale = self.height / (hi[1] - lo[1])
        self.polygons = [MplPath((p - lo) * scale) for p in polys]
        self.extent = (hi - lo) * scale
        self._build_sdf(resolution or self.height / 60)

    def _inside_exact(self, x):
        xy = x[:, :2] - self.origin[:2]
        count = np.zeros(len(x), dtype=int)
        for poly in self.polygons:  # even-odd rule: inside an odd number of polygons
            count += poly.contains_points(xy)
        inside = count % 2 == 1
        if self.dim == 3:
            z = x[:, 2] - self.origin[2]
            inside &= (z >= 0) & (z <= self.depth)
        return inside

    def bounds(self):
        hi = self.origin.copy()
        hi[:2] += self.extent
        if self.dim == 3:
            hi[2] += self.depth
        return self.origin.copy(), hi


class MeshTarget(Target):
    """A closed surface mesh read by pyvista (STL, OBJ, PLY ...), placed as stored, 3D."""

    name = "mesh"

    def __init__(self, path: str | Path):
        import pyvista as pv

        path = Path(path)
        if not path.exists():
            raise FileNotFoundError(f"mesh file {path} does not exist")
        try:
            mesh = pv.read(str(path))
        except Exception as exc:  # pyvista/VTK raise several types for unreadable files
            raise ValueError(f"mesh file {path} cannot be read: {exc}") from None
        mesh = mesh.extract_surface().triangulate().clean()
        if mesh.n_cells == 0:
            raise ValueError(f"mesh file {path} holds no surface")
        if mesh.n_open_edges > 0:
            raise ValueError(f"mesh file {path} is not closed ({mesh.n_open_edges} open edges)")
        self.mesh = mesh
        self.dim = 3

    def signed_distance(self, x):
        import pyvista as pv

        pts = pv.PolyData(np.asarray(x, float))
        d = pts.compute_implicit_distance(self.mesh)["implicit_distance"]
        return np.asarray(d)

    def inside(self, x):
        import pyvista as pv

        pts = pv.PolyData(np.asarray(x, float))
        sel = pts.select_interior_points(self.mesh, check_surface=False)
        return np.asarray(sel["selected_points"]).astype(bool)

    def bounds(self):
        b = np.array(self.mesh.bounds).reshape(3, 2)
        return b[:, 0], b[:, 1]


def make_target(spec: dict, dim: int) -> Target:
    """A target from a case table: {type = "sphere", center, radius} | {type = "box", lower, upper} |
    {type = "hand", center, scale} | {type = "letters", text, origin, height, depth} | {type = "mesh", file}."""
    kind = spec["type"]
    if kind == "sphere":
        return Sphere(spec["center"], spec["radius"])
    if kind == "box":
        return Box(spec["lower"], spec["upper"])
    if kind == "hand":
        return Hand(spec["center"], spec["scale"])
    if kind == "letters":
        return Letters(spec["text"], spec["origin"], spec["height"], spec.get("depth", 0.0))
    if kind == "mesh":
        return MeshTarget(spec["file"])
    raise ValueError(f"unknown target type {kind!r}")
