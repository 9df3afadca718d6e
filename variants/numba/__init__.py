"""The numba variant: compiled neighbour search, density and pairwise forces, keyed by the reference's
effect names, taking and returning the reference ParticleState in the reference order.

``adapt(effects, fallback)`` swaps each reference effect for its compiled twin. An effect without one
(surface tension, skeletal control, particle shifting, heat conduction, ...) refuses the case with a
message naming it, unless ``fallback`` is set: then the reference implementation runs it (on the numba
neighbour lists) and ``implementations`` records which code ran each effect. The wall model (Adami
2012), the EOS and the integrators are the reference's in every variant.
"""

from __future__ import annotations

from .context import NumbaStepContext
from .effects import COMPILED, PAIRLESS

VARIANTS = ("numba",)


def missing(effects) -> list[str]:
    return missing_types([e.name for e in effects])


def missing_types(names: list[str]) -> list[str]:
    """The effect names (case ``effects[].type``) this variant has no implementation of."""
    return [n for n in names if n not in COMPILED and n not in PAIRLESS]


def adapt(effects, info, fallback: bool) -> tuple[list, dict[str, str]]:
    """(effects for the variant, {effect name: 'numba' | 'reference'})."""
    out, impl = [], {}
    for e in effects:
        if e.name in COMPILED:
            twin = COMPILED[e.name].__new__(COMPILED[e.name])
            twin.__dict__.update(e.__dict__)  # same parameters, same derived constants
            out.append(twin)
            impl[e.name] = "numba"
        else:
            out.append(e)
            impl[e.name] = "shared (no neighbour sums)" if e.name in PAIRLESS else "reference"
    return out, impl


__all__ = ["NumbaStepContext", "adapt", "missing", "VARIANTS"]
