"""Optional peer benchmark: skelsph's numba variant against SPlisHSPlasH (PyPI ``pysplishsplash``) WCSPH
on the same dam-break scene at the same support-radius-to-spacing ratio (2: SPlisHSPlasH's support is
four particle radii), 2D at ~50k and 3D at ~30k fluid particles, 1 and 2 threads, both in motion: each
code is timed over a window that starts at the same simulated time, mid-collapse (``moving.t_start()``,
T = t sqrt(2g/a) = 1), so our Verlet lists are rebuilt inside it as a user's run rebuilds them
(their count is in extra_info) while SPlisHSPlasH searches every step, as it always does.

SPlisHSPlasH runs in a subprocess (its wheel segfaults on import unless its bundled GL libraries are
preloaded, and one process cannot run two scenes): it steps from rest to that time untimed, then a
time-step callback times the next ``PEER_WINDOW`` steps (fixed step ``DT``); the one peer run per
configuration comes right before our three timed rounds of 20 steps (both see the same load; the peer
takes minutes to reach mid-collapse, so it is not repeated per round).
skelsph runs dam_break_2d / dam_break_3d with the cubic spline at support 2 spacings, the case's own
weakly compressible pressure, artificial viscosity and Adami walls. The two codes do not do the same
work per step (SPlisHSPlasH: Tait EOS, Akinci boundary particles, its own neighbour search; skelsph:
ideal-gas EOS, Adami wall pressure extrapolation, artificial viscosity): the ratio is of
fluid-particle-steps per second, measured in the same run (these machines are shared and noisy).

    .venv/bin/pip install pysplishsplash   # optional, never a dependency
    .venv/bin/python -m pytest benchmarks/peers --benchmark-autosave
"""

import importlib.util
import json
import os
import re
import subprocess
import sys
from pathlib import Path

import numba
import pytest

from moving import A, front, moving_sim, t_start
from race import peer_env as _peer_env  # benchmarks/peers/race.py

SCENES = {"2d_50k": (2, "dam_break_2d", A / 158.75), "3d_30k": (3, "dam_break_3d", A / 24.6)}
SCRIPT = Path(__file__).with_name("splishsplash_scene.py")
DT = 2e-5  # s, the peer's fixed step (splishsplash_scene.DT)
PEER_WINDOW = 200  # steps timed after the peer reaches mid-collapse
SPEC = importlib.util.find_spec("pysplishsplash")  # finds the extension module without loading it
pytestmark = pytest.mark.skipif(SPEC is None, reason="pysplishsplash is not installed (optional peer: pip install pysplishsplash)")




def _peer_run(dim: int, spacing: float, threads: int, out: Path) -> dict:
    """One peer run from rest to ``t_start()`` and its timed window: the JSON record of the scene script
    with the fluid count ``n`` from SPlisHSPlasH's log."""
    start = round(t_start() / DT)
    r = subprocess.run([sys.executable, str(SCRIPT), str(dim), repr(spacing), str(start), str(PEER_WINDOW), str(out)],
                       env=_peer_env(threads), capture_output=True, text=True, timeout=3600)
    if r.returncode != 0:
        pytest.fail(f"SPlisHSPlasH exited with {r.returncode}: {r.stderr[-500:]}")
    record = json.loads(r.stdout.strip().splitlines()[-1])
    record["n"] = int(re.search(r"Number of fluid particles: (\d+)", r.stdout).group(1))
    return record


def _skelsph(name, spacing):
    overrides = {"sph.support_factor": 2.0, "sph.density_kernel": "cubic_spline",
                 "effects.pressure_monaghan1992.kernel": "cubic_spline",
                 "effects.artificial_viscosity_monaghan1992.kernel": "cubic_spline"}
    sim = moving_sim(name, spacing, "numba", overrides)
    sim.step(1.0)  # compilation and the first list build outside the timing
    return sim


@pytest.mark.parametrize("threads", [1, 2])
@pytest.mark.parametrize("scene", list(SCENES))
def test_numba_against_splishsplash(benchmark, step_seconds, scene, threads, tmp_path):
    if threads > numba.config.NUMBA_NUM_THREADS:
        pytest.skip(f"only {numba.config.NUMBA_NUM_THREADS} numba threads available")
    dim, name, spacing = SCENES[scene]
    numba.set_num_threads(threads)
    try:
        sim = _skelsph(name, spacing)
        front_start = front(sim)
        record = _peer_run(dim, spacing, threads, tmp_path)  # right before our rounds: the same load
        ours = step_seconds(sim)
    finally:
        numba.set_num_threads(numba.config.NUMBA_NUM_THREADS)
    n_peer, peer = record["n"], record["window_seconds"] / record["window_steps"]
    n = sim.state.n_fluid
    ratio = (n / ours) / (n_peer / peer)
    benchmark.extra_info.update({"n_fluid": n, "threads": threads, "step_seconds": ours,
                                 "fluid_particle_steps_per_second": n / ours, "peer": "SPlisHSPlasH 2.19 WCSPH",
                                 "peer_n_fluid": n_peer, "peer_step_seconds": peer,
                                 "peer_fluid_particle_steps_per_second": n_peer / peer,
                                 "ratio_vs_peer": ratio, "support_over_spacing": 2.0,
                                 "peer_window_steps": record["window_steps"], "peer_time_start": record["time_start"],
                                 "peer_front_start": record["front_start"], "peer_front_end": record["front_end"],
                                 "front_start": front_start})
    print(f"\n{scene} {threads} thread(s): skelsph numba {n / ours:.3g} vs SPlisHSPlasH {n_peer / peer:.3g} "
          f"fluid-particle-steps/s: ratio {ratio:.2f} "
          f"(rebuilds/step {benchmark.extra_info['list_rebuilds_per_step']:.2f}; fronts {front_start:.2f} / "
          f"peer {record['front_start']:.2f})")


TTS_SCENES = [s for s in os.environ.get("SKELSPH_TTS_SCENES", "2d_3k").split(",") if s]


@pytest.mark.parametrize("threads", [1, 2])
@pytest.mark.parametrize("method", ["wcsph", "dfsph"])
@pytest.mark.parametrize("scene", TTS_SCENES)
def test_splishsplash_time_to_solution(benchmark, scene, method, threads, tmp_path):
    """The peer's half of benchmarks/test_time_to_solution.py: SPlisHSPlasH's WCSPH (the fixed step
    splishsplash_scene.DT) and DFSPH (its defaults; both in splishsplash_scene.time_to_solution) from
    rest to T = 5 (3D: T = 4) on the same scene and spacing, its front judged by the suite's own dam-break
    validator and gates (skelsph.studies.time_to_solution.peer_front_errors). Run both files in one
    session to compare (SKELSPH_TTS_SCENES selects the scenes for both)."""
    from skelsph.studies.time_to_solution import SCENES as TTS, peer_front_errors, table

    if scene not in TTS:
        pytest.fail(f"SKELSPH_TTS_SCENES names an unknown scene {scene!r} (known: {', '.join(TTS)})")
    dim, spacing = TTS[scene]
    t_end = 0.2698 if dim == 2 else 0.2159  # T = 5 (2D), T = 4 (3D, as dam_break_3d)
    record = {}

    def run():
        r = subprocess.run([sys.executable, str(SCRIPT), "tts", str(dim), repr(spacing), method, repr(t_end),
                            str(tmp_path)], env=_peer_env(threads), capture_output=True, text=True, timeout=7200)
        if r.returncode != 0:
            pytest.fail(f"SPlisHSPlasH exited with {r.returncode}: {r.stderr[-500:]}")
        record.update(json.loads(r.stdout.strip().splitlines()[-1]))
        record["n"] = int(re.search(r"Number of fluid particles: (\d+)", r.stdout).group(1))

    benchmark.pedantic(run, rounds=1, iterations=1)
    errors = peer_front_errors(scene, record.pop("samples"))
    row = {"solver": f"SPlisHSPlasH {method}", "scene": scene, "threads": threads, "n_fluid": record["n"],
           "steps": record["steps"], "wall_seconds": record["wall_seconds"],
           "step_rate": record["n"] * record["steps"] / record["wall_seconds"], **errors,
           "particles_outside": record.get("outside", 0),  # left the box (the front is of those inside it)
           "excluded": "the position reads for the front (observe_seconds), process start and scene set-up"}
    benchmark.extra_info.update({**row, "observe_seconds": record["observe_seconds"]})
    print("\n" + table([row]))
