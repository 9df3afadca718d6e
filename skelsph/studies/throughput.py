"""Throughput of fluid in motion: step time and fluid-particle-steps per second on the dam break.

A few steps from rest time a fluid that has not moved: the numba variant's Verlet lists are never
rebuilt there, while the reference (cKDTree) searches every step, so such a window flatters the
compiled variant. Every timing here (the page's throughput table, ``skelsph throughput``, the
benchmarks) starts from the state the column reaches at T = t sqrt(2 g / a) = ``T_START`` (Martin &
Moyce's time: the surge front near Z = x / a = 1.5, speeds up to ~1 m/s), reached from rest with the
numba variant; that set-up is excluded from the timing (a user pays it once per run, not per step) and
each row records the Verlet list rebuilds its timed steps contained.
"""

from __future__ import annotations

import math
import time
from pathlib import Path

from skelsph.build import build
from skelsph.case import load_case

A = 0.05715  # m, column width of the Martin & Moyce n^2 = 2 column (dam_break_2d / dam_break_3d)
G = 9.81  # m/s^2, the cases' gravity
T_START = 1.0  # Martin & Moyce's dimensionless time at which every timed window starts

PERF_SIZES = {"2d_0.5k": ("dam_break_2d", A / 16), "2d_2k": ("dam_break_2d", A / 32),
              "2d_8k": ("dam_break_2d", A / 64), "3d_2k": ("dam_break_3d", A / 10),
              "3d_8k": ("dam_break_3d", A / 16)}
FULL_SIZES = {**PERF_SIZES, "2d_10k": ("dam_break_2d", A / 70.7), "2d_50k": ("dam_break_2d", A / 158),
              "2d_100k": ("dam_break_2d", A / 224), "3d_10k": ("dam_break_3d", A / 17.4),
              "3d_30k": ("dam_break_3d", A / 24.6), "3d_50k": ("dam_break_3d", A / 29.8)}


def t_start() -> float:
    """The physical time (s) of ``T_START``: t = T / sqrt(2 g / a)."""
    return T_START / math.sqrt(2 * G / A)


def moving_state(case, cache: Path | None = None) -> dict:
    """``state_dict()`` of ``case`` advanced from rest to ``t_start()`` with the numba variant; with
    ``cache`` (a folder), kept there as an explicit checkpoint named by the case hash and reused."""
    from skelsph.run.checkpoint import read_checkpoint, write_checkpoint

    path = None if cache is None else Path(cache) / f"{case.name}-{case.hash[:16]}-T{T_START:g}.npz"
    if path is not None and path.exists():
        return read_checkpoint(path)
    mover = build(case, "numba")
    t_end = t_start()
    while mover.state.time < t_end - 1e-12:
        mover.step(t_end)
    state = mover.state_dict()
    if path is not None:
        path.parent.mkdir(parents=True, exist_ok=True)
        write_checkpoint(path, state)
    return state


def moving_sim(name: str, spacing: float, variant: str = "numba", overrides: dict | None = None,
               cache: Path | None = None, state: dict | None = None):
    """A Simulation of case ``name`` (coarse tier) at ``spacing`` (m) and ``overrides``, built with
    ``variant`` and put in the state it reaches at ``t_start()`` (``state``, else ``moving_state``)."""
    case = load_case(name, tier="coarse", overrides={"sph.spacing": spacing, **(overrides or {})})
    sim = build(case, variant)
    sim.load_state_dict(state if state is not None else moving_state(case, cache))
    return sim


def verlet_builds(sim) -> int | None:
    """Verlet list builds so far of a simulation (None where its variant keeps no lists: it searches
    every step)."""
    lists = getattr(sim.context_class, "verlet", None)
    return None if lists is None else lists.builds


def front(sim) -> float:
    """The surge front Z = max x / a of the fluid."""
    st = sim.state
    return float(st.position[st.fluid, 0].max() / A)


def measure_throughput(sizes: dict | None = None, steps: int = 30, threads: tuple = (1, 2)) -> dict:
    """Mean step time over a window of ``steps`` steps of the reference and numba (1 and 2 threads) on the
    dam break in motion at each size (from the same state at ``t_start()``): the window's wall time over
    its steps, so the steps with a list rebuild count as often as they happen (a median step would leave
    them out); compilation and the first list build outside the timing; ``list_rebuilds_per_step`` of the
    window (the reference: 1, it searches every step). Same run, same machine: the ratios are what to
    read (these machines are shared)."""
    import numba

    rows = []
    sizes = sizes or PERF_SIZES
    for label, (name, dx) in sizes.items():
        state = moving_state(load_case(name, tier="coarse", overrides={"sph.spacing": dx}))
        for impl, nthreads in [("reference", 1)] + [("numba", t) for t in threads if t <= numba.config.NUMBA_NUM_THREADS]:
            numba.set_num_threads(nthreads)
            sim = moving_sim(name, dx, impl, state=state)
            sim.step(1.0)
            builds = verlet_builds(sim)
            t0 = time.perf_counter()
            for _ in range(steps):
                sim.step(1.0)
            step = (time.perf_counter() - t0) / steps
            rebuilds = 1.0 if builds is None else (verlet_builds(sim) - builds) / steps
            rows.append({"label": label, "case": name, "dimension": sim.settings.dim, "n_fluid": int(sim.state.n_fluid),
                         "implementation": impl, "threads": nthreads, "step_seconds": step,
                         "fluid_particle_steps_per_second": sim.state.n_fluid / step,
                         "t_start": t_start(), "front_start": front(sim), "list_rebuilds_per_step": rebuilds})
    numba.set_num_threads(numba.config.NUMBA_NUM_THREADS)
    ref = {r["label"]: r["step_seconds"] for r in rows if r["implementation"] == "reference"}
    for r in rows:
        r["speedup_vs_reference"] = ref[r["label"]] / r["step_seconds"]
    return {"rows": rows, "steps": steps, "T_start": T_START}
