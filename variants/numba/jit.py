"""JIT flags of the numba variants, in one place.

The default variant (``variants.numba``) is float64 without fastmath, so it can agree with the reference
to rtol 1e-10. ``variants.numba_fastmath`` compiles these same sources with ``fastmath=True`` (LLVM may
reassociate sums and use approximate reciprocals): its package sets ``MODE = "fastmath"`` and points its
``__path__`` here, so each module is loaded a second time under that package with these flags. The
fastmath build is not cached (numba's cache is keyed by source file and function, so two flag sets of
one file must not share it): each process compiles it once, about 20-40 s on 2 cores.
``variants.numba_float32`` (``MODE = "float32"``) stores the positions the neighbour search reads and
the neighbour lists (r_ij, |r_ij|) in float32, half the memory traffic of the lists; the sums still
accumulate in float64 (the kernels' constants are float64), so its error is that of float32 positions
and offsets, about 1e-7 of the domain size, not of float32 arithmetic.
``cache=True`` keeps compiled code in __pycache__ between runs (the first run of a fresh checkout pays
the compilation, about 10-20 s on 2 cores). ``parallel=True`` turns the loops over particles into
prange loops; the thread count is numba's (NUMBA_NUM_THREADS, or ``numba.set_num_threads``).
"""

from __future__ import annotations

import sys

import numba
import numpy as np

MODE = getattr(sys.modules.get(__package__), "MODE", "float64")  # "fastmath", "float32": the sibling packages
FLAGS = {"cache": MODE == "float64", "fastmath": MODE == "fastmath", "error_model": "numpy"}
REAL = np.float32 if MODE == "float32" else np.float64  # positions of the search and the neighbour lists

njit = numba.njit(**FLAGS)
# small helpers called once per pair (kernels, pair offsets): inlined into the loops at numba's IR level;
# called as functions they cost about three times the loop's own arithmetic (measured at 2D 100k)
njit_inline = numba.njit(inline="always", **FLAGS)
njit_parallel = numba.njit(parallel=True, **FLAGS)
prange = numba.prange
