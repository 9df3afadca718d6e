"""Smoothing kernels for the numba loops: the reference's formulas (reference.smoothing_kernels, which
gives their sources and constants), selected by an integer id so one compiled loop serves every kernel.
Support-radius convention as in the reference: r in m, ``support`` the support radius, W = 0 for r >= support;
``norm`` the kernel's normalisation constant (its k; the Laplacian's for ``laplacian``).
"""

from __future__ import annotations

import numpy as np

from reference.smoothing_kernels import SmoothingKernel

from .jit import njit_inline

POLY6, SPIKY, VISCOSITY, CUBIC_SPLINE, WENDLAND_C2 = 0, 1, 2, 3, 4
IDS = {"poly6": POLY6, "spiky": SPIKY, "viscosity": VISCOSITY, "cubic_spline": CUBIC_SPLINE, "wendland_c2": WENDLAND_C2}


def kernel_args(kernel: SmoothingKernel) -> tuple[int, float, float]:
    """(id, normalisation constant k, support radius) of a reference kernel object."""
    return IDS[kernel.name], float(kernel.k), float(kernel.support_radius)


@njit_inline
def value(kid: int, norm: float, support: float, r: float) -> float:
    """W(r), 1/m^d. Written with products by 1/support (the compiler hoists the reciprocal out of the pair
    loop; a division per pair costs about as much as the rest of the loop): equal to the reference's
    formula to rounding."""
    if r >= support:
        return 0.0
    inv_support = 1.0 / support
    if kid == WENDLAND_C2:
        q = r * inv_support
        t = 1.0 - q
        t2 = t * t
        return norm * t2 * t2 * (1.0 + 4.0 * q)
    if kid == CUBIC_SPLINE:
        q = r * inv_support
        if q <= 0.5:
            return norm * (6.0 * (q * q * q - q * q) + 1.0)
        t = 1.0 - q
        return norm * 2.0 * t * t * t
    if kid == POLY6:
        t = support * support - r * r
        return norm * t * t * t
    if kid == SPIKY:
        t = support - r
        return norm * t * t * t
    # viscosity kernel (Müller 2003 eq. 22); infinite at r = 0 as in the reference
    if r <= 0.0:
        return np.inf
    return norm * (-(r**3) / (2 * support**3) + r**2 / support**2 + support / (2 * r) - 1.0)


@njit_inline
def dwdr(kid: int, norm: float, support: float, r: float) -> float:
    """dW/dr, 1/m^(d+1)."""
    if r >= support:
        return 0.0
    inv_support = 1.0 / support
    if kid == WENDLAND_C2:
        q = r * inv_support
        t = 1.0 - q
        return (-20.0 * norm * inv_support) * q * t * t * t
    if kid == CUBIC_SPLINE:
        q = r * inv_support
        if q <= 0.5:
            return (6.0 * norm * inv_support) * q * (3.0 * q - 2.0)
        t = 1.0 - q
        return (-6.0 * norm * inv_support) * t * t
    if kid == POLY6:
        t = support * support - r * r
        return -6.0 * norm * r * t * t
    if kid == SPIKY:
        t = support - r
        return -3.0 * norm * t * t
    if r <= 0.0:
        return 0.0
    return norm * (-3.0 * r**2 / (2 * support**3) + 2.0 * r / support**2 - support / (2 * r**2))


@njit_inline
def gradient_factor(kid: int, norm: float, support: float, r: float) -> float:
    """dW/dr / r, so that grad_i W_ij = factor * r_ij; 0 at r = 0 (as the reference). Where dW/dr has a
    factor q = r / support (Wendland C2, cubic spline inner part, poly6) the division by r cancels and is not
    done."""
    if r <= 0.0 or r >= support:
        return 0.0
    inv_support = 1.0 / support
    if kid == WENDLAND_C2:
        t = 1.0 - r * inv_support
        return (-20.0 * norm * inv_support * inv_support) * t * t * t
    if kid == CUBIC_SPLINE:
        q = r * inv_support
        if q <= 0.5:
            return (6.0 * norm * inv_support * inv_support) * (3.0 * q - 2.0)
    if kid == POLY6:
        t = support * support - r * r
        return -6.0 * norm * t * t
    return dwdr(kid, norm, support, r) / r


def laplacian_args(kernel: SmoothingKernel) -> tuple[int, float, float, int]:
    """(id, Laplacian constant, support radius, dim) of a kernel with a Laplacian in the reference
    (poly6: its k; viscosity: its k_laplacian); ValueError for the others, as the reference."""
    if kernel.name == "viscosity":
        return VISCOSITY, float(kernel.k_laplacian), float(kernel.support_radius), int(kernel.dim)
    if kernel.name == "poly6":
        return POLY6, float(kernel.k), float(kernel.support_radius), int(kernel.dim)
    raise ValueError(f"{kernel.name} kernel has no Laplacian in the reference")


@njit_inline
def laplacian(kid: int, norm: float, support: float, dim: int, r: float) -> float:
    """lap W(r), 1/m^(d+2): viscosity kernel C (support - r) (equations.md §3.1); poly6 Müller 2003."""
    if r >= support:
        return 0.0
    if kid == VISCOSITY:
        return norm * (support - r)
    h2 = support * support
    q = h2 - r * r
    if dim == 3:
        return -6.0 * norm * q * (3.0 * h2 - 7.0 * r * r)
    return -12.0 * norm * q * (h2 - 3.0 * r * r)
