"""The numba variant with float32 neighbour search and lists: a separate, labelled variant.

Same sources as ``variants.numba`` (this package's ``__path__`` is that folder, so every module is loaded
again under this package; ``jit.py`` reads ``MODE`` below). The neighbour search reads float32 positions
and writes float32 r_ij and |r_ij|; the sums accumulate in float64. Its agreement with the reference is
to the float32 tolerances stated in tests/variants/test_variants.py.
"""

from __future__ import annotations

import os

MODE = "float32"
__path__ = [os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "numba")]

from .adapt import adapt, missing, missing_types  # noqa: E402
from .constraints import adapt_constraints  # noqa: E402
from .context import NumbaStepContext  # noqa: E402
from .effects import COMPILED, PAIRLESS  # noqa: E402
from .steppers import STEPPER_PARTS  # noqa: E402

CONTEXT = NumbaStepContext  # the step context class the Variant protocol asks for (variants/__init__.py)

__all__ = ["CONTEXT", "NumbaStepContext", "adapt", "adapt_constraints", "missing", "missing_types", "COMPILED", "PAIRLESS",
           "STEPPER_PARTS"]
