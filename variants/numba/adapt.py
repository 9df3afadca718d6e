"""The compiled effects of a case made ready to run: warmed, and their pair passes shared (see the package doc)."""

from __future__ import annotations

from .effects import (COMPILED, FUSABLE_PRESSURE, PAIRLESS, ArtificialViscosityMonaghan1992Numba, ViscosityMorris1997Numba,
                      ViscosityMueller2003Numba)
from .pair_pass import PairPass


def missing(effects) -> list[str]:
    return missing_types([e.name for e in effects])


def missing_types(names: list[str]) -> list[str]:
    """The effect names (case ``effects[].type``) this variant has no implementation of."""
    return [n for n in names if n not in COMPILED and n not in PAIRLESS]


def adapt(effects, info, fallback: bool) -> tuple[list, dict[str, str]]:
    """(effects for the variant, {effect name: which code runs it}): the build made the effects this
    variant compiles of its classes (``COMPILED``, via the Variant protocol's ``effect_classes``); here they
    are warmed (compiled before the first step) and the pair-term effects given their pair passes."""
    out, impl = list(effects), {}
    for e in out:
        if isinstance(e, tuple(COMPILED.values())):
            e.warm(info.dim)
            impl[e.name] = getattr(e, "implementation", "numba")  # what runs: numba, or numba + reference parts
        else:
            impl[e.name] = "shared (no neighbour sums)" if e.name in PAIRLESS else "reference"
    _share_pair_passes(out)
    return out, impl


def _share_pair_passes(effects) -> None:
    """Give the pair-term effects their passes (pair_pass.PairPass): the case's one pressure effect, its
    artificial viscosity (where it has that pressure: alone the viscosity keeps its full-row loop) and its
    one Morris or Müller viscosity share one pass; a pressure effect beside another has a pass of its own."""
    pressure = [e for e in effects if isinstance(e, FUSABLE_PRESSURE)]
    viscosity = [e for e in effects if isinstance(e, ArtificialViscosityMonaghan1992Numba)]
    laplace = [e for e in effects if isinstance(e, (ViscosityMorris1997Numba, ViscosityMueller2003Numba))]
    one_pressure = pressure[0] if len(pressure) == 1 else None
    shared = PairPass(pressure=one_pressure,
                      viscosity=viscosity[0] if len(viscosity) == 1 and one_pressure is not None else None,
                      laplace=laplace[0] if len(laplace) == 1 else None)
    for e in (shared.pressure, shared.viscosity, shared.laplace):
        if e is not None:
            e.pair_pass = shared
    for e in pressure:
        if e.pair_pass is None:
            e.pair_pass = PairPass(pressure=e)
