"""Smoothing kernels for the numba loops: the reference's formulas (reference.smoothing_kernels, which
gives their sources and constants), selected by an integer id so one compiled loop serves every kernel.
Support-radius convention as in the reference: r in m, H the support radius, W = 0 for r >= H.
"""

from __future__ import annotations

import numpy as np

from reference.smoothing_kernels import SmoothingKernel

from .jit import njit

POLY6, SPIKY, VISCOSITY, CUBIC_SPLINE, WENDLAND_C2 = 0, 1, 2, 3, 4
IDS = {"poly6": POLY6, "spiky": SPIKY, "viscosity": VISCOSITY, "cubic_spline": CUBIC_SPLINE, "wendland_c2": WENDLAND_C2}


def kernel_args(kernel: SmoothingKernel) -> tuple[int, float, float]:
    """(id, normalisation k, support H) of a reference kernel object."""
    return IDS[kernel.name], float(kernel.k), float(kernel.support_radius)


@njit
def value(kid: int, k: float, H: float, r: float) -> float:
    """W(r), 1/m^d."""
    if r >= H:
        return 0.0
    if kid == WENDLAND_C2:
        q = r / H
        t = 1.0 - q
        return k * t**4 * (1.0 + 4.0 * q)
    if kid == CUBIC_SPLINE:
        q = r / H
        if q <= 0.5:
            return k * (6.0 * (q**3 - q**2) + 1.0)
        return k * 2.0 * (1.0 - q) ** 3
    if kid == POLY6:
        return k * (H * H - r * r) ** 3
    if kid == SPIKY:
        return k * (H - r) ** 3
    # viscosity kernel (Müller 2003 eq. 22); infinite at r = 0 as in the reference
    if r <= 0.0:
        return np.inf
    return k * (-(r**3) / (2 * H**3) + r**2 / H**2 + H / (2 * r) - 1.0)


@njit
def dwdr(kid: int, k: float, H: float, r: float) -> float:
    """dW/dr, 1/m^(d+1)."""
    if r >= H:
        return 0.0
    if kid == WENDLAND_C2:
        q = r / H
        t = 1.0 - q
        return -20.0 * k * q * t**3 / H
    if kid == CUBIC_SPLINE:
        q = r / H
        if q <= 0.5:
            return k * 6.0 * q * (3.0 * q - 2.0) / H
        return -k * 6.0 * (1.0 - q) ** 2 / H
    if kid == POLY6:
        return -6.0 * k * r * (H * H - r * r) ** 2
    if kid == SPIKY:
        return -3.0 * k * (H - r) ** 2
    if r <= 0.0:
        return 0.0
    return k * (-3.0 * r**2 / (2 * H**3) + 2.0 * r / H**2 - H / (2 * r**2))


@njit
def gradient_factor(kid: int, k: float, H: float, r: float) -> float:
    """dW/dr / r, so that grad_i W_ij = factor * r_ij; 0 at r = 0 (as the reference)."""
    if r <= 0.0:
        return 0.0
    return dwdr(kid, k, H, r) / r


def laplacian_args(kernel: SmoothingKernel) -> tuple[int, float, float, int]:
    """(id, Laplacian constant, support H, dim) of a kernel with a Laplacian in the reference
    (poly6: its k; viscosity: its k_laplacian); ValueError for the others, as the reference."""
    if kernel.name == "viscosity":
        return VISCOSITY, float(kernel.k_laplacian), float(kernel.support_radius), int(kernel.dim)
    if kernel.name == "poly6":
        return POLY6, float(kernel.k), float(kernel.support_radius), int(kernel.dim)
    raise ValueError(f"{kernel.name} kernel has no Laplacian in the reference")


@njit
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
