"""SPH smoothing kernels in 2D and 3D.

Convention: every kernel is written with its **support radius** ``support_radius`` (the kernel is 0
for r >= support_radius). Müller's kernels use it natively (Müller, Charypar, Gross 2003, SCA, §3.5);
the cubic spline and Wendland C2 are given in their support-radius forms (SPlisHSPlasH ``CubicKernel``,
Wendland 1995), which equal the smoothing-length forms with support = 2 x smoothing length.
The constants below are those of ``shared/design/equations.md`` §3 (derived symbolically; tests check
that each kernel integrates to 1 and that each gradient matches finite differences).

Units: r in m; W in 1/m^d; dW/dr in 1/m^(d+1); Laplacian in 1/m^(d+2).

Each kernel offers ``value(r)``, ``dwdr(r)`` (radial derivative), ``gradient(r_ij, r)`` (with respect
to x_i, = dW/dr r_ij/r, 0 at r = 0) and, where an effect needs it, ``laplacian(r)``.
"""

from __future__ import annotations

import numpy as np

PI = np.pi


class SmoothingKernel:
    """Base class: a radial kernel W(r, support_radius) in dimension ``dim``."""

    name = "base"

    def __init__(self, support_radius: float, dim: int):
        if dim not in (2, 3):
            raise ValueError(f"kernel dimension must be 2 or 3, got {dim}")
        if not support_radius > 0:
            raise ValueError(f"support_radius must be > 0, got {support_radius}")
        self.support_radius = float(support_radius)
        self.dim = dim

    def value(self, r: np.ndarray) -> np.ndarray:
        raise NotImplementedError

    def dwdr(self, r: np.ndarray) -> np.ndarray:
        raise NotImplementedError

    def laplacian(self, r: np.ndarray) -> np.ndarray:
        raise NotImplementedError(f"{self.name} kernel has no Laplacian in the reference")

    def gradient(self, r_ij: np.ndarray, r: np.ndarray) -> np.ndarray:
        """grad_i W(x_i - x_j) = dW/dr * r_ij / r; zero where r == 0."""
        r = np.asarray(r, dtype=np.float64)
        safe = np.where(r > 0.0, r, 1.0)
        factor = np.where(r > 0.0, self.dwdr(r) / safe, 0.0)
        return r_ij * factor[:, None]

    def __repr__(self) -> str:
        return f"{type(self).__name__}(support_radius={self.support_radius}, dim={self.dim})"


class Poly6(SmoothingKernel):
    """W = K (h^2 - r^2)^3, K = 315/(64 pi h^9) in 3D, 4/(pi h^8) in 2D (Müller 2003 eq. 20)."""

    name = "poly6"

    def __init__(self, support_radius, dim):
        super().__init__(support_radius, dim)
        h = self.support_radius
        self.k = 315.0 / (64.0 * PI * h**9) if dim == 3 else 4.0 / (PI * h**8)

    def value(self, r):
        h2 = self.support_radius**2
        q = np.clip(h2 - np.asarray(r, dtype=np.float64) ** 2, 0.0, None)
        return self.k * q**3

    def dwdr(self, r):
        # dW/dr = -6 K r (h^2 - r^2)^2: 3D -945/(32 pi h^9), 2D -24/(pi h^8) times r (h^2-r^2)^2
        r = np.asarray(r, dtype=np.float64)
        q = np.clip(self.support_radius**2 - r**2, 0.0, None)
        return -6.0 * self.k * r * q**2

    def laplacian(self, r):
        # 3D: -945/(32 pi h^9)(h^2 - r^2)(3h^2 - 7r^2); 2D: -48/(pi h^8)(h^2 - r^2)(h^2 - 3r^2)
        r = np.asarray(r, dtype=np.float64)
        h2 = self.support_radius**2
        q = np.clip(h2 - r**2, 0.0, None)
        if self.dim == 3:
            return -6.0 * self.k * q * (3.0 * h2 - 7.0 * r**2)
        return -12.0 * self.k * q * (h2 - 3.0 * r**2)


class Spiky(SmoothingKernel):
    """W = K (h - r)^3, K = 15/(pi h^6) in 3D, 10/(pi h^5) in 2D (Müller 2003 eq. 21)."""

    name = "spiky"

    def __init__(self, support_radius, dim):
        super().__init__(support_radius, dim)
        h = self.support_radius
        self.k = 15.0 / (PI * h**6) if dim == 3 else 10.0 / (PI * h**5)

    def value(self, r):
        q = np.clip(self.support_radius - np.asarray(r, dtype=np.float64), 0.0, None)
        return self.k * q**3

    def dwdr(self, r):
        # 3D: -45/(pi h^6)(h - r)^2; 2D: -30/(pi h^5)(h - r)^2
        q = np.clip(self.support_radius - np.asarray(r, dtype=np.float64), 0.0, None)
        return -3.0 * self.k * q**2


class ViscosityKernel(SmoothingKernel):
    """Müller 2003 eq. 22: W = K(-r^3/(2h^3) + r^2/h^2 + h/(2r) - 1), K = 15/(2 pi h^3) (3D), 10/(3 pi h^2) (2D).

    Its Laplacian is taken as C (h - r) with C = 45/(pi h^6) in 3D (Müller's exact value) and
    C = 40/(pi h^5) in 2D, the second-moment-consistent constant of equations.md §3.1 (the exact 2D
    Laplacian of the 2D-normalised kernel is singular at r = 0 and not of this form).
    """

    name = "viscosity"

    def __init__(self, support_radius, dim):
        super().__init__(support_radius, dim)
        h = self.support_radius
        self.k = 15.0 / (2.0 * PI * h**3) if dim == 3 else 10.0 / (3.0 * PI * h**2)
        self.k_laplacian = 45.0 / (PI * h**6) if dim == 3 else 40.0 / (PI * h**5)

    def value(self, r):
        h = self.support_radius
        r = np.asarray(r, dtype=np.float64)
        inside = (r > 0.0) & (r < h)
        rs = np.where(inside, r, h)
        w = self.k * (-(rs**3) / (2 * h**3) + rs**2 / h**2 + h / (2 * rs) - 1.0)
        return np.where(inside, w, np.where(r <= 0.0, np.inf, 0.0))

    def dwdr(self, r):
        h = self.support_radius
        r = np.asarray(r, dtype=np.float64)
        inside = (r > 0.0) & (r < h)
        rs = np.where(inside, r, h)
        d = self.k * (-3.0 * rs**2 / (2 * h**3) + 2.0 * rs / h**2 - h / (2 * rs**2))
        return np.where(inside, d, 0.0)

    def laplacian(self, r):
        q = np.clip(self.support_radius - np.asarray(r, dtype=np.float64), 0.0, None)
        return self.k_laplacian * q


class CubicSpline(SmoothingKernel):
    """Monaghan 1992 M4 spline, support-radius form (q = r/H):
    W = k(6(q^3 - q^2) + 1) for q <= 1/2, 2k(1 - q)^3 for 1/2 < q <= 1; k = 8/(pi H^3) (3D), 40/(7 pi H^2) (2D).
    """

    name = "cubic_spline"

    def __init__(self, support_radius, dim):
        super().__init__(support_radius, dim)
        H = self.support_radius
        self.k = 8.0 / (PI * H**3) if dim == 3 else 40.0 / (7.0 * PI * H**2)

    def value(self, r):
        q = np.asarray(r, dtype=np.float64) / self.support_radius
        inner = 6.0 * (q**3 - q**2) + 1.0
        outer = 2.0 * np.clip(1.0 - q, 0.0, None) ** 3
        return self.k * np.where(q <= 0.5, inner, outer)

    def dwdr(self, r):
        q = np.asarray(r, dtype=np.float64) / self.support_radius
        inner = 6.0 * q * (3.0 * q - 2.0)
        outer = -6.0 * np.clip(1.0 - q, 0.0, None) ** 2
        return self.k * np.where(q <= 0.5, inner, outer) / self.support_radius


class WendlandC2(SmoothingKernel):
    """Wendland C2 (Wendland 1995; Dehnen & Aly 2012), q = r/H: W = k (1 - q)^4 (1 + 4q),
    k = 21/(2 pi H^3) (3D), 7/(pi H^2) (2D); dW/dq = -20 k q (1 - q)^3.
    """

    name = "wendland_c2"

    def __init__(self, support_radius, dim):
        super().__init__(support_radius, dim)
        H = self.support_radius
        self.k = 21.0 / (2.0 * PI * H**3) if dim == 3 else 7.0 / (PI * H**2)

    def value(self, r):
        q = np.asarray(r, dtype=np.float64) / self.support_radius
        t = np.clip(1.0 - q, 0.0, None)
        return self.k * t**4 * (1.0 + 4.0 * q)

    def dwdr(self, r):
        q = np.asarray(r, dtype=np.float64) / self.support_radius
        t = np.clip(1.0 - q, 0.0, None)
        return -20.0 * self.k * q * t**3 / self.support_radius


KERNELS: dict[str, type[SmoothingKernel]] = {
    k.name: k for k in (Poly6, Spiky, ViscosityKernel, CubicSpline, WendlandC2)
}


def make_kernel(name: str, support_radius: float, dim: int) -> SmoothingKernel:
    """Kernel by its case-file name (``poly6``, ``spiky``, ``viscosity``, ``cubic_spline``, ``wendland_c2``)."""
    try:
        cls = KERNELS[name]
    except KeyError:
        raise ValueError(f"unknown smoothing kernel {name!r}; known: {sorted(KERNELS)}") from None
    return cls(support_radius, dim)


def lattice_sum(kernel: SmoothingKernel, spacing: float) -> float:
    """sum_j W(x_i - x_j) over a perfect square/cubic lattice of spacing ``spacing`` (self term included).

    Used to calibrate the particle mass m = rho0 / lattice_sum * ... so that density summation gives
    exactly rho0 on the initial interior lattice (equations.md §3.4 recommendation).
    """
    n = int(np.ceil(kernel.support_radius / spacing)) + 1
    axis = np.arange(-n, n + 1) * spacing
    grids = np.meshgrid(*([axis] * kernel.dim), indexing="ij")
    r = np.sqrt(sum(g**2 for g in grids)).ravel()
    return float(np.sum(kernel.value(r)))


def lattice_neighbours(kernel: SmoothingKernel, spacing: float, dim: int):
    """The neighbours j of a particle i at the origin of the perfect lattice (spacing ``spacing``) within
    the support: (x_ij = x_i - x_j (m), |x_ij| (m), grad_i W_ij (1/m^(d+1))). For the lattice calibrations of
    the operators (viscosity_morris1997.lattice_laplacian, pressure_monaghan1992.lattice_gradient)."""
    reach = int(np.ceil(kernel.support_radius / spacing))
    axis = np.arange(-reach, reach + 1) * spacing
    x_j = np.stack(np.meshgrid(*([axis] * dim), indexing="ij"), axis=-1).reshape(-1, dim)
    r = np.linalg.norm(x_j, axis=1)
    inside = (r > 0.0) & (r < kernel.support_radius)
    x_ij, r = -x_j[inside], r[inside]
    return x_ij, r, kernel.gradient(x_ij, r)
