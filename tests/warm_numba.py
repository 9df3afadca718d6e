"""Compile the numba variant's loops into numba's on-disk cache before the test processes start.

`make test` runs one test process per core; on a fresh checkout each would compile the loops it meets
(about two minutes of one core for the 2D and 3D WCSPH, DFSPH and control loops) and, meeting the same
loops at the same time, compile most of them twice. tests/conftest.py runs this script twice, side by
side (``2d`` and ``3d``, one core each), before the test processes start; they then load the compiled
code from the cache (__pycache__, kept while the sources are unchanged: variants/numba/jit.py). Each case
is built at its coarse tier and stepped twice, which compiles what its run needs. The fastmath and
float32 variants are not cached (jit.py) and are not warmed.

    python tests/warm_numba.py 2d|3d
"""

from __future__ import annotations

import os
import sys
import time
from pathlib import Path

os.environ.setdefault("NUMBA_NUM_THREADS", "1")
# run as a script, its folder heads sys.path, and tests/variants would hide the top-level package variants
sys.path = [p for p in sys.path if Path(p or ".").resolve() != Path(__file__).resolve().parent]

# split for balance: each list is about a minute of compilation on one core (measured 2026-12-18)
GROUPS = {
    "2d": ["dam_break_2d", "hydrostatic_column_2d", "poiseuille_2d", "dam_break_2d_dfsph", "sphere_keyframe_2d",
           "taylor_green_2d"],
    "3d": ["dam_break_3d", "hydrostatic_column_3d", "dam_break_3d_dfsph", "sphere_keyframe_3d",
           "droplet_oscillation_2d"],
}


def warm(names: list[str]) -> None:
    from skelsph.build import build
    from skelsph.case import load_case

    for name in names:
        t = time.perf_counter()
        case = load_case(name, tier="coarse")
        sim = build(case, "numba", fallback=True)
        for _ in range(2):
            sim.step(case["time"]["end"])
        print(f"warm_numba: {name} {time.perf_counter() - t:.1f} s", flush=True)


if __name__ == "__main__":
    if len(sys.argv) != 2 or sys.argv[1] not in GROUPS:
        sys.exit(f"usage: python {sys.argv[0]} {'|'.join(GROUPS)}")
    warm(GROUPS[sys.argv[1]])
