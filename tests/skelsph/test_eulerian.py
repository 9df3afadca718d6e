"""Eulerian comparisons (group "eulerian"): the series solutions against the literature data, py-pde's
grid solutions against the exact ones, and each SPH comparison case at the coarse tier with the
tolerances of its case file."""

import math

import numpy as np
import pytest

from skelsph import analytic, eulerian
from skelsph.case import DATA_DIR, load_case
from skelsph.run import run_case


def _series_data(name):
    data = np.loadtxt(DATA_DIR / name, delimiter=",", comments="#", skiprows=5 if "poiseuille" in name else 4)
    with open(DATA_DIR / name) as fh:
        header = next(line for line in fh if line.startswith("y_over_L"))
    times = [math.inf if c.endswith("inf") else float(c.split("_")[-1]) for c in header.strip().split(",")[1:]]
    return data, times


@pytest.mark.parametrize("flow", ["poiseuille", "couette"])
def test_series_against_the_published_parameter_set(flow):
    """Our series (skelsph.analytic) reproduces the shared CSV (Morris 1997 parameters) to 1e-6 u_ref."""
    data, times = _series_data(f"morris1997_{flow}_series_solution.csv")
    L, nu = 1e-3, 1e-6
    y = data[:, 0] * L
    u_ref = 2.5e-5
    for k, t in enumerate(times):
        t_eval = 1e3 if math.isinf(t) else t
        if flow == "poiseuille":
            u = analytic.poiseuille_series(y, t_eval, L, nu, 2e-4)
        else:
            u = analytic.couette_series(y, t_eval, L, nu, 2.5e-5)
        assert np.max(np.abs(u - data[:, k + 1])) / u_ref < 1e-6, (flow, t)


def test_py_pde_channel_flow_converges_at_second_order():
    """py-pde's explicit solve of du/dt = nu u'' + F: the steady Poiseuille error falls as cells^-2."""
    L, nu, F = 1e-3, 1e-6, 2e-4
    errs = []
    for n in (8, 16, 32):
        y, fields, _ = eulerian.channel_flow("poiseuille", L, nu, F, 0.0, [0.1125, 1.0], n)
        (t, u) = fields[-1]
        errs.append(np.sqrt(np.mean((u - analytic.poiseuille_series(y, t, L, nu, F)) ** 2)) / 2.5e-5)
    assert errs[-1] < 1e-3
    assert 1.8 < eulerian.observed_order([8, 16, 32], errs) < 2.2


# py-pde's numpy backend: the same operators as its numba one (results equal to round-off) without the
# compilation of each grid's stepper (15-35 s a grid on 2 cores, more than these grids' solves)
NO_GRID_COMPILATION = {"validation.grid_backend": "numpy"}


def _run(name, tmp_path, overrides=None):
    """The compiled variant where the case has pairwise effects (its agreement with the reference:
    tests/variants); the effects it lacks (heat conduction) run the reference's code."""
    case = load_case(name, tier="coarse", overrides=overrides)
    result = run_case(case, tmp_path / name, variant="numba", fallback=True, frames=False, progress=False)
    metrics = result["metrics"]
    failed = {k: (v["value"], v["tolerance"]) for k, v in metrics.items() if v["passed"] is False}
    assert not failed, f"{name}: failed metrics {failed}"
    assert result["passed"] is True
    return result, metrics


@pytest.mark.slow
@pytest.mark.parametrize("name", ["poiseuille_2d", "couette_2d"])
def test_channel_flow_against_series_and_py_pde(tmp_path, name):
    result, m = _run(name, tmp_path, NO_GRID_COMPILATION)
    for label in ("early", "mid", "steady"):  # the bounds, read back from the case file
        assert m[f"rms_error_{label}"]["tolerance"]["max"] <= 0.02
        assert m[f"max_error_{label}"]["tolerance"]["max"] <= 0.03
        assert m[f"grid_rms_error_{label}"]["tolerance"]["max"] <= 0.001
    assert m["grid_order"]["value"] > 1.8
    grid = result["validator_info"]["grid"]
    assert [g["cells"] for g in grid] == [16, 32, 64]


@pytest.mark.slow
def test_diffusion_of_a_gaussian(tmp_path):
    # the two finer grids of the case's three; the gate on the grid's error (at the finest, 128^2) is the case's
    result, m = _run("diffusion_2d", tmp_path, {"validation.grid_cells": [64.0, 128.0], **NO_GRID_COMPILATION})
    assert m["scalar_total_change"]["value"] < 1e-12  # the pairwise form conserves the scalar exactly
    assert m["grid_order"]["value"] > 1.5


@pytest.mark.slow(seconds=30)
@pytest.mark.parametrize("name", ["advection_rotation_2d", "advection_vortex_2d"])
def test_advection_particles_keep_mass_and_peak_grids_lose_them(tmp_path, name):
    # two grids, not the case's three: two suffice to see the losses shrink; the report runs all three
    result, m = _run(name, tmp_path, {"validation.grid_cells": [16.0, 32.0], **NO_GRID_COMPILATION})
    assert m["mass_change"]["value"] < 1e-12 and m["peak_loss"]["value"] < 1e-12
    grid = result["validator_info"]["grid"]
    # the grid's losses are reported, not bounded; but they must shrink with the grid spacing
    losses = [g["errors"]["peak_loss"] for g in grid]
    assert losses[0] > losses[-1] > m["peak_loss"]["value"]


@pytest.mark.slow(seconds=30)
def test_taylor_green_with_shifting(tmp_path):
    _, m = _run("taylor_green_2d", tmp_path)
    assert m["umax_rel_error"]["tolerance"]["max"] == 0.05
    assert m["decay_rate_rel_error"]["tolerance"]["max"] == 0.05


def test_convergence_table_is_checked():
    from skelsph.schema import CaseError

    with pytest.raises(CaseError, match="convergence.metrics"):
        load_case("poiseuille_2d", overrides={"convergence.metrics": ["no_such_metric"]})
    with pytest.raises(CaseError, match="convergence.spacings"):
        load_case("poiseuille_2d", overrides={"convergence.spacings": [1e-4]})


@pytest.mark.slow
def test_plain_wcsph_taylor_green_decays_far_too_fast(tmp_path):
    """The known failure, reported: without shifting the vortex loses most of its speed by t = 2."""
    case = load_case("taylor_green_plain_2d", tier="coarse")
    m = run_case(case, tmp_path / "plain", variant="numba", fallback=True, frames=False, progress=False)["metrics"]
    assert m["umax_rel_error"]["value"] > 0.5 and m["decay_rate_rel_error"]["value"] > 0.5
