"""Reeb graph of a voxelised solid by slicing (equations.md §7.2; Shinagawa, Kunii & Kergosien 1991).

Height function: the coordinate along ``axis`` (default: the coordinate axis closest to the shape's
principal axis, so that slices stay exact voxel slices). Construction:

1. label the connected components of every slice with ``scipy.ndimage.label`` (face connectivity);
   components smaller than ``min_voxels`` are dropped;
2. one slice-node per component; an edge joins components of neighbouring slices that overlap;
3. classify by the number of neighbours below (d-) and above (d+): minimum d- = 0, maximum d+ = 0,
   split d+ >= 2, merge d- >= 2, otherwise regular;
4. contract chains of regular nodes into arcs whose geometry is the polyline of component centroids;
5. simplify: prune leaf arcs shorter than ``prune_length`` (a persistence-like clean-up), repeatedly.

Invariant (tests): sum_splits (d+ - 1) + sum_merges (d- - 1) = (#min + #max) + 2 beta - 2 for a
connected graph with beta independent loops.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy import ndimage

from .voxels import VoxelGrid


@dataclass
class ReebNode:
    id: int
    position: np.ndarray  # m
    level: int  # slice index
    down: int = 0  # d-
    up: int = 0  # d+

    @property
    def kind(self) -> str:
        kinds = []
        if self.down == 0:
            kinds.append("minimum")
        if self.up == 0:
            kinds.append("maximum")
        if self.up >= 2:
            kinds.append("split")
        if self.down >= 2:
            kinds.append("merge")
        return "+".join(kinds) or "regular"


@dataclass
class ReebArc:
    lower: int  # node id at the lower end
    upper: int  # node id at the upper end
    polyline: np.ndarray  # (k, d) centroids from lower to upper, endpoints included, m

    @property
    def length(self) -> float:
        return float(np.linalg.norm(np.diff(self.polyline, axis=0), axis=1).sum())


@dataclass
class ReebGraph:
    nodes: dict[int, ReebNode]
    arcs: list[ReebArc]
    axis: int
    components: list[dict] = field(default_factory=list)  # per slice component: level, label mask index, centroid

    def degrees(self):
        for n in self.nodes.values():
            n.down = n.up = 0
        for a in self.arcs:
            self.nodes[a.lower].up += 1
            self.nodes[a.upper].down += 1

    @property
    def n_loops(self) -> int:
        """beta = E - V + C (independent cycles)."""
        parent = {n: n for n in self.nodes}

        def find(u):
            while parent[u] != u:
                parent[u] = parent[parent[u]]
                u = parent[u]
            return u

        for a in self.arcs:
            parent[find(a.lower)] = find(a.upper)
        components = len({find(n) for n in self.nodes})
        return len(self.arcs) - len(self.nodes) + components

    def count(self, kind: str) -> int:
        return sum(kind in n.kind.split("+") for n in self.nodes.values())

    def identity_sides(self) -> tuple[int, int]:
        """(saddle multiplicity, #min + #max + 2 beta - 2): equal for a connected graph."""
        lhs = sum(max(n.up - 1, 0) + max(n.down - 1, 0) for n in self.nodes.values())
        rhs = self.count("minimum") + self.count("maximum") + 2 * self.n_loops - 2
        return lhs, rhs


def principal_axis(grid: VoxelGrid) -> int:
    """The coordinate axis closest to the first principal axis of the occupied voxels."""
    pts = grid.occupied()
    cov = np.cov((pts - pts.mean(axis=0)).T)
    w, v = np.linalg.eigh(cov)
    return int(np.argmax(np.abs(v[:, -1])))


def build_reeb_graph(grid: VoxelGrid, axis: int | None = None, min_voxels: int = 2,
                     prune_length: float = 0.0) -> ReebGraph:
    mask = grid.mask
    dim = mask.ndim
    if not mask.any():
        raise ValueError("Reeb graph: the voxelised shape is empty")
    axis = principal_axis(grid) if axis is None else axis
    moved = np.moveaxis(mask, axis, 0)  # slices along the first index
    in_slice_axes = [k for k in range(dim) if k != axis]
    labels, centroids, comp_id = [], {}, {}
    next_id = 0
    for k in range(moved.shape[0]):
        lab, n = ndimage.label(moved[k])  # face connectivity in the slice
        if n:
            sizes = ndimage.sum_labels(np.ones_like(lab), lab, index=np.arange(1, n + 1))
            for l, size in enumerate(sizes, start=1):
                if size < min_voxels:
                    lab[lab == l] = 0
                    continue
                cells = np.argwhere(lab == l).mean(axis=0)
                pos = np.empty(dim)
                pos[axis] = grid.origin[axis] + (k + 0.5) * grid.spacing
                for a, c in zip(in_slice_axes, cells):
                    pos[a] = grid.origin[a] + (c + 0.5) * grid.spacing
                comp_id[(k, l)] = next_id
                centroids[next_id] = (k, pos)
                next_id += 1
        labels.append(lab)
    # slice-graph edges between overlapping components of neighbouring slices
    up_edges: dict[int, list[int]] = {i: [] for i in centroids}
    down_edges: dict[int, list[int]] = {i: [] for i in centroids}
    for k in range(len(labels) - 1):
        a, b = labels[k], labels[k + 1]
        both = (a > 0) & (b > 0)
        for la, lb in set(zip(a[both].tolist(), b[both].tolist())):
            u, v = comp_id[(k, la)], comp_id[(k + 1, lb)]
            up_edges[u].append(v)
            down_edges[v].append(u)
    critical = {i for i in centroids if not (len(down_edges[i]) == 1 and len(up_edges[i]) == 1)}
    nodes = {i: ReebNode(i, centroids[i][1], centroids[i][0]) for i in critical}
    arcs = []
    for start in sorted(critical):
        for nxt in up_edges[start]:
            chain = [start, nxt]
            while chain[-1] not in critical:
                chain.append(up_edges[chain[-1]][0])
            arcs.append(ReebArc(start, chain[-1], np.array([centroids[c][1] for c in chain])))
    graph = ReebGraph(nodes, arcs, axis)
    graph.degrees()
    if prune_length > 0:
        _prune(graph, prune_length)
    return graph


def _prune(graph: ReebGraph, length: float) -> None:
    """Remove leaf arcs shorter than ``length``; merge arcs through nodes that become regular."""
    changed = True
    while changed and len(graph.arcs) > 1:
        changed = False
        for arc in sorted(graph.arcs, key=lambda a: a.length):
            lo, hi = graph.nodes[arc.lower], graph.nodes[arc.upper]
            leaf = (lo.down + lo.up == 1) or (hi.down + hi.up == 1)
            if leaf and arc.length < length:
                graph.arcs.remove(arc)
                for n in (lo, hi):
                    if n.down + n.up == 1:
                        del graph.nodes[n.id]
                graph.degrees()
                _merge_regular(graph)
                changed = True
                break


def _merge_regular(graph: ReebGraph) -> None:
    for n in list(graph.nodes.values()):
        if n.down == 1 and n.up == 1:
            below = next(a for a in graph.arcs if a.upper == n.id)
            above = next(a for a in graph.arcs if a.lower == n.id)
            if below is above:
                continue
            graph.arcs.remove(below)
            graph.arcs.remove(above)
            graph.arcs.append(ReebArc(below.lower, above.upper, np.vstack([below.polyline, above.polyline[1:]])))
            del graph.nodes[n.id]
            graph.degrees()
