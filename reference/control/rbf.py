"""Gaussian RBF density model of the skeletal particles and its fit (paper §4.1; equations.md §6).

Model: rho^(x) = sum_i W_i phi_i(x), phi_i(x) = exp(-|x - c_i|^2 / h_i^2) (Orr 1996 §3.1; no factor 2,
no normalisation). Targets: y_k = rho0 at voxel centres inside the shape and 0 in an exterior band.

Fit, all on the one problem P(lambda, h):  min_w ||H w - y||^2 + lambda ||w||^2  s.t. w >= 0
* lambda from generalised cross-validation on the unconstrained ridge (Orr §6.1 re-estimation,
  checked against a bounded minimisation of GCV(lambda)) — equations.md A10;
* positive weights by SQP (scipy SLSQP), the paper's solver;
* cross-checks with the radii fixed: cvxpy (Clarabel) and scipy NNLS on [H; sqrt(lambda) I] w ~ [y; 0];
  objectives must agree to 1e-6 relative and weights to 1e-4 of the largest weight, else FitMismatch;
* joint fit of weights and radii (z = (w, log h)) by SLSQP, then the convex problem re-solved at the
  fitted radii and cross-checked again.

Optionally (``conserve_mass``, an extension: the paper leaves the model's total open) the fit keeps the
target's mass, sum_i W_i (sqrt(pi) h_i)^d = rho0 V with V the target's voxel volume (its lattice cells
x dx^d), as one linear equality on the weights (and, in the joint fit, one smooth equality in (w, log h)):
SLSQP and cvxpy take it as a constraint, NNLS as a row of weight mu = 1e4 ||H||_F / ||a|| (a penalty
whose constraint residual is O(1 / mu^2), below the agreement tolerances). Without it the unconstrained
fit's Gaussian tails make the counts n_i sum 5-14 % above V / dx^d on this suite's targets.

The fit is solved on y / rho0 (weights scale with y, lambda does not) and scaled back.
From the fit: cut-off radius for control h_c = kappa h_i (kappa = 2, A11) and the fluid particles a
centre carries, n_i = W_i (sqrt(pi) h_i)^d / m_fluid.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import minimize, minimize_scalar, nnls

OBJECTIVE_RTOL = 1e-6
WEIGHT_ATOL_FRACTION = 1e-4


class FitMismatch(RuntimeError):
    """SLSQP, cvxpy and NNLS disagree beyond the stated tolerances."""


def squared_distances(samples: np.ndarray, centres: np.ndarray) -> np.ndarray:
    """|x_k - c_i|^2 (m^2), (samples, centres)."""
    return ((samples[:, None, :] - centres[None, :, :]) ** 2).sum(axis=2)


def gaussians(d2: np.ndarray, radii: np.ndarray) -> np.ndarray:
    """H_ki = phi_i(x_k) = exp(-|x_k - c_i|^2 / h_i^2) from the squared distances."""
    return np.exp(-d2 / radii[None, :] ** 2)


def design_matrix(samples: np.ndarray, centres: np.ndarray, radii: np.ndarray) -> np.ndarray:
    return gaussians(squared_distances(samples, centres), radii)


def objective(H, y, lam, w) -> float:
    r = H @ w - y
    return float(r @ r + lam * w @ w)


def gcv(H, y, lam) -> float:
    """Orr §5.2: sigma^2_GCV = p y^T P^2 y / (tr P)^2, P = I - H A^-1 H^T, A = H^T H + lambda I."""
    p, N = H.shape
    A = H.T @ H + lam * np.eye(N)
    Py = y - H @ np.linalg.solve(A, H.T @ y)
    trP = p - np.trace(np.linalg.solve(A, H.T @ H))
    return float(p * (Py @ Py) / trP**2)


def gcv_lambda(H, y, lam0: float = 1e-2, iterations: int = 200) -> tuple[float, int]:
    """Orr's re-estimation lambda <- y^T P^2 y tr(A^-1 - lambda A^-2) / (w^T A^-1 w tr P)."""
    p, N = H.shape
    lam = lam0
    for it in range(1, iterations + 1):
        A = H.T @ H + lam * np.eye(N)
        Ainv = np.linalg.inv(A)
        w = Ainv @ H.T @ y
        Py = y - H @ w
        trP = p - np.trace(Ainv @ H.T @ H)
        new = (Py @ Py) * np.trace(Ainv - lam * Ainv @ Ainv) / ((w @ Ainv @ w) * trP)
        if not np.isfinite(new) or new <= 0:
            break
        if abs(new - lam) <= 1e-8 * lam:
            return float(new), it
        lam = new
    # fall back to a bounded direct minimisation of GCV in log lambda
    res = minimize_scalar(lambda t: gcv(H, y, 10.0**t), bounds=(-10, 3), method="bounded")
    return float(10.0**res.x), iterations


def solve_slsqp(H, y, lam, w0=None, mass=None) -> np.ndarray:
    """``mass``: None, or (a, V) for the equality a . w = V (module doc)."""
    N = H.shape[1]
    HtH, Hty = H.T @ H, H.T @ y
    w0 = np.full(N, max(float(y.mean()), 1e-3)) if w0 is None else np.maximum(w0, 0.0)
    cons = [] if mass is None else [{"type": "eq", "fun": lambda w: mass[0] @ w - mass[1], "jac": lambda w: mass[0]}]
    res = minimize(lambda w: objective(H, y, lam, w), w0, jac=lambda w: 2 * (HtH @ w - Hty) + 2 * lam * w,
                   method="SLSQP", bounds=[(0.0, None)] * N, constraints=cons, options={"ftol": 1e-15, "maxiter": 2000})
    return np.maximum(res.x, 0.0)


def solve_nnls(H, y, lam, mass=None) -> np.ndarray:
    N = H.shape[1]
    A = np.vstack([H, np.sqrt(lam) * np.eye(N)])
    b = np.concatenate([y, np.zeros(N)])
    if mass is not None:  # the equality as a heavy row (module doc)
        mu = 1e4 * np.linalg.norm(H) / np.linalg.norm(mass[0])
        A = np.vstack([A, mu * mass[0][None, :]])
        b = np.concatenate([b, [mu * mass[1]]])
    return nnls(A, b, maxiter=50 * N)[0]


def solve_cvxpy(H, y, lam, mass=None) -> np.ndarray:
    import cvxpy as cp

    w = cp.Variable(H.shape[1])
    cons = [w >= 0] + ([] if mass is None else [mass[0] @ w == mass[1]])
    prob = cp.Problem(cp.Minimize(cp.sum_squares(H @ w - y) + lam * cp.sum_squares(w)), cons)
    prob.solve(solver=cp.CLARABEL, tol_gap_abs=1e-12, tol_gap_rel=1e-12, tol_feas=1e-12)
    return np.maximum(np.asarray(w.value), 0.0)


@dataclass
class Agreement:
    objective_slsqp: float
    objective_cvxpy: float
    objective_nnls: float
    max_weight_diff_cvxpy: float  # as a fraction of the largest weight
    max_weight_diff_nnls: float

    @property
    def objective_rel_diff(self) -> float:
        objs = np.array([self.objective_slsqp, self.objective_cvxpy, self.objective_nnls])
        return float((objs.max() - objs.min()) / max(abs(objs.min()), 1e-300))

    def check(self) -> None:
        if self.objective_rel_diff > OBJECTIVE_RTOL:
            raise FitMismatch(f"RBF fit: solver objectives differ by {self.objective_rel_diff:.3g} relative (> {OBJECTIVE_RTOL})")
        worst = max(self.max_weight_diff_cvxpy, self.max_weight_diff_nnls)
        if worst > WEIGHT_ATOL_FRACTION:
            raise FitMismatch(f"RBF fit: weights differ by {worst:.3g} of the largest weight (> {WEIGHT_ATOL_FRACTION})")


def cross_check(H, y, lam, w_slsqp, mass=None) -> tuple[Agreement, dict]:
    t0 = time.perf_counter()
    w_cvx = solve_cvxpy(H, y, lam, mass)
    t1 = time.perf_counter()
    w_nn = solve_nnls(H, y, lam, mass)
    t2 = time.perf_counter()
    scale = max(float(np.abs(w_nn).max()), 1e-300)
    ag = Agreement(objective(H, y, lam, w_slsqp), objective(H, y, lam, w_cvx), objective(H, y, lam, w_nn),
                   float(np.abs(w_cvx - w_slsqp).max() / scale), float(np.abs(w_nn - w_slsqp).max() / scale))
    return ag, {"cvxpy": t1 - t0, "nnls": t2 - t1}


@dataclass
class RBFFit:
    centres: np.ndarray  # (N, d), m
    radii: np.ndarray  # (N,), m
    weights: np.ndarray  # (N,), kg/m^3
    lam: float
    gcv_iterations: int
    agreement: Agreement
    timings: dict = field(default_factory=dict)
    n_samples: int = 0
    negative_ridge_weights: int = 0

    def density(self, x: np.ndarray) -> np.ndarray:
        return design_matrix(np.asarray(x, float), self.centres, self.radii) @ self.weights

    def control_radii(self, kappa: float = 2.0) -> np.ndarray:
        return kappa * self.radii

    def masses(self) -> np.ndarray:
        """M_i = W_i (sqrt(pi) h_i)^d, kg (per metre in 2D)."""
        d = self.centres.shape[1]
        return self.weights * (np.sqrt(np.pi) * self.radii) ** d

    def particle_counts(self, fluid_mass: float) -> np.ndarray:
        return self.masses() / fluid_mass


def sample_targets(target, spacing: float, band: float, max_samples: int = 2500):
    """Voxel centres inside (y = 1) and in an exterior band of width ``band`` (y = 0); thinned by a
    deterministic stride to at most ``max_samples``."""
    from .voxels import voxelise

    grid = voxelise(target, spacing, pad=int(np.ceil(band / spacing)) + 1)
    centres = grid.centres()
    inside = grid.mask.ravel()
    sd = target.signed_distance(centres)
    use = inside | (sd <= band)
    x, y = centres[use], inside[use].astype(float)
    stride = max(1, int(np.ceil(len(x) / max_samples)))
    return x[::stride], y[::stride]


def gaussian_volumes(radii: np.ndarray, dim: int) -> np.ndarray:
    """a_i = (sqrt(pi) h_i)^d: the integral of exp(-r^2 / h_i^2) over R^d (m^d)."""
    return (np.sqrt(np.pi) * radii) ** dim


def initial_radii(target, centres: np.ndarray, spacing: float) -> np.ndarray:
    """h0: the median nearest-centre distance (half the target's smallest extent for one centre), at
    least 2 dx, the same for every centre (m)."""
    N = len(centres)
    if N > 1:
        from scipy.spatial import cKDTree

        nn = cKDTree(centres).query(centres, k=2)[0][:, 1]
        h0 = np.full(N, float(np.median(nn)))
    else:
        lo, hi = target.bounds()
        h0 = np.full(N, 0.5 * float(np.min(hi - lo)))
    return np.maximum(h0, 2 * spacing)


def joint_fit(x, y, centres, lam, w, h0, radius_bounds, volume=None) -> tuple[np.ndarray, np.ndarray]:
    """The joint fit of weights and radii, z = (w, log h), by SLSQP from (w, h0), radii within
    radius_bounds x h0 (and the mass equality where ``volume`` is given). Returns (the fitted radii, or
    h0 where the joint fit does not lower the objective within the equality; the joint fit's weights)."""
    N, d = centres.shape
    lo_h, hi_h = radius_bounds[0] * h0, radius_bounds[1] * h0
    d2 = squared_distances(x, centres)  # the samples and centres stay; only the radii move
    last = {}  # SLSQP asks for J and dJ at the same z: H(h) is made once for both

    def design(hh):
        if last.get("h") is None or not np.array_equal(last["h"], hh):
            last["h"], last["H"] = hh.copy(), gaussians(d2, hh)
        return last["H"]

    def J(z):
        ww, hh = z[:N], np.exp(z[N:])
        return objective(design(hh), y, lam, ww)

    def dJ(z):
        ww, hh = z[:N], np.exp(z[N:])
        Hh = design(hh)
        r = Hh @ ww - y
        gw = 2 * Hh.T @ r + 2 * lam * ww
        # d phi / d log h = phi * 2 d2 / h^2
        gl = 2 * ((r[:, None] * Hh * 2 * d2 / hh[None, :] ** 2) * ww[None, :]).sum(axis=0)
        return np.concatenate([gw, gl])

    z0 = np.concatenate([w, np.log(h0)])
    bounds = [(0.0, None)] * N + list(zip(np.log(lo_h), np.log(hi_h)))
    cons = []
    if volume is not None:  # sum_i w_i pi^(d/2) exp(d log h_i) = V
        def g(z):
            return gaussian_volumes(np.exp(z[N:]), d) @ z[:N] - volume

        def dg(z):
            a = gaussian_volumes(np.exp(z[N:]), d)
            return np.concatenate([a, d * z[:N] * a])

        cons = [{"type": "eq", "fun": g, "jac": dg}]
    res = minimize(J, z0, jac=dJ, method="SLSQP", bounds=bounds, constraints=cons,
                   options={"ftol": 1e-12, "maxiter": 500})
    feasible = volume is None or abs(g(res.x)) <= 1e-6 * volume
    return (np.exp(res.x[N:]) if res.fun < J(z0) and feasible else h0), res.x[:N]


def fit_rbf(target, centres: np.ndarray, rest_density: float, spacing: float, fit_radii: bool = True,
            radius_bounds: tuple[float, float] = (0.5, 3.0), max_samples: int = 2500,
            conserve_mass: bool = False) -> RBFFit:
    """Fit the RBF density to ``target`` with centres at the skeletal particles (see module doc)."""
    centres = np.asarray(centres, float)
    N, d = centres.shape
    volume = None
    if conserve_mass:
        from .voxels import voxelise

        volume = float(voxelise(target, spacing).mask.sum()) * spacing**d  # V: the target's lattice cells x dx^d
    timings = {}
    t0 = time.perf_counter()
    h0 = initial_radii(target, centres, spacing)
    x, y = sample_targets(target, spacing, band=2 * float(h0.max()), max_samples=max_samples)
    H = design_matrix(x, centres, h0)
    lam, iters = gcv_lambda(H, y)
    ridge = np.linalg.solve(H.T @ H + lam * np.eye(N), H.T @ y)
    timings["gcv"] = time.perf_counter() - t0
    t1 = time.perf_counter()
    mass = None if volume is None else (gaussian_volumes(h0, d), volume)
    w = solve_slsqp(H, y, lam, ridge, mass)
    timings["slsqp"] = time.perf_counter() - t1
    radii = h0
    if fit_radii:
        t2 = time.perf_counter()
        radii, w_joint = joint_fit(x, y, centres, lam, w, h0, radius_bounds, volume)
        H = design_matrix(x, centres, radii)
        mass = None if volume is None else (gaussian_volumes(radii, d), volume)
        w = solve_slsqp(H, y, lam, w_joint, mass)  # the convex problem at the fitted radii
        timings["joint_slsqp"] = time.perf_counter() - t2
    agreement, t = cross_check(H, y, lam, w, mass)
    timings.update(t)
    agreement.check()
    return RBFFit(centres, radii, w * rest_density, lam, iters, agreement, timings, len(x),
                  int(np.count_nonzero(ridge < 0)))
