"""Accuracy that converges: the error of the hydrostatic column and of Poiseuille flow falls as the
resolution doubles, with the compiled variant. The fine tiers' gates run in `skelsph report --tier fine`
and the full studies in `skelsph converge`."""

import numpy as np
import pytest

from reference.equation_of_state import IdealGasMueller2003, TaitMonaghan1994
from skelsph import analytic
from skelsph.case import load_case
from skelsph.run import run_case


def test_exact_column_of_the_equation_of_state():
    """The quadrature against the ideal-gas closed form p = rho0 k ((1 + gH/k) e^{-gy/k} - 1); the floor
    carries the weight; the incompressible limit; a Tait column sits between."""
    rho0, g, H, k = 1000.0, 9.81, 0.5, 490.5
    y = np.linspace(0.0, 0.99 * H, 41)  # below the compressed column's surface H' = (k/g) ln(1 + gH/k) = 0.9975 H
    p = analytic.hydrostatic_pressure_compressible(y, H, rho0, g, IdealGasMueller2003(rho0, k).density)
    closed = rho0 * k * ((1 + g * H / k) * np.exp(-g * y / k) - 1)
    assert np.abs(p - closed).max() < 1e-9 * rho0 * g * H
    assert abs(p[0] - rho0 * g * H) < 1e-9 * rho0 * g * H
    gap = (analytic.hydrostatic_pressure(H - y, rho0, g) - p) / (rho0 * g * H)
    assert 0.0 <= gap.min() and abs(gap.max() - g * H / (2 * k)) < 2e-4  # up to g H / 2 c^2 near the surface
    assert analytic.hydrostatic_pressure_compressible(np.array([H]), H, rho0, g, IdealGasMueller2003(rho0, k).density)[0] == 0
    stiff = analytic.hydrostatic_pressure_compressible(y, H, rho0, g, IdealGasMueller2003(rho0, 1e9).density)
    assert np.abs(stiff - analytic.hydrostatic_pressure(H - y, rho0, g)).max() < 1e-5 * rho0 * g * H
    tait = analytic.hydrostatic_pressure_compressible(y, H, rho0, g, TaitMonaghan1994(rho0, np.sqrt(k)).density)
    assert np.all(tait <= analytic.hydrostatic_pressure(H - y, rho0, g) + 1e-6)


def _run(name, tier, tmp_path):
    return run_case(load_case(name, tier=tier), tmp_path / f"{name}-{tier}", variant="numba", fallback=True,
                    progress=False)


@pytest.mark.slow(seconds=15)
def test_hydrostatic_column_converges(tmp_path):
    """The coarse tier passes every gate of the case file (it is also the case's whole-case check), and
    the mean pressure error falls from H/dx = 12.5 (twice the coarse spacing) to the coarse tier's 25.
    The fine tier (H/dx = 50) holds the interior's worst particle to issue 44's 0.3 % of rho0 g H (the
    case file's fine gate); it runs in `skelsph report --tier fine`, not here: the worst particle is in
    the first fluid row above the floor, whose wall bias falls slowly with resolution
    (docs/notes/cases/hydrostatic_column_2d.md)."""
    coarse = _run("hydrostatic_column_2d", "coarse", tmp_path)
    coarser = run_case(load_case("hydrostatic_column_2d", tier="coarse",
                                 overrides={"sph.spacing": 2 * load_case("hydrostatic_column_2d").spacing}),
                       tmp_path / "coarser", variant="numba", fallback=True, progress=False)
    gated = {k for k, v in coarse["metrics"].items() if v["tolerance"] is not None}
    assert {"pressure_l1", "pressure_linf_interior", "bottom_pressure_error", "max_speed", "wall_crossings"} <= gated
    assert coarse["passed"], {k: v for k, v in coarse["metrics"].items() if v["passed"] is False}
    assert coarse["variant"] == "numba" and coarse["wall_crossings"] == 0
    assert coarse["metrics"]["pressure_l1"]["tolerance"]["max"] <= 0.01
    assert coarse["metrics"]["pressure_l1"]["value"] < coarser["metrics"]["pressure_l1"]["value"]
    fine_gates = load_case("hydrostatic_column_2d", tier="fine")["validation"]["tolerances"]
    assert fine_gates["pressure_linf_interior"]["max"] == 0.003 and fine_gates["pressure_l1"]["max"] == 0.003


@pytest.mark.slow(seconds=30)
def test_poiseuille_converges(tmp_path):
    """The two coarsest resolutions of the case's study (10 and 20 particles across, 2x apart): the
    tiers (25 and 50 across) cost a minute more of make test for the same claim. The SPH side only: each
    py-pde grid is a compilation."""
    spacings = load_case("poiseuille_2d")["convergence"]["spacings"][:2]
    no_grid = {"validation.grid_cells": []}  # py-pde's grids are another test's (test_eulerian.py)
    coarse, fine = (run_case(load_case("poiseuille_2d", tier=None, overrides={"sph.spacing": s, **no_grid}),
                             tmp_path / f"p{k}", variant="numba", fallback=True, progress=False)
                    for k, s in enumerate(spacings))
    for when in ("early", "mid", "steady"):
        metric = f"rms_error_{when}"
        assert fine["metrics"][metric]["value"] < coarse["metrics"][metric]["value"], metric


def test_self_convergence_measures_the_order_of_a_series(tmp_path):
    """Synthetic runs whose series is y_N(T) = sin T + N^-2 cos 3T: successive differences fall as N^-2;
    a series that does not move (the limit reached) differs by 0; a series no run observed has no differences and no order."""
    import json

    from skelsph.studies.convergence import self_convergence

    sizes, dirs = [10, 20, 40, 80], []
    for n in sizes:
        d = tmp_path / f"N{n}"
        d.mkdir()
        T = np.linspace(0.0, 3.0, 31 + n)  # each run observes at its own times: the coarser is interpolated
        rows = [{"T": float(t), "y": float(np.sin(t) + n**-2.0 * np.cos(3 * t)), "flat": 1.0} for t in T]
        (d / "observations.json").write_text(json.dumps(rows))
        dirs.append(d)
    sc = self_convergence(dirs, sizes, ["y", "flat"], "T")
    assert sc["y"]["N"] == [20, 40, 80] and len(sc["y"]["differences"]) == 3
    assert abs(sc["y"]["order"] - 2.0) < 0.05, sc["y"]
    assert sc["flat"]["differences"] == [0.0, 0.0, 0.0]
    missing = self_convergence(dirs, sizes, ["not_observed"], "T")["not_observed"]
    assert missing["differences"] == [] and np.isnan(missing["order"])


def test_dam_break_series_are_observed():
    """The dam break's study compares Z(T) and H(T), which its validator observes."""
    case = load_case("dam_break_2d")
    assert case["convergence"]["series"] == ["Z", "H"] and case["convergence"]["series_axis"] == "T"


def test_a_column_too_coarse_for_its_interior_is_refused_before_it_runs(tmp_path):
    """At H/dx = 8 with a support of 4 dx no fluid lies 2 supports below the surface, where the interior
    L-inf is measured: the run and the study are refused naming sph.spacing and its value (not a numpy
    error at the end of the run), and nothing is written."""
    from skelsph.schema import CaseError
    from skelsph.studies.convergence import run_convergence

    with pytest.raises(CaseError, match=r"sph\.spacing.*0\.0625.*below 0\.0588"):
        run_case(load_case("hydrostatic_column_3d", tier=None, overrides={"sph.spacing": 0.0625}), tmp_path / "run",
                 variant="numba", fallback=True, progress=False)
    assert not (tmp_path / "run").exists()
    with pytest.raises(CaseError, match=r"sph\.spacing"):
        run_convergence("hydrostatic_column_3d", tmp_path / "study", overrides={"convergence.spacings": [0.0625, 0.03125]})
    assert not (tmp_path / "study").exists()
