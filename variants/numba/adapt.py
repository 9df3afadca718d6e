"""Swap reference effects for their compiled twins (see the package doc)."""

from __future__ import annotations

from .effects import COMPILED, PAIRLESS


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
