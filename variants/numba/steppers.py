"""What this variant compiles for a stepper (reference.steppers), handed over through the Variant protocol
(``Variant.stepper_parts``): DFSPH's operators and Jacobi loop on this variant's context
(variants/numba/dfsph_operators.py)."""

from __future__ import annotations

from .dfsph_operators import operators

STEPPER_PARTS = {"dfsph": {"operators": operators}}
