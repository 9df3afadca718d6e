"""Time to solution: wall seconds to T = t sqrt(2 g / a) = 5 on the Martin & Moyce dam break, per solver,
with each run's front error against the experiment beside its time (issue: what accuracy costs in time).

Each configuration is a whole run as a user makes it (``skelsph.run.run_case``, numba, no frames):
building the particles, every step from rest to T = 5 with its neighbour-list rebuilds and its
observations, and the validation. Excluded, and said so in the record: numba's compilation (a warm-up
run of a few steps first; a user pays it once per checkout, cached). The step rate (fluid-particle-steps
per second inside step()) is reported over the whole run, its first 5 % and its last 5 % of steps, so a
rate that falls as the fluid mixes shows. Beside it, the work a step has to do: the interacting pairs per
fluid particle (neighbours, fluid or wall, closer than the support radius) in the state the run starts
from and in its final state, and the rates per interacting pair (pair-steps per second, first and last
5 %), so a fall of the particle rate can be told apart into more neighbours and less speed per neighbour.

Solvers on the same scene and neighbourhood (cubic spline, support 2 spacings, SPlisHSPlasH's):
  wcsph  dam_break_2d / dam_break_3d: ideal-gas EOS, Monaghan pressure, artificial viscosity, Adami walls
  dfsph  dam_break_2d_dfsph (reference.steppers.dfsph): the same scene, effects and walls, the incompressible solver
"""

from __future__ import annotations

import json
import math
import time
from pathlib import Path

from skelsph.case import load_case
from skelsph.studies.throughput import A

CUBIC_2DX = {"sph.support_factor": 2.0, "sph.density_kernel": "cubic_spline",
             "effects.artificial_viscosity_monaghan1992.kernel": "cubic_spline", "boundary.layers": 2}
SOLVERS = {
    "wcsph": {2: ("dam_break_2d", {"effects.pressure_monaghan1992.kernel": "cubic_spline"}),
              3: ("dam_break_3d", {"effects.pressure_monaghan1992.kernel": "cubic_spline"})},
    "dfsph": {2: ("dam_break_2d_dfsph", {}), 3: ("dam_break_3d_dfsph", {})},
}
# scenes: (dimension, spacing); the sizes (~50k in 2D, ~30k in 3D) and smaller ones for a 2-core check
SCENES = {"2d_50k": (2, A / 158.75), "3d_30k": (3, A / 24.6), "2d_13k": (2, A / 80), "2d_3k": (2, A / 40),
          "3d_4k": (3, A / 12.5)}


def configuration(solver: str, scene: str, overrides: dict | None = None):
    """The case of ``solver`` on ``scene`` (cubic spline at 2 spacings, no frames)."""
    dim, spacing = SCENES[scene]
    name, own = SOLVERS[solver][dim]
    return load_case(name, tier=None, overrides={**CUBIC_2DX, **own, "sph.spacing": spacing, **(overrides or {})})


def time_to_solution(solver: str, scene: str, threads: int, out: Path, overrides: dict | None = None) -> dict:
    """One run to T = 5: its record (wall seconds, steps, rates, front errors, iteration counts)."""
    from skelsph.run import run_case

    case = configuration(solver, scene, overrides)
    run_case(case, out / "warm-up", variant="numba", frames=False, progress=False, max_steps=3, threads=threads)
    t0 = time.perf_counter()
    result = run_case(case, out / f"{solver}-{scene}-{threads}t", variant="numba", frames=False, progress=False,
                      threads=threads)
    total = time.perf_counter() - t0
    m = result["metrics"]
    progress = [json.loads(line) for line in (out / f"{solver}-{scene}-{threads}t" / "progress.jsonl").open()]
    record = {
        "solver": solver, "scene": scene, "threads": threads, "n_fluid": result["n_fluid"],
        "steps": result["n_steps"], "wall_seconds": total, "stepping_seconds": result["wall_seconds"],
        "setup_seconds": result["setup_seconds"],
        "fluid_particle_steps_per_second": result["particle_steps_per_second"],
        "early_rate": _rate(progress, result["n_fluid"], 0.0, 0.05),  # inside step(): first 5 % of steps
        "late_rate": _rate(progress, result["n_fluid"], 0.95, 1.0),  # last 5 % of steps
        "step_rate": _rate(progress, result["n_fluid"], 0.0, 1.0),  # the whole run, inside step()
        "front_mean_abs_dz": m["front_mean_abs_dz"]["value"], "front_max_abs_dz": m["front_max_abs_dz"]["value"],
        "front_speed_rel_error": m["front_speed_rel_error"]["value"],
        "front_gates_passed": all(m[k]["passed"] is not False for k in
                                  ("front_shift", "front_mean_abs_dz", "front_max_abs_dz", "front_speed_rel_error")),
        "pressure_solver": result.get("pressure_solver"),
        **pair_rates(case, out / "warm-up" / "state.npz", out / f"{solver}-{scene}-{threads}t" / "state.npz"),
        "excluded": "numba compilation (a 3-step warm-up run before the timed run)",
    }
    record.update(_per_pair(record))
    return record


def interacting_pairs_per_particle(position, fluid, support: float, lower, upper, periodic) -> float:
    """Mean number of neighbours (fluid or wall) closer than ``support`` (m) per particle of the mask
    ``fluid``, by the minimum image on the ``periodic`` axes of the domain [lower, upper]."""
    import numpy as np
    from scipy.spatial import cKDTree

    lower, upper = np.asarray(lower, float), np.asarray(upper, float)
    periodic = np.asarray(periodic, bool)
    x = np.asarray(position, float) - lower
    # cKDTree wraps every axis it is given a box for: a non-periodic axis gets one twice as wide as the
    # particles' extent plus two supports, so that nothing meets its image
    extent = np.ptp(x, axis=0) + 2.0 * support
    box = np.where(periodic, upper - lower, 2.0 * extent)
    x = np.where(periodic, np.mod(x, upper - lower), x - x.min(axis=0) + support)
    tree = cKDTree(x, boxsize=box)
    counts = tree.query_ball_point(x[np.asarray(fluid, bool)], r=support * (1.0 - 1e-9), return_length=True)
    return float(np.mean(counts) - 1.0)  # less the particle itself


def _pairs_in(case, state_file: Path) -> float:
    from reference.state import ParticleKind
    from skelsph.output import load_state

    state = load_state(state_file)
    d = case["domain"]
    return interacting_pairs_per_particle(state.position, state.kind == ParticleKind.FLUID,
                                          case.support_radius,
                                          d["lower"], d["upper"], d.get("periodic") or [False] * case.dim)


def pair_rates(case, start_state: Path, final_state: Path) -> dict:
    """Interacting pairs per fluid particle at the start (the warm-up run's state after its few steps:
    the lattice) and at the end of the run, for the record (see the module's docstring)."""
    return {"pairs_per_particle_start": _pairs_in(case, start_state),
            "pairs_per_particle_end": _pairs_in(case, final_state)}


def _per_pair(record: dict) -> dict:
    """Pair-steps per second in the first and last 5 % of steps: the particle rate times the interacting
    pairs per particle of the state at that end of the run."""
    def times(rate, pairs):
        return rate * pairs if rate and pairs else None
    return {"early_pair_rate": times(record["early_rate"], record["pairs_per_particle_start"]),
            "late_pair_rate": times(record["late_rate"], record["pairs_per_particle_end"])}


FRONT_GATES = ("front_shift", "front_mean_abs_dz", "front_max_abs_dz", "front_speed_rel_error")


def peer_front_errors(scene: str, samples: list[list[float]]) -> dict:
    """A peer's front against Martin & Moyce by the suite's own validator and gates (those of the scene's
    weakly compressible case): ``samples`` are (t s, Z = x_front / a, H = residual height / 2a), observed
    as skelsph observes them. The peer's wall crossings are not observed (None)."""
    from types import SimpleNamespace

    from skelsph.run import make_validator
    from skelsph.run.result import evaluate_metrics

    case = configuration("wcsph", scene)
    validator = make_validator(case)
    history = [{"t": t, "T": t * validator.time_scale, "Z": z, "H": h} for t, z, h in samples]
    values = validator.evaluate(SimpleNamespace(n_wall_crossings=math.nan, n_wall_penetrations=math.nan), history, {})
    metrics, _ = evaluate_metrics(case, {k: v for k, v in values.items() if not k.startswith("wall_")}, validator)
    return {"front_mean_abs_dz": values["front_mean_abs_dz"], "front_max_abs_dz": values["front_max_abs_dz"],
            "front_speed_rel_error": values["front_speed_rel_error"], "front_shift": values["front_shift"],
            "front_gates_passed": all(metrics[k]["passed"] is not False for k in FRONT_GATES)}


def _rate(progress: list[dict], n_fluid: int, lo: float, hi: float) -> float | None:
    """Fluid-particle-steps per second inside step() between the fractions ``lo`` and ``hi`` of the run's
    steps (progress.jsonl: a line every 20 steps with the seconds spent in step() so far)."""
    rows = [p for p in progress if "step_seconds" in p]
    if len(rows) < 3:
        return None
    last = rows[-1]["step"]
    window = [p for p in rows if lo * last <= p["step"] <= hi * last]
    if len(window) < 2:
        window = rows[:2] if lo == 0.0 else rows[-2:]
    first, end = window[0], window[-1]
    if end["step_seconds"] <= first["step_seconds"]:
        return None
    return n_fluid * (end["step"] - first["step"]) / (end["step_seconds"] - first["step_seconds"])


def table(records: list[dict]) -> str:
    """Markdown table of the records."""
    lines = ["| solver | scene | threads | fluid | steps | wall s | step rate: whole, first 5 %, last 5 % | "
             "pairs / particle: start, end | pair rate: first 5 %, last 5 % | "
             "front mean abs dZ | speed error | front gates | iterations / step (density, divergence) |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in records:
        ps = r.get("pressure_solver") or {}
        its = (f"{ps['density_iterations_per_step']:.1f}, {ps['divergence_iterations_per_step']:.1f}"
               if ps else "-")
        rates = ", ".join(f"{r[k]:.3g}" if r.get(k) else "-" for k in ("step_rate", "early_rate", "late_rate"))
        pairs = ", ".join(f"{r[k]:.2f}" if r.get(k) else "-" for k in ("pairs_per_particle_start",
                                                                      "pairs_per_particle_end"))
        pair_rates = ", ".join(f"{r[k]:.3g}" if r.get(k) else "-" for k in ("early_pair_rate", "late_pair_rate"))
        lines.append(f"| {r['solver']} | {r['scene']} | {r['threads']} | {r['n_fluid']} | {r['steps']} | "
                     f"{r['wall_seconds']:.1f} | {rates} | {pairs} | {pair_rates} | "
                     f"{r['front_mean_abs_dz']:.3f} | {100 * r['front_speed_rel_error']:.1f} % | "
                     f"{'pass' if r['front_gates_passed'] else 'FAIL'} | {its} |")
    return "\n".join(lines)
