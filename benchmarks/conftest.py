"""Benchmarks are not part of `make test` (testpaths = tests). Run them with

    .venv/bin/python -m pytest benchmarks --benchmark-autosave

and compare with the previous saved run with ``--benchmark-compare --benchmark-compare-fail=median:25%``.
"""

import pytest


@pytest.fixture
def step_seconds(benchmark):
    """``step_seconds(sim, steps=5)``: time ``steps`` steps of ``sim`` per round (pytest-benchmark
    pedantic, 3 rounds); returns the median round / ``steps``, s per step. ``between``: called (untimed)
    before each round, e.g. to interleave a peer's measurement with ours on a noisy machine."""

    def measure(sim, steps: int = 5, rounds: int = 3, between=None) -> float:
        def run():
            for _ in range(steps):
                sim.step(1.0)

        benchmark.pedantic(run, setup=between, rounds=rounds, iterations=1)
        return benchmark.stats.stats.median / steps

    return measure
