"""metrics.json: the metrics against their tolerances, and the run's record."""

from __future__ import annotations

import math
import os

from variants import get_variant

from skelsph.output import git_commit, library_versions, provenance, working_tree
from skelsph.validators.glossary import SCHEMA_VERSION


NEAR_MISS = 0.1  # a verdict within 10 % of its gate is marked as a near miss


def margin(value: float | None, tol: dict | None) -> float | None:
    """How far inside its gate a value sits, relative to the gate (0 on the gate, < 0 outside): for a
    max gate (max - value) / |max|, for a min gate (value - min) / |min| (absolute where the gate is 0);
    for a band [min, max], the distance to the nearer edge over the band's width. None without a gate
    or a value."""
    if tol is None or value is None or not math.isfinite(value):
        return None
    lo, hi = tol.get("min"), tol.get("max")
    if lo is not None and hi is not None and hi > lo:
        return min(value - lo, hi - value) / (hi - lo)
    out = []
    if tol.get("max") is not None:
        out.append((tol["max"] - value) / abs(tol["max"]) if tol["max"] != 0 else tol["max"] - value)
    if tol.get("min") is not None:
        out.append((value - tol["min"]) / abs(tol["min"]) if tol["min"] != 0 else value - tol["min"])
    return min(out) if out else None


def near_misses(metrics: dict) -> list[str]:
    """Passing metrics within NEAR_MISS of a nonzero gate (a gate at 0 is an exact count: no near miss)."""
    return sorted(k for k, m in metrics.items() if m["passed"] and m["margin"] is not None and m["margin"] < NEAR_MISS
                  and all(m["tolerance"].get(b) not in (0, 0.0) for b in ("max", "min") if m["tolerance"].get(b) is not None))


def verdict(metrics: dict) -> str:
    """passed, failed, or "no gates" (a case whose metrics have no tolerance passes nothing)."""
    gated = [m for m in metrics.values() if m["tolerance"] is not None]
    if not gated:
        return "no gates"
    return "passed" if all(m["passed"] for m in gated) else "failed"


def evaluate_metrics(case, values: dict[str, float], validator=None) -> tuple[dict, bool]:
    """Attach each metric's tolerance from the case, its margin, its unit and meaning (the validator's
    own, then the package glossary's), and decide pass/fail."""
    tolerances = case["validation"]["tolerances"] if case["validation"] else {}
    metrics, passed = {}, True
    for name, value in values.items():
        value = None if value is None else float(value)
        tol = tolerances.get(name)
        ok = None
        if tol is not None:
            ok = value is not None and math.isfinite(value)
            if ok and tol["max"] is not None:
                ok = value <= tol["max"]
            if ok and tol["min"] is not None:
                ok = value >= tol["min"]
            passed = passed and ok
        metrics[name] = {"value": value, "tolerance": tol, "passed": None if ok is None else bool(ok),
                         "margin": margin(value, tol), **_described(name, tol, validator)}
    for name in tolerances:
        if name not in values:
            metrics[name] = {"value": None, "tolerance": tolerances[name], "passed": False, "margin": None,
                             **_described(name, tolerances[name], validator)}
            passed = False
    return metrics, passed


def _described(name: str, tol: dict | None, validator=None) -> dict:
    """unit, meaning (the validator's, else skelsph.validators.glossary) and the gate in words. A metric
    nobody describes says so (null unit) rather than guess."""
    from skelsph.validators.glossary import describe, gate_text  # noqa: PLC0415 (beside SCHEMA_VERSION above)

    known = validator.describe(name) if validator is not None else describe(name)
    unit, meaning = known or (None, f"not described (declare it in the validator's glossary"
                                    f"{' or the measure' if validator is not None and validator.name == 'observables' else ''})")
    return {"unit": unit, "meaning": meaning, "gate": gate_text(tol)}


def profile(stats) -> dict:
    """Where the stepping time went: wall seconds in step(), in each effect's acceleration and time-step
    limit (with the shared quantities it was the first to ask for: the neighbour search usually falls to
    the first pairwise force), and the rest (integration, the force limit, constraints); each effect's
    share of step(). Observations and frames are outside step(), so outside every share."""
    total = stats.step_seconds
    effects = dict(stats.effect_seconds)
    return {"step_seconds": total, "effect_seconds": effects, "other_seconds": total - sum(effects.values()),
            "effect_share": {k: v / total for k, v in effects.items()} if total > 0 else {}}


def run_record(case, sim, validator, metrics: dict, passed: bool, clock, setup: dict | None = None) -> dict:
    """The metrics.json dict of a completed run. ``wall_seconds`` is the stepping loop's (frames and
    observations included); ``setup_seconds`` names the rest a run costs (``build``: particles and effects,
    the control's skeleton and RBF fit among them; ``companions``: the validator's second run or grid
    solutions); ``total_seconds`` is both."""
    wall = clock.wall_seconds
    setup = dict(setup or {})
    n_fluid = sim.state.n_fluid
    fluid_mass = float(sim.state.mass[sim.state.fluid].mean())
    info = {e.name: i for e in sim.effects if (i := e.info(fluid_mass)) is not None}
    return {
        "schema_version": SCHEMA_VERSION,
        "case": case.name,
        "case_hash": case.hash,
        "tier": case.tier,
        "variant": sim.variant,
        "implementations": sim.implementations,
        "complete": True,
        "dimension": case.dim,
        "n_fluid": n_fluid,
        "n_particles": sim.state.n,
        "n_steps": sim.n_steps,
        "simulated_time": sim.state.time - case["time"]["start"],
        "wall_seconds": wall,
        "setup_seconds": setup,
        "total_seconds": wall + sum(setup.values()),
        "cpu_seconds": clock.cpu_seconds,
        "run_segments": clock.segments,
        "particle_steps_per_second": n_fluid * sim.n_steps / wall if wall > 0 else math.nan,
        "neighbour_searches": sim.stats.neighbour_searches,
        "colour_field_builds": sim.stats.colour_field_builds,
        "time_step_limits": dict(sim.stats.limit_counts),
        "profile": profile(sim.stats),
        "smallest_dt": sim.stats.smallest_dt,
        "pressure_solver": None if sim.pressure_solver is None else sim.pressure_solver.summary(),
        "wall_crossings": sim.n_wall_crossings,
        "wall_penetrations": sim.n_wall_penetrations,
        "left_domain": sim.n_left_domain,
        "wall_contacts": sim.n_wall_contacts,
        "metrics": metrics,
        "passed": passed,
        "verdict": verdict(metrics),
        "near_misses": near_misses(metrics),
        "validator_info": None if validator is None else validator.extra,
        "effects_info": info,
        "versions": library_versions(),
        "threads": get_variant(sim.variant).threads(),  # the count that ran (the reference: 1)
        "thread_environment": {k: os.environ[k] for k in ("OMP_NUM_THREADS", "NUMBA_NUM_THREADS",
                                                           "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS") if k in os.environ},
        "cpu_count": os.cpu_count(),
        "git_commit": git_commit(),
        "working_tree": working_tree(),
        "provenance": provenance(),
    }
