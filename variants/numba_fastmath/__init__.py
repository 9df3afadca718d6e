"""The numba variant compiled with ``fastmath=True``: a separate, labelled variant.

Same sources as ``variants.numba`` (this package's ``__path__`` is that folder, so every module is loaded
again under this package; ``jit.py`` reads ``MODE`` below and sets the flags). LLVM may reassociate the
neighbour sums and use approximate reciprocals and square roots, so the one-step agreement with the
reference is to the looser tolerance stated in tests/variants/test_variants.py, not rtol 1e-10.
"""

from __future__ import annotations

import os

MODE = "fastmath"
__path__ = [os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "numba")]

from .adapt import adapt, missing, missing_types  # noqa: E402
from .constraints import adapt_constraints  # noqa: E402
from .context import NumbaStepContext  # noqa: E402
from .effects import COMPILED, PAIRLESS  # noqa: E402
from .steppers import STEPPER_PARTS  # noqa: E402

CONTEXT = NumbaStepContext  # the step context class the Variant protocol asks for (variants/__init__.py)

__all__ = ["CONTEXT", "NumbaStepContext", "adapt", "adapt_constraints", "missing", "missing_types", "COMPILED", "PAIRLESS",
           "STEPPER_PARTS"]
