"""Smoothing kernels for the numba loops: the reference's formulas (reference.smoothing_kernels, which
gives their sources and constants), selected by an integer id so one compiled loop serves every kernel.
Support-radius convention as in the reference: r in m, H the support radius, W = 0 for r >= H.
"""

from __future__ import annotations

import numpy as np

from reference.smoothing_kernels import SmoothingKernel

from .jit import njit_inline

POLY6, SPIKY, VISCOSITY, CUBIC_SPLINE, WENDLAND_C2 = 0, 1, 2, 3, 4
IDS = {"poly6": POLY6, "spiky": SPIKY, "viscosity": VISCOSITY, "cubic_spline": CUBIC_SPLINE, "wendland_c2": WENDLAND_C2}


def kernel_args(kernel: SmoothingKernel) -> tuple[int, float, float]:
    """(id, normalisation k, support H) of a reference kernel object."""
    return IDS[kernel.name], float(kernel.k), float(kernel.support_radius)


@njit_inline
def value(kid: int, k: float, H: float, r: float) -> float:
    """W(r), 1/m^d. Written with products by 1/H (the compiler hoists the reciprocal out of the pair
    loop; a division per pair costs about as much as the rest of the loop): equal to the reference's
    formula to rounding."""
    if r >= H:
        return 0.0
    inv_h = 1.0 / H
    if kid == WENDLAND_C2:
        q = r * inv_h
        t = 1.0 - q
        t2 = t * t
        return k * t2 * t2 * (1.0 + 4.0 * q)
    if kid == CUBIC_SPLINE:
        q = r * inv_h
        if q <= 0.5:
            return k * (6.0 * (q * q * q - q * q) + 1.0)
        t = 1.0 - q
        return k * 2.0 * t * t * t
    if kid == POLY6:
        t = H * H - r * r
        return k * t * t * t
    if kid == SPIKY:
        t = H - r
        return k * t * t * t
    # viscosity kernel (Müller 2003 eq. 22); infinite at r = 0 as in the reference
    if r <= 0.0:
        return np.inf
    return k * (-(r**3) / (2 * H**3) + r**2 / H**2 + H / (2 * r) - 1.0)


@njit_inline
def dwdr(kid: int, k: float, H: float, r: float) -> float:
    """dW/dr, 1/m^(d+1)."""
    if r >= H:
        return 0.0
    inv_h = 1.0 / H
    if kid == WENDLAND_C2:
        q = r * inv_h
        t = 1.0 - q
        return (-20.0 * k * inv_h) * q * t * t * t
    if kid == CUBIC_SPLINE:
        q = r * inv_h
        if q <= 0.5:
            return (6.0 * k * inv_h) * q * (3.0 * q - 2.0)
        t = 1.0 - q
        return (-6.0 * k * inv_h) * t * t
    if kid == POLY6:
        t = H * H - r * r
        return -6.0 * k * r * t * t
    if kid == SPIKY:
        t = H - r
        return -3.0 * k * t * t
    if r <= 0.0:
        return 0.0
    return k * (-3.0 * r**2 / (2 * H**3) + 2.0 * r / H**2 - H / (2 * r**2))


@njit_inline
def gradient_factor(kid: int, k: float, H: float, r: float) -> float:
    """dW/dr / r, so that grad_i W_ij = factor * r_ij; 0 at r = 0 (as the reference). Where dW/dr has a
    factor q = r / H (Wendland C2, cubic spline inner part, poly6) the division by r cancels and is not
    done."""
    if r <= 0.0 or r >= H:
        return 0.0
    inv_h = 1.0 / H
    if kid == WENDLAND_C2:
        t = 1.0 - r * inv_h
        return (-20.0 * k * inv_h * inv_h) * t * t * t
    if kid == CUBIC_SPLINE:
        q = r * inv_h
        if q <= 0.5:
            return (6.0 * k * inv_h * inv_h) * (3.0 * q - 2.0)
    if kid == POLY6:
        t = H * H - r * r
        return -6.0 * k * t * t
    return dwdr(kid, k, H, r) / r


def laplacian_args(kernel: SmoothingKernel) -> tuple[int, float, float, int]:
    """(id, Laplacian constant, support H, dim) of a kernel with a Laplacian in the reference
    (poly6: its k; viscosity: its k_laplacian); ValueError for the others, as the reference."""
    if kernel.name == "viscosity":
        return VISCOSITY, float(kernel.k_laplacian), float(kernel.support_radius), int(kernel.dim)
    if kernel.name == "poly6":
        return POLY6, float(kernel.k), float(kernel.support_radius), int(kernel.dim)
    raise ValueError(f"{kernel.name} kernel has no Laplacian in the reference")


@njit_inline
def laplacian(kid: int, kl: float, H: float, dim: int, r: float) -> float:
    """lap W(r), 1/m^(d+2): viscosity kernel C (H - r) (equations.md §3.1); poly6 Müller 2003."""
    if r >= H:
        return 0.0
    if kid == VISCOSITY:
        return kl * (H - r)
    h2 = H * H
    q = h2 - r * r
    if dim == 3:
        return -6.0 * kl * q * (3.0 * h2 - 7.0 * r * r)
    return -12.0 * kl * q * (h2 - 3.0 * r * r)
