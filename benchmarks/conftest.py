"""Benchmarks are not part of `make test` (testpaths = tests). Run them with

    .venv/bin/python -m pytest benchmarks --benchmark-autosave

and compare with the previous saved run with ``--benchmark-compare --benchmark-compare-fail=median:25%``.
Every simulation timed here is in motion (``moving.py``: the dam-break column at mid-collapse), so the
window contains the neighbour-list rebuilds a user pays.
"""

import pytest

from moving import verlet_builds


@pytest.fixture
def step_seconds(benchmark):
    """``step_seconds(sim, steps=20)``: time ``steps`` steps of ``sim`` per round (pytest-benchmark
    pedantic, 3 rounds); returns the median round / ``steps``, s per step, and records in extra_info the
    neighbour work the timed steps contained: ``list_rebuilds_per_step`` (Verlet list builds of the numba
    variant; the reference searches every step: 1) and ``neighbour_searches_per_step`` (whole-step
    searches the simulation counted). ``between``: called (untimed) before each round, e.g. to
    interleave a peer's measurement with ours on a noisy machine."""

    def measure(sim, steps: int = 20, rounds: int = 3, between=None) -> float:
        def run():
            for _ in range(steps):
                sim.step(1.0)

        builds, searches, n_steps, t0 = verlet_builds(sim), sim.stats.neighbour_searches, sim.n_steps, sim.state.time
        benchmark.pedantic(run, setup=between, rounds=rounds, iterations=1)
        taken = sim.n_steps - n_steps
        lists = taken if builds is None else verlet_builds(sim) - builds  # the reference searches every step
        benchmark.extra_info.update({"steps_per_round": steps, "t_start": t0,
                                     "list_rebuilds_per_step": lists / taken,
                                     "neighbour_searches_per_step": (sim.stats.neighbour_searches - searches) / taken})
        return benchmark.stats.stats.median / steps

    return measure
