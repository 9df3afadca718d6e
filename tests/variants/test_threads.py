"""The threaded build of the numba variant against its plain build (variants/numba/jit.py).

The test processes run one numba thread, so their loops are compiled as plain loops; a user's run uses
the threaded build (numba's parallel transform of the prange loops). Here a process with two threads
runs the same steps of the dam break (the Verlet search, the fused pressure and viscosity pass, the
walls, the density), and its state must equal the plain build's: each prange loop writes only its own
rows, so a race (two threads writing one slot, a sum shared across rows) or a wrong parallel transform
shows as a difference. The tolerance is the variants' own agreement with the reference (rtol 1e-10):
only the order of a reduction may differ between the builds.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys

import numpy as np
import pytest

from skelsph.build import build
from skelsph.case import load_case

CASES = ("dam_break_2d",)
STEPS = 30
RTOL = 1e-10

_CHILD = """
import json, sys
import numpy as np
from skelsph.build import build
from skelsph.case import load_case
from variants import get_variant
from variants.numba import jit

names, steps, out = json.loads(sys.argv[1])
assert jit.THREADED, "the child must compile the threaded build"
get_variant("numba").set_threads(2)
arrays = {}
for name in names:
    sim = build(load_case(name, tier="coarse"), "numba", fallback=True)
    for _ in range(steps):
        sim.step(1e9)
    for key in ("position", "velocity", "density"):
        arrays[f"{name}.{key}"] = getattr(sim.state, key)
np.savez(out, **arrays)
"""


def _plain(name):
    sim = build(load_case(name, tier="coarse"), "numba", fallback=True)
    for _ in range(STEPS):
        sim.step(1e9)
    return sim.state


@pytest.mark.slow(seconds=50)
def test_the_threaded_build_equals_the_plain_build(tmp_path):
    from variants.numba import jit

    if jit.THREADED:
        pytest.skip("this process runs the threaded build itself (NUMBA_NUM_THREADS > 1): nothing to compare")
    out = tmp_path / "threaded.npz"
    env = {**os.environ, "NUMBA_NUM_THREADS": "2"}
    r = subprocess.run([sys.executable, "-c", _CHILD, json.dumps([CASES, STEPS, str(out)])], env=env,
                       capture_output=True, text=True, timeout=900)
    assert r.returncode == 0, r.stderr[-3000:]
    threaded = np.load(out)
    for name in CASES:
        state = _plain(name)
        for key in ("position", "velocity", "density"):
            plain = getattr(state, key)
            np.testing.assert_allclose(threaded[f"{name}.{key}"], plain, rtol=RTOL, atol=RTOL * np.abs(plain).max(),
                                       err_msg=f"{name}: {key} of the threaded build")
