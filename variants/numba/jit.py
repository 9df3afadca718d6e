"""JIT flags of the numba variants, in one place.

The default variant (``variants.numba``) is float64 without fastmath, so it can agree with the reference
to rtol 1e-10. ``variants.numba_fastmath`` compiles these same sources with ``fastmath=True`` (LLVM may
reassociate sums and use approximate reciprocals): its package sets ``MODE = "fastmath"`` and points its
``__path__`` here, so each module is loaded a second time under that package with these flags. Each
mode compiles and caches its own build (the same functions under another flag set: numba keys a cache
entry by source file and function only, so each mode has a cache folder of its own, ``cache_root``).
``variants.numba_float32`` (``MODE = "float32"``) stores the positions the neighbour search reads and
the neighbour lists (r_ij, |r_ij|) in float32, half the memory traffic of the lists; the sums still
accumulate in float64 (the kernels' constants are float64), so its error is that of float32 positions
and offsets, about 1e-7 of the domain size, not of float32 arithmetic.
``cache=True`` keeps compiled code between runs (the first run of a fresh checkout pays the compilation),
in the user's cache folder (``cache_root``: platformdirs' user cache of skelsph, e.g.
~/.cache/skelsph/numba/<folder hash>/float64-threaded on Linux), not beside the sources, so a read-only
install caches too; a ``NUMBA_CACHE_DIR`` the user sets replaces the user cache folder
(<NUMBA_CACHE_DIR>/skelsph/float64-threaded; numba adds the sources' path below it).
``parallel`` turns the prange loops over particles into threaded loops; the thread count is numba's
(NUMBA_NUM_THREADS, or ``numba.set_num_threads``). With one thread (NUMBA_NUM_THREADS=1 when skelsph is
imported, as in the test processes) the prange loops are compiled as plain loops (``THREADED`` False):
the same loops in the same order, compiled in a third of the time, since numba's parallel transform
(parfors) is most of the compilation; tests/variants/test_threads.py holds the threaded build to the
plain one.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numba
import numpy as np

MODE = getattr(sys.modules.get(__package__), "MODE", "float64")  # "fastmath", "float32": the sibling packages


THREADED = numba.config.NUMBA_NUM_THREADS > 1  # False: prange loops compiled as plain loops (module doc)


def cache_root() -> Path:
    """Where this build's compiled code is cached: <user cache>/skelsph/numba/<12 hex digits of this
    folder's path>/<mode>-<threaded or serial>, or <NUMBA_CACHE_DIR>/skelsph/<mode>-<...> where the user
    set one. Two checkouts, two modes, or the threaded and the plain build never share a cache."""
    import hashlib

    build = f"{MODE}-{'threaded' if THREADED else 'serial'}"
    if numba.config.CACHE_DIR:  # numba's own locator then adds the sources' path below it
        return Path(numba.config.CACHE_DIR) / "skelsph" / build
    import platformdirs

    here = str(Path(__file__).resolve().parent)
    return Path(platformdirs.user_cache_dir("skelsph")) / "numba" / hashlib.sha256(here.encode()).hexdigest()[:12] / build


def _drop_stale_cache(root: Path) -> None:
    """numba keys a function's cache by its own source file only: a loop in effects.py inlines kernels.py
    and neighbours.py, and would keep its old compiled code after they change. So the cache of this
    folder is kept only while every source in it is unchanged (a hash of them, beside the cache)."""
    import hashlib

    here = Path(__file__).parent
    digest = hashlib.sha256(b"".join(p.read_bytes() for p in sorted(here.glob("*.py")))).hexdigest()
    stamp = root / "numba_sources.sha256"
    try:
        if stamp.exists() and stamp.read_text() == digest:
            return
        root.mkdir(parents=True, exist_ok=True)
        for f in list(root.rglob("*.nbi")) + list(root.rglob("*.nbc")):
            f.unlink(missing_ok=True)
        stamp.write_text(digest)
    except OSError:  # no writable cache folder: numba then compiles without its cache
        pass


CACHE_DIR = cache_root()
_drop_stale_cache(CACHE_DIR)


def _cached_here(decorator):
    """``decorator`` (a numba.njit) applied with numba's cache folder set to CACHE_DIR: numba fixes a
    function's cache location when it decorates it, so only skelsph's functions go there."""
    def apply(fn):
        before, numba.config.CACHE_DIR = numba.config.CACHE_DIR, str(CACHE_DIR)
        try:
            return decorator(fn)
        finally:
            numba.config.CACHE_DIR = before
    return apply


FLAGS = {"cache": True, "fastmath": MODE == "fastmath", "error_model": "numpy"}
REAL = np.float32 if MODE == "float32" else np.float64  # positions of the search and the neighbour lists

njit = _cached_here(numba.njit(**FLAGS))
# small helpers called once per pair (kernels, pair offsets): inlined into the loops at numba's IR level;
# called as functions they cost several times the loop's own arithmetic (docs/notes/constants.md)
njit_inline = _cached_here(numba.njit(inline="always", **FLAGS))
# only the explicit prange loops run in parallel: numba's other conversions (array expressions, np.zeros,
# reductions such as a.max()) would each become a parallel region of its own, compiled as a separate
# gufunc (a third of the compile time of the neighbour search) for work that is a small part of a step
PARALLEL = {"prange": True, "numpy": False, "reduction": False, "setitem": False, "comprehension": False,
            "stencil": False, "fusion": False, "inplace_binop": False}
njit_parallel = _cached_here(numba.njit(parallel=PARALLEL if THREADED else False, **FLAGS))
prange = numba.prange
