"""Hard cases (skelsph/cases/stability) at the coarse tier, and the run-time guard.

Each hard case states its tolerances (no non-finite value, mass exactly conserved, no wall crossing,
bounded kinetic energy and density error, a floor under the time step; case-specific ones such as the
droplet's Rayleigh period); the test runs it and every stated metric must pass. The guard tests show
a run that goes wrong stops with a clear error, a non-zero exit and its last good state on disk."""

import json
import math

import numpy as np
import pytest

from skelsph.build import build
from skelsph.case import available_cases, load_case, read_case_tables
from skelsph.cli import main
from skelsph.guard import SimulationError
from skelsph.output import load_state
from skelsph.run import run_case

STABILITY = sorted(p.stem for p in available_cases() if read_case_tables(p).get("case", {}).get("group") == "stability")
REQUIRED = ("nonfinite_values", "mass_change", "kinetic_energy_max", "smallest_dt")


def test_the_stability_group_holds_the_hard_cases():
    assert set(STABILITY) >= {"stiff_column_2d", "violent_dam_break_2d", "viscous_slump_2d", "droplet_oscillation_2d",
                              "strong_control_2d", "gas_box_2d", "coincident_particles_2d", "isolated_particles_2d",
                              "long_hydrostatic_column_2d"}


@pytest.mark.slow
@pytest.mark.parametrize("name", STABILITY)
def test_hard_case_stays_stable(name, tmp_path):
    case = load_case(name, tier="coarse")
    tolerances = case["validation"]["tolerances"]
    for metric in REQUIRED:
        assert metric in tolerances, f"{name} states no tolerance for {metric}"
    if case["boundary"] is not None:
        assert tolerances["wall_crossings"]["max"] == 0
    assert tolerances["mass_change"]["max"] == 0.0  # exactly
    r = run_case(case, tmp_path / name, variant="numba", fallback=True, frames=False, progress=False)  # see test_validation
    failed = {k: (m["value"], m["tolerance"]) for k, m in r["metrics"].items() if m["passed"] is False}
    assert not failed, f"{name}: {failed}"
    state = load_state(tmp_path / name / "state.npz")
    for field in ("position", "velocity", "density", "pressure"):
        assert np.isfinite(getattr(state, field)).all()
    assert state.mass[state.fluid].sum() == case_mass(case)
    if name == "viscous_slump_2d":
        assert r["time_step_limits"].get("viscous", 0) >= 0.9 * r["n_steps"]
    if name == "long_hydrostatic_column_2d":
        assert r["simulated_time"] >= 10 * math.sqrt(0.25 / 9.81)
        assert r["metrics"]["kinetic_energy_growth"]["value"] <= 1.0
    if name == "droplet_oscillation_2d":
        assert r["metrics"]["period_rel_error"]["value"] <= 0.10


def case_mass(case):
    sim = build(case)
    return sim.state.mass[sim.state.fluid].sum()


def test_stiff_case_with_a_fixed_step_above_cfl_is_caught(tmp_path, capsys):
    """c = 100 sqrt(gH): the adaptive step is ~6e-5 s; a fixed 1e-3 s is 16x the CFL limit."""
    out = tmp_path / "run"
    rc = main(["run", "stiff_column_2d", "--out", str(out), "--no-frames",
               "--set", "time.step=\"fixed\"", "--set", "time.dt=1.0e-3"])
    err = capsys.readouterr().err.strip()
    assert rc == 3
    assert len(err.splitlines()) == 1 and "Traceback" not in err
    assert "step " in err and "t = " in err and "particle " in err
    failure = json.loads((out / "failure.json").read_text())
    assert failure["quantity"] in ("displacement |v| dt", "density", "velocity", "position", "pressure")
    assert failure["particle"] >= 0 and failure["step"] > 0
    assert failure["time"] < 0.5  # stopped long before the end time
    assert failure["quantity"] in err
    good = load_state(out / "last_good_state.npz")
    assert np.isfinite(good.position).all() and np.isfinite(good.velocity).all()
    assert good.time <= failure["time"] and failure["last_good_step"] < failure["step"]
    assert not (out / "metrics.json").exists()  # nothing that looks complete


def test_guard_names_the_non_finite_particle():
    case = load_case("stiff_column_2d", overrides={"time.end": 0.01})
    sim = build(case)
    from skelsph.guard import RunGuard

    guard = RunGuard(case["guard"], sim)
    sim.step(1.0)
    guard.check(sim, sim.stats.dt_chosen)  # a good state passes
    sim.state.velocity[17, 1] = np.nan
    with pytest.raises(SimulationError) as exc:
        guard.check(sim, sim.stats.dt_chosen)
    assert exc.value.particle == 17 and exc.value.quantity == "velocity"
    assert "particle 17" in str(exc.value) and f"step {sim.n_steps}" in str(exc.value)
    assert np.isfinite(guard.last_good.velocity).all()  # the last good state is the one before


def test_collapsing_time_step_is_caught(tmp_path):
    """A floor above the step the rule chooses stops the run on the first step, naming the limit."""
    case = load_case("stiff_column_2d", overrides={"guard.min_dt": 1.0e-3})
    with pytest.raises(SimulationError) as exc:
        run_case(case, tmp_path / "run", frames=False, progress=False)
    assert exc.value.quantity == "time step" and "governed by" in str(exc.value)
    assert exc.value.step == 1
    assert (tmp_path / "run" / "failure.json").exists()


def test_a_run_that_fails_in_a_worker_reaches_the_caller_as_itself():
    """SimulationError survives pickling (a process pool sends it back), so a failing run in the report,
    the claims or a sweep is reported as that run's failure, not as a broken pool."""
    import pickle

    from skelsph.studies.executor import run_calls

    err = SimulationError(12, 0.5, "density", 3, 14.4, "reached 12 rho0")
    back = pickle.loads(pickle.dumps(err))
    assert type(back) is SimulationError and str(back) == str(err) and back.as_dict() == err.as_dict()
    with pytest.raises(SimulationError, match="density of particle 3"):
        run_calls(_raise_simulation_error, [(1,), (2,)], jobs=2)


def _raise_simulation_error(k):
    if k == 2:
        raise SimulationError(12, 0.5, "density", 3, 14.4, "reached 12 rho0")
    return k
