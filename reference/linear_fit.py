"""The linear moving-least-squares fit of a fluid field over each particle's fluid neighbours.

Used by reference.steppers.dfsph to filter its density solve's source (``source_filter = "linear_fit"``, see that
module). For a fluid particle i and the fluid particles j within the support (j = i included), with
kernel weights W_ij = W(|x_i - x_j|) and the basis P_ij = [1, (x_j - x_i) / h] (h the support radius, so
the entries of M are of one order of magnitude), the fit f(x) = a + b . (x - x_i) minimising
sum_j W_ij (f(x_j) - f_j)^2 has the value at x_i (Lancaster & Salkauskas 1981; in SPH, Dilts 1999 and
the MLS density filter of Colagrossi & Landrini 2003, J. Comput. Phys. 191:448, §2.4)

    a_i = sum_j w_ij f_j,   w_ij = W_ij P_ij . y_i,   M_i y_i = e_0,   M_i = sum_j W_ij P_ij P_ij^T

which reproduces every field linear in x exactly, on a full support and beside a wall or a free surface
alike (a Shepard average sum_j W_ij f_j / sum_j W_ij does not: it is one-sided there). A field that
alternates from particle to particle (the lattice's checkerboard) it averages away. Where M_i is near
singular (a particle whose fluid neighbours lie nearly on a line, or a plane in 3D: a splash), there is
no fit to make and the particle keeps its own value (w_ii = 1). The bound on the condition number of M_i,
``MAX_CONDITION`` = 1e4, is 270 times the largest on the suite's start lattices (measured: 13-17 inside
the fluid, up to 37 at a wall, a free surface or a corner, for Wendland C2 at 3-4 dx and the cubic spline
at 2 dx, 2D and 3D) and far below where a solve loses its digits (1e16). Units: w_ij dimensionless.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

MAX_CONDITION = 1.0e4  # of M_i above which a particle keeps its own value (see the module doc)


def linear_fit_matrix(i: np.ndarray, j: np.ndarray, r_ij: np.ndarray, w_pairs: np.ndarray, w_self: float,
                      fluid: np.ndarray, h: float) -> sp.csr_matrix:
    """(n, n) sparse matrix F with (F f)_i = a_i on fluid rows (0 on walls), from the directed pairs (i, j)
    with r_ij = x_i - x_j (m) and their kernel values ``w_pairs`` = W_ij (1/m^d), the self value
    ``w_self`` = W(0), the fluid mask and the support radius h (m). Pairs with a wall particle on either
    side are left out."""
    n, d = len(fluid), r_ij.shape[1]
    keep = fluid[i] & fluid[j]
    rows = np.flatnonzero(fluid)
    ii = np.concatenate([i[keep], rows])
    jj = np.concatenate([j[keep], rows])
    w = np.concatenate([w_pairs[keep], np.full(len(rows), float(w_self))])
    basis = np.concatenate([np.ones((len(ii), 1)), np.concatenate([-r_ij[keep], np.zeros((len(rows), d))]) / h],
                           axis=1)  # P_ij = [1, (x_j - x_i) / h]
    moments = np.zeros((n, d + 1, d + 1))  # M_i
    for a in range(d + 1):
        for b in range(a, d + 1):
            moments[:, a, b] = moments[:, b, a] = np.bincount(ii, weights=w * basis[:, a] * basis[:, b], minlength=n)
    fits = np.zeros(n, dtype=bool)
    fits[rows] = np.linalg.cond(moments[rows]) <= MAX_CONDITION
    y = np.zeros((n, d + 1))
    e0 = np.zeros((int(fits.sum()), d + 1, 1))
    e0[:, 0] = 1.0
    y[fits] = np.linalg.solve(moments[fits], e0)[..., 0]
    weights = np.where(fits[ii], w * np.einsum("ij,ij->i", basis, y[ii]), 0.0)
    keeps = rows[~fits[rows]]  # no fit: the particle's own value
    F = sp.csr_matrix((np.concatenate([weights, np.ones(len(keeps))]),
                       (np.concatenate([ii, keeps]), np.concatenate([jj, keeps]))), shape=(n, n))
    return F
