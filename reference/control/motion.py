"""Motion of the skeletal particles: keyframe sequences and scripted paths (equations.md §7.3, A13).

KeyframeMotion: the skeletal sets of successive keyframes are padded to a common count N (a set
repeats its own particles cyclically), matched by ``scipy.optimize.linear_sum_assignment`` on squared
distance, and interpolated linearly in time, x_c(t) = (1 - s) x_c^k + s x_c^{k+1} (El'Beem
``initTimeArray``); the radii and the fitted RBF weights interpolate the same way (a particle repeated
r times by the padding carries W / r in each copy, so the padded model keeps the fitted density). Velocities are the exact time derivative of
the piecewise-linear motion, (x^{k+1} - x^k) / (t_{k+1} - t_k). Before the first keyframe and after
the last the particles rest.

PathMotion: the skeletal particles of one target are split into groups (the connected parts of the
target, e.g. one letter each); group g follows a scripted polyline of *offsets* from its final
position, traversed at constant speed between its start and end times, so at its end time the group
sits exactly where the target puts it (the last offset must be zero).
"""

from __future__ import annotations

import numpy as np
from scipy.optimize import linear_sum_assignment


def pad_cyclic(points: np.ndarray, n: int) -> np.ndarray:
    reps = int(np.ceil(n / len(points)))
    return np.concatenate([points] * reps)[:n]


def pad_weights(weights: np.ndarray, n: int) -> np.ndarray:
    """The weights of ``pad_cyclic(points, n)``, each divided by how often its particle appears."""
    padded = pad_cyclic(np.asarray(weights, float), n)
    copies = pad_cyclic(np.arange(len(weights)), n)
    return padded / np.bincount(copies, minlength=len(weights))[copies]


EASINGS = ("linear", "smoothstep")


class KeyframeMotion:
    """``easing``: 'linear' (s = u, El'Beem) or 'smoothstep' (s = 3u^2 - 2u^3, so skeletal particles
    leave and reach each keyframe at rest, the animator's ease-in/ease-out), u = (t - t_k)/(t_k+1 - t_k)."""

    def __init__(self, times: list[float], positions: list[np.ndarray], radii: list[np.ndarray],
                 easing: str = "linear", weights: list[np.ndarray] | None = None):
        if easing not in EASINGS:
            raise ValueError(f"unknown easing {easing!r} (known: {', '.join(EASINGS)})")
        self.easing = easing
        if any(b <= a for a, b in zip(times, times[1:])):
            raise ValueError(f"keyframe times must increase, got {times}")
        n = max(len(p) for p in positions)
        if weights is None:
            weights = [np.ones(len(p)) for p in positions]
        pos = [pad_cyclic(positions[0], n)]
        rad = [pad_cyclic(radii[0], n)]
        wts = [pad_weights(weights[0], n)]
        for p, r, w in zip(positions[1:], radii[1:], weights[1:]):
            p, r, w = pad_cyclic(p, n), pad_cyclic(r, n), pad_weights(w, n)
            cost = ((pos[-1][:, None, :] - p[None, :, :]) ** 2).sum(axis=2)
            _, order = linear_sum_assignment(cost)
            pos.append(p[order])
            rad.append(r[order])
            wts.append(w[order])
        self.times = np.asarray(times, float)
        self.positions = np.stack(pos)  # (K, N, d)
        self.radii = np.stack(rad)  # (K, N)
        self.weights = np.stack(wts)  # (K, N), kg/m^3

    @property
    def n(self) -> int:
        return self.positions.shape[1]

    def _segment(self, t):
        if len(self.times) == 1 or t <= self.times[0]:
            return 0, 0.0, 0.0
        if t >= self.times[-1]:
            return len(self.times) - 2, 1.0, 0.0
        k = int(np.searchsorted(self.times, t, side="right") - 1)
        span = self.times[k + 1] - self.times[k]
        u = (t - self.times[k]) / span
        if self.easing == "smoothstep":
            return k, u * u * (3.0 - 2.0 * u), 6.0 * u * (1.0 - u) / span
        return k, u, 1.0 / span

    def state(self, t: float):
        """(positions (N, d), velocities (N, d), radii (N,)) at time t."""
        if len(self.times) == 1:
            return self.positions[0], np.zeros_like(self.positions[0]), self.radii[0]
        k, s, rate = self._segment(t)
        a, b = self.positions[k], self.positions[k + 1]
        x = (1 - s) * a + s * b
        v = (b - a) * rate
        r = (1 - s) * self.radii[k] + s * self.radii[k + 1]
        return x, v, r

    def weights_at(self, t: float) -> np.ndarray:
        """The RBF weights W_c(t) (kg/m^3), interpolated as the positions are."""
        if len(self.times) == 1:
            return self.weights[0]
        k, s, _ = self._segment(t)
        return (1 - s) * self.weights[k] + s * self.weights[k + 1]


class PathMotion:
    def __init__(self, final_positions: np.ndarray, radii: np.ndarray, groups: np.ndarray, paths: list[dict],
                 weights: np.ndarray | None = None):
        self.final = np.asarray(final_positions, float)
        self.radii = np.asarray(radii, float)
        self.weights = np.ones(len(self.final)) if weights is None else np.asarray(weights, float)
        self.groups = np.asarray(groups, int)
        self.paths = {}
        for p in paths:
            offsets = np.asarray(p["offsets"], float)
            if offsets.ndim != 2 or offsets.shape[1] != self.final.shape[1] or len(offsets) < 2:
                raise ValueError("a path needs at least two offsets of the case dimension")
            if np.any(offsets[-1] != 0):
                raise ValueError(f"path of group {p['group']}: the last offset must be zero, got {offsets[-1].tolist()}")
            if not p["end"] > p["start"]:
                raise ValueError(f"path of group {p['group']}: end {p['end']} must be after start {p['start']}")
            seg = np.linalg.norm(np.diff(offsets, axis=0), axis=1)
            self.paths[int(p["group"])] = (offsets, np.concatenate([[0.0], np.cumsum(seg)]), float(p["start"]), float(p["end"]))

    @property
    def n(self) -> int:
        return len(self.final)

    def state(self, t: float):
        x = self.final.copy()
        v = np.zeros_like(x)
        for g, (offsets, s, t0, t1) in self.paths.items():
            sel = self.groups == g
            frac = np.clip((t - t0) / (t1 - t0), 0.0, 1.0)
            target = frac * s[-1]
            off = np.array([np.interp(target, s, offsets[:, k]) for k in range(offsets.shape[1])])
            x[sel] += off
            if t0 < t < t1 and s[-1] > 0:
                k = min(int(np.searchsorted(s, target, side="right") - 1), len(offsets) - 2)
                direction = (offsets[k + 1] - offsets[k]) / max(s[k + 1] - s[k], 1e-300)
                v[sel] = direction * s[-1] / (t1 - t0)
        return x, v, self.radii

    def weights_at(self, t: float) -> np.ndarray:
        """The RBF weights W_c (kg/m^3): the last keyframe's, carried along the paths."""
        return self.weights
