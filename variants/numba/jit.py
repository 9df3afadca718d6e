"""JIT flags of the numba variant, in one place.

The default variant is float64 without fastmath, so it can agree with the reference to rtol 1e-10.
``cache=True`` keeps compiled code in __pycache__ between runs (the first run of a fresh checkout pays
the compilation, about 10-20 s on 2 cores). ``parallel=True`` turns the loops over particles into
prange loops; the thread count is numba's (NUMBA_NUM_THREADS, or ``numba.set_num_threads``).
"""

from __future__ import annotations

import numba

FLAGS = {"cache": True, "fastmath": False, "error_model": "numpy"}

njit = numba.njit(**FLAGS)
njit_parallel = numba.njit(parallel=True, **FLAGS)
prange = numba.prange
