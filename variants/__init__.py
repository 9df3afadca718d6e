"""Variants: faster or alternative implementations of the reference physics, and their one registry.

A variant gives the build its own classes of the reference's effects, constraints and step context,
keyed by the same effect names and built from the same parameters, so case files do not change; states stay the reference ParticleState in the reference particle order. The suite
asks this registry for a variant by name (``get_variant``) and never imports a variant's internals.

Variants (``VARIANTS``):
  reference       the oracle itself (reference/), single-threaded numpy + scipy
  numba           variants/numba: compiled neighbour search, density, pairwise forces, control
  numba_fastmath  the same sources compiled with fastmath=True (a labelled accuracy-cost point)
  numba_float32   float32 neighbour search and lists, float64 sums

Adding a variant: a package under variants/ whose ``__init__`` exposes ``missing(effects)``,
``adapt(effects, info, fallback)``, ``adapt_constraints(constraints)``, ``CONTEXT`` (its StepContext
class) and ``COMPILED`` ({effect name: its class}), then one line in ``VARIANTS`` below.
"""

from __future__ import annotations

import importlib
from typing import Protocol, runtime_checkable

from reference.context import StepContext


@runtime_checkable
class Variant(Protocol):
    """What the suite may ask of a variant."""

    name: str
    description: str
    compiled: bool  # True: runs compiled code and takes a thread count
    exact: bool  # True: float64 without reassociation, agrees with the reference to rounding

    def missing(self, effect_names: list[str]) -> list[str]:
        """The effect names this variant has no implementation of (they need ``fallback``)."""

    def has_twin(self, effect_name: str) -> bool:
        """True when the variant runs its own code for this effect."""

    def effect_classes(self) -> dict[str, type]:
        """{effect type: the variant's class for it}: the build makes those effects of these classes (each
        a subclass of the reference effect: the same parameters and derived constants)."""

    def prepare(self, effects: list, constraints: list, info, fallback: bool) -> tuple[list, list, type, dict]:
        """(effects, constraints, StepContext class, {effect name: which code runs it})."""

    def stepper_parts(self, stepper: str) -> dict:
        """The compiled parts this variant gives the stepper named ``stepper`` (reference.steppers), e.g.
        DFSPH's Jacobi loop: {} where it has none (the stepper runs the reference's)."""

    def set_threads(self, threads: int) -> int:
        """Use ``threads`` threads (clipped to what the variant can use); returns the count in force."""

    def threads(self) -> int:
        """The thread count in force."""

    def default_threads(self, n_fluid: int) -> int:
        """The thread count a run of ``n_fluid`` fluid particles uses when none is asked for."""

    def colour_image(self, points, volumes, grid, kernel):
        """reference.control.voxels.colour_image (the shape metrics' fluid image), by this variant's code.
        A measurement, not the variant's physics: every compiled variant uses the exact (numba) build."""


# Below this many fluid particles a second thread does not pay (it can cost much more under a concurrent
# job); one thread below, every core above. The timings: docs/notes/constants.md.
THREADS_PAY_FROM = 5000


class ReferenceVariant:
    name = "reference"
    description = "the oracle: readable numpy + scipy (reference/)"
    compiled = False
    exact = True

    def missing(self, effect_names):
        return []

    def has_twin(self, effect_name):
        return True

    def effect_classes(self):
        return {}

    def prepare(self, effects, constraints, info, fallback):
        return effects, constraints, StepContext, {e.name: "reference" for e in effects}

    def stepper_parts(self, stepper):
        return {}

    def set_threads(self, threads):
        return 1

    def threads(self):
        return 1  # single-threaded numpy/scipy (BLAS threads are not used by the particle loops)

    def default_threads(self, n_fluid):
        return 1

    def colour_image(self, points, volumes, grid, kernel):
        from reference.control.voxels import colour_image

        return colour_image(points, volumes, grid, kernel)


class CompiledVariant:
    """A variant package (variants.numba and its labelled builds), imported on first use."""

    compiled = True

    def __init__(self, name: str, description: str, exact: bool):
        self.name, self.description, self.exact = name, description, exact

    @property
    def module(self):
        return importlib.import_module(f"variants.{self.name}")

    def missing(self, effect_names):
        return self.module.missing_types(list(effect_names))

    def has_twin(self, effect_name):
        return effect_name in self.module.COMPILED

    def effect_classes(self):
        return dict(self.module.COMPILED)

    def prepare(self, effects, constraints, info, fallback):
        m = self.module
        effects, implementations = m.adapt(effects, info, fallback)
        return effects, m.adapt_constraints(constraints), m.CONTEXT.for_simulation(), implementations

    def stepper_parts(self, stepper):
        return self.module.STEPPER_PARTS.get(stepper, {})

    def set_threads(self, threads):
        import numba

        n = max(1, min(int(threads), numba.config.NUMBA_NUM_THREADS))
        numba.set_num_threads(n)
        return n

    def threads(self):
        import numba

        return numba.get_num_threads()

    def default_threads(self, n_fluid):
        import numba

        return 1 if n_fluid < THREADS_PAY_FROM else numba.config.NUMBA_NUM_THREADS

    def colour_image(self, points, volumes, grid, kernel):
        return importlib.import_module("variants.numba.voxels").colour_image(points, volumes, grid, kernel)


VARIANTS: dict[str, Variant] = {v.name: v for v in (
    ReferenceVariant(),
    CompiledVariant("numba", "compiled with numba (parallel loops), float64, same results to rounding", exact=True),
    CompiledVariant("numba_fastmath", "numba compiled with fastmath=True: looser agreement, labelled", exact=False),
    CompiledVariant("numba_float32", "numba with float32 neighbour search and lists, float64 sums", exact=False),
)}


def get_variant(name: str) -> Variant:
    """The variant called ``name``; KeyError (naming the known ones) for another name."""
    try:
        return VARIANTS[name]
    except KeyError:
        raise KeyError(f"unknown variant {name!r} (available: {', '.join(VARIANTS)})") from None


def variant_specs(exact_only: bool = False) -> tuple[str, ...]:
    """Every name a sweep or the report may give: each variant, and each compiled one ``+fallback``
    (``exact_only``: the variants that agree with the reference to rounding)."""
    return tuple(n for v in VARIANTS.values() if v.exact or not exact_only
                 for n in ((v.name, f"{v.name}+fallback") if v.compiled else (v.name,)))


def parse_spec(spec: str) -> tuple[str, bool]:
    """``numba+fallback`` -> ("numba", True): effects the variant lacks run the reference's code."""
    if spec not in variant_specs():
        raise KeyError(f"unknown variant {spec!r} (expected one of {', '.join(variant_specs())})")
    name, _, fb = spec.partition("+")
    return name, bool(fb)
