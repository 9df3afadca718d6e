"""The numba variant: compiled neighbour search, density and pairwise forces, keyed by the reference's
effect names, taking and returning the reference ParticleState in the reference order.

The build makes each effect of its compiled class where ``COMPILED`` has one (a subclass of the
reference effect: the same parameters and constants, its own loops); ``adapt(effects, info, fallback)``
warms them and gives the pair-term effects their shared pass (pair_pass.py). An effect without a
compiled class (heat conduction, ...) refuses the case with a message naming it, unless ``fallback`` is
set: then the reference implementation runs it (on the numba neighbour lists) and ``implementations``
records which code ran each effect. The Adami 2012 wall
fields and the domain box are compiled too (``adapt_constraints``); the EOS and the integrators are the
reference's in every variant. The DFSPH solver (reference.steppers.dfsph) is the reference's too, but its operators
and Jacobi loop run compiled (``dfsph_operators.py``, ``dfsph.py``; ``STEPPER_PARTS`` hands them to the
stepper through the Variant protocol): the same iteration, agreeing with the reference's to rounding
and taking the same iterations.
"""

from __future__ import annotations

from .adapt import adapt, missing, missing_types
from .constraints import adapt_constraints
from .context import NumbaStepContext
from .effects import COMPILED, PAIRLESS

from .steppers import STEPPER_PARTS

CONTEXT = NumbaStepContext  # the step context class the Variant protocol asks for (variants/__init__.py)

__all__ = ["CONTEXT", "NumbaStepContext", "adapt", "adapt_constraints", "missing", "missing_types", "COMPILED", "PAIRLESS",
           "STEPPER_PARTS"]
