"""What this variant compiles for a stepper (reference.steppers), handed over through the Variant protocol
(``Variant.stepper_parts``): DFSPH's Jacobi loop (variants/numba/dfsph.py) on this variant's context."""

from __future__ import annotations

from .context import NumbaStepContext


def dfsph_jacobi(ctx, solver, kind, kappa, active, body_force, dt, tolerance, min_iterations, max_iterations):
    """DFSPH's Jacobi loop compiled (NumbaStepContext.dfsph_jacobi), for a context of this variant; None
    (the reference's loop runs) for any other."""
    if not isinstance(ctx, NumbaStepContext):
        return None
    return ctx.dfsph_jacobi(solver, kind, kappa, active, body_force, dt, tolerance, min_iterations, max_iterations)


STEPPER_PARTS = {"dfsph": {"jacobi": dfsph_jacobi}}
