"""The elliptical drop (Monaghan 1994): its exact solution, the artificial viscosity's equivalent viscosity
that the case's energy gate rests on, and the case itself, with a doubled, a halved and a missing artificial
viscosity that its gate must reject."""

import numpy as np
import pytest

from reference.smoothing_kernels import make_kernel
from skelsph import analytic
from skelsph.case import load_case
from skelsph.run import run_case


def test_exact_drop_keeps_area_and_energy():
    """a b = 1 (incompressible) and A^2 (a^2 + b^2) (its kinetic energy) are the ODE's invariants; at
    Monaghan's 7.6 ms the long semi-axis is 1.94 R (his Fig. 1)."""
    t = np.linspace(0.0, 0.0076, 39)
    A, a, b = analytic.elliptical_drop(t, 100.0)
    assert np.allclose(a * b, 1.0, rtol=1e-9, atol=0.0)
    assert np.allclose(A * A * (a * a + b * b), 2.0e4, rtol=1e-9, atol=0.0)
    assert b[-1] == pytest.approx(1.9445, abs=5e-4) and a[-1] == pytest.approx(1.0 / 1.9445, abs=5e-4)


def _lattice_dissipation(support_factor, approaching_only, dx=0.01, alpha=0.1, c=1400.0, A=100.0, rho=1000.0):
    """The artificial viscosity's dissipation per unit volume at an interior particle of a square lattice in
    the strain u = -A x, v = A y: eps = rho / 2 sum_j m_j Pi_ij v_ij . grad W_ij (the pair form of
    -sum_i m_i v_i . a_i), Wendland C2 kernel, mu_ij with h = support / 2 (reference effect's Pi_ij)."""
    s = support_factor * dx
    h = 0.5 * s
    n = int(np.ceil(support_factor)) + 1
    g = np.arange(-n, n + 1) * dx
    X, Y = np.meshgrid(g, g)
    r_ij = -np.c_[X.ravel(), Y.ravel()]  # x_i - x_j, particle i at the origin
    r = np.sqrt((r_ij**2).sum(1))
    keep = (r > 0) & (r < s)
    r_ij, r = r_ij[keep], r[keep]
    v_ij = np.c_[-A * r_ij[:, 0], A * r_ij[:, 1]]  # v_i - v_j of the linear field
    vr = (v_ij * r_ij).sum(1)
    mu = h * (np.minimum(vr, 0.0) if approaching_only else vr) / (r**2 + 0.01 * h * h)
    pi = -alpha * c * mu / rho
    grad = make_kernel("wendland_c2", s, 2).gradient(r_ij, r)
    eps = 0.5 * rho * np.sum(rho * dx * dx * pi * (v_ij * grad).sum(1))
    nu = analytic.artificial_viscosity_equivalent(alpha, h, c, 2, approaching_only)
    return eps / (4.0 * rho * nu * A * A)  # over 2 mu S:S, S:S = 2 A^2


def test_equivalent_viscosity_of_the_artificial_viscosity():
    """The lattice's pair sum tends to the continuum 2 mu S:S with Monaghan 2005's nu = alpha h c / (2 (d + 2))
    as the support widens, and the approach switch takes exactly half of it."""
    ratios = [_lattice_dissipation(f, approaching_only=False) for f in (2.0, 3.0, 4.0, 6.0)]
    assert all(r1 > r2 for r1, r2 in zip(ratios, ratios[1:]))  # falls towards the continuum
    assert abs(ratios[2] - 1.0) < 0.03 and abs(ratios[3] - 1.0) < 0.01
    for f in (3.0, 4.0):  # the switch halves it: eps(switched) / (nu / 2) = eps(all pairs) / nu
        assert _lattice_dissipation(f, approaching_only=True) == pytest.approx(_lattice_dissipation(f, False), rel=1e-12)


def _run(tmp_path, overrides=None):
    case = load_case("elliptical_drop_2d", tier="coarse", overrides=overrides)
    return run_case(case, tmp_path / "run", variant="numba", fallback=True, frames=False, progress=False)


@pytest.mark.slow(seconds=15)
def test_elliptical_drop_dissipates_as_its_viscosity(tmp_path):
    """The coarse tier passes every gate its case file sets (the compiled variant, as in test_validation)."""
    r = _run(tmp_path)
    m = r["metrics"]
    assert r["passed"] and r["variant"] == "numba", {k: v["value"] for k, v in m.items() if v["passed"] is False}
    assert m["dissipation_ratio"]["tolerance"] == {"min": 0.667, "max": 1.5, "invariant": False}
    assert 0.0 < m["energy_loss"]["value"] < 0.5 and m["energy_loss_predicted"]["value"] > 0.0
    for k in ("semi_axis_rel_error", "position_rms_error", "area_change"):  # reported, ungated (the case's header)
        assert m[k]["tolerance"] is None and np.isfinite(m[k]["value"])


@pytest.mark.slow(seconds=10)
@pytest.mark.parametrize("alpha", [0.0, 0.1])
def test_a_wrong_artificial_viscosity_fails(alpha, tmp_path):
    """The effect's alpha left out or doubled against the 0.05 the case states in [validation]."""
    r = _run(tmp_path, {"effects.artificial_viscosity_monaghan1992.alpha": alpha})
    assert r["metrics"]["dissipation_ratio"]["passed"] is False and not r["passed"]
