"""Time to solution (skelsph.studies.time_to_solution): wall seconds from rest to T = t sqrt(2g/a) = 5 on the
Martin & Moyce dam break, our weakly compressible solver against our DFSPH, on 1 and 2 threads, each
run's front error against the experiment beside its time. A whole run is what a user pays (particles,
every step with its list rebuilds, observations, validation); numba's compilation is excluded (a
warm-up run first). The step rate is recorded over the whole run and over its first and last 5 % of
steps, with the interacting pairs per particle at the start and the end and the rate per pair, so a
falling step rate shows whether the step has more to do or does it more slowly.

    .venv/bin/python -m pytest benchmarks/test_time_to_solution.py --benchmark-autosave
    SKELSPH_TTS_SCENES=2d_50k,3d_30k ...   # the issue's sizes (default: 2d_3k; 2d_13k, 3d_4k also defined)

One round per configuration (a run to T = 5 at 50k particles takes minutes); compare solvers within
one session only (these machines are shared and noisy). The optional peer SPlisHSPlasH is in
benchmarks/peers/.
"""

import os

import numba
import pytest

from skelsph.studies.time_to_solution import SCENES, table, time_to_solution

CHOSEN = [s for s in os.environ.get("SKELSPH_TTS_SCENES", "2d_3k").split(",") if s]
RECORDS = []


@pytest.mark.parametrize("threads", [1, 2])
@pytest.mark.parametrize("solver", ["wcsph", "dfsph"])
@pytest.mark.parametrize("scene", CHOSEN)
def test_time_to_solution(benchmark, scene, solver, threads, tmp_path):
    if scene not in SCENES:
        pytest.fail(f"SKELSPH_TTS_SCENES names an unknown scene {scene!r} (known: {', '.join(SCENES)})")
    if threads > numba.config.NUMBA_NUM_THREADS:
        pytest.skip(f"only {numba.config.NUMBA_NUM_THREADS} numba threads available")
    record = {}

    def run():
        record.update(time_to_solution(solver, scene, threads, tmp_path))

    benchmark.pedantic(run, rounds=1, iterations=1)
    benchmark.extra_info.update(record)
    RECORDS.append(record)
    print("\n" + table([record]))
    assert record["front_gates_passed"], record  # a time only counts at the accuracy it bought
