"""Step time and fluid-particle-steps per second of the reference and the numba variant on the dam
break in motion (from mid-collapse, ``moving.py``; the Verlet rebuilds of each window in extra_info), 2D at ~1k / 10k / 100k and 3D at ~10k / 50k fluid particles, numba at 1 and 2 threads; the same-run
ratio numba / reference is in each numba result's extra_info (``speedup_vs_reference``). Accuracy rides
along: the one-step agreement with the reference (``max_rel_velocity_difference``).

    .venv/bin/python -m pytest benchmarks/test_numba_throughput.py --benchmark-autosave
"""

import time

import numba
import numpy as np
import pytest

from moving import A, moving_sim

SIZES = {"2d_1k": ("dam_break_2d", A / 16), "2d_10k": ("dam_break_2d", A / 70.7), "2d_100k": ("dam_break_2d", A / 224),
         "3d_10k": ("dam_break_3d", A / 17.4), "3d_50k": ("dam_break_3d", A / 29.8)}
_reference_seconds: dict[str, float] = {}


def _sim(size, variant):
    name, dx = SIZES[size]
    sim = moving_sim(name, dx, variant)
    sim.step(1.0)  # compilation and the first list build outside the timing
    return sim


def _reference_step_seconds(size, steps=3):
    """The reference's median step time at this size from the same moving state, measured once per
    session beside the numba runs (it searches every step, so 3 steps stand for any window)."""
    if size not in _reference_seconds:
        sim = _sim(size, "reference")
        times = []
        for _ in range(steps):
            t0 = time.perf_counter()
            sim.step(1.0)
            times.append(time.perf_counter() - t0)
        _reference_seconds[size] = float(np.median(times))
    return _reference_seconds[size]


def _one_step_velocity_difference(size, variant):
    """max |v_ref - v_var| / max |v_ref| after one step from the same moving state (the equivalence that rides along)."""
    ref, var = _sim(size, "reference"), _sim(size, variant)
    return np.abs(ref.state.velocity - var.state.velocity).max() / np.abs(ref.state.velocity).max()


@pytest.mark.parametrize("threads", [1, 2])
@pytest.mark.parametrize("size", list(SIZES))
def test_numba_dam_break_step(benchmark, step_seconds, size, threads):
    if threads > numba.config.NUMBA_NUM_THREADS:
        pytest.skip(f"only {numba.config.NUMBA_NUM_THREADS} numba threads available")
    numba.set_num_threads(threads)
    sim = _sim(size, "numba")
    median = step_seconds(sim)
    ref = _reference_step_seconds(size)
    n = sim.state.n_fluid
    diff = _one_step_velocity_difference(size, "numba")
    benchmark.extra_info.update({"n_fluid": n, "n_particles": sim.state.n, "threads": threads, "step_seconds": median,
                                 "fluid_particle_steps_per_second": n / median, "reference_step_seconds": ref,
                                 "speedup_vs_reference": ref / median, "max_rel_velocity_difference": float(diff)})
    numba.set_num_threads(numba.config.NUMBA_NUM_THREADS)


@pytest.mark.parametrize("variant", ["numba", "numba_fastmath", "numba_float32"])
@pytest.mark.parametrize("size", ["2d_100k", "3d_50k"])
def test_labelled_variants_step(benchmark, step_seconds, size, variant):
    """The float64 variant beside the labelled fastmath and float32 ones, at the two largest sizes, all
    cores, in the same run; extra_info: the one-step velocity difference to the reference."""
    sim = _sim(size, variant)
    median = step_seconds(sim)
    diff = _one_step_velocity_difference(size, variant)
    n = sim.state.n_fluid
    benchmark.extra_info.update({"variant": variant, "n_fluid": n, "threads": numba.get_num_threads(),
                                 "step_seconds": median, "fluid_particle_steps_per_second": n / median,
                                 "max_rel_velocity_difference": float(diff)})
