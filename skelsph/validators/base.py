"""The validator contract, the companion runs a validator may declare, and the one validator registry.

A case's ``[validation]`` table names one validator, its parameters and the tolerances of its metrics.
A validator only measures:

  observe(sim) -> dict                 every ``time.observe_interval`` (saved as observations.json)
  companions(sim) -> {name: Companion} what it needs besides the run: the same case without control,
                                       a py-pde grid solution ... (declared here, executed by the runner,
                                       skelsph.run.companions)
  evaluate(sim, history, companions) -> {metric: value}
  extra                                a dict for metrics.json (validator_info), or None

and its figure, drawn from saved run directories only, is registered beside it by name
(``@figure_for("hydrostatic_exact")``, in ``FIGURES``).

Validators register by name in ``VALIDATORS``: the built-in ones in skelsph.validators, others from
outside the package through the entry-point group ``skelsph.validators`` (``name = "module:Class"``)
or a ``[validation] type = "module:Class"`` in the case file (``resolve_validator``).
"""

from __future__ import annotations

import importlib
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

from reference.params import Param

from skelsph.schema import CaseError


@dataclass(frozen=True)
class CaseWithout:
    """The same case and initial state with ``effect`` removed, stepped to ``until`` (s); the runner
    returns the final ParticleState (with the simulation's settings as ``.settings``)."""

    effect: str
    until: float


@dataclass(frozen=True)
class GridSolution:
    """A py-pde solution: ``skelsph.eulerian.<solver>(**arguments)``; the runner returns its result."""

    solver: str
    arguments: dict = field(default_factory=dict)


Companion = CaseWithout | GridSolution


class Validator:
    name = "validator"
    parameters: dict[str, Param] = {}
    metrics: tuple[str, ...] = ()
    requires: tuple[str, ...] = ()  # optional modules its companions import (checked before a run starts)
    glossary: dict[str, tuple[str, str]] = {}  # metric: (unit, meaning) of metrics the package glossary lacks

    def __init__(self, params: dict, case):
        self.params = params
        self.case = case
        self.extra: dict | None = None

    @classmethod
    def metric_names(cls, params: dict) -> tuple[str, ...]:
        """The metrics this validator reports for these (resolved) parameters."""
        return cls.metrics

    def state_dict(self) -> dict:
        """What observe() accumulated: the public attributes besides ``params`` and ``case`` (checkpoints)."""
        return {k: v for k, v in vars(self).items() if k not in ("params", "case") and not k.startswith("_")}

    def load_state_dict(self, d: dict) -> None:
        """Put back what ``state_dict`` saved (public attributes only: ``params``, ``case`` and private ones
        are never overwritten from a file)."""
        private = [k for k in d if k in ("params", "case") or k.startswith("_")]
        if private:
            raise ValueError(f"{type(self).__name__}: a checkpoint may not set {sorted(private)}")
        for key, value in d.items():
            setattr(self, key, value)

    def describe(self, metric: str) -> tuple[str, str] | None:
        """(unit, meaning) of one of this validator's metrics: its own ``glossary`` first, then the
        package's (skelsph.validators.glossary); None when neither knows it."""
        from .glossary import describe

        return self.glossary.get(metric) or describe(metric)

    def observe(self, sim) -> dict:
        return {"t": sim.state.time}

    def companions(self, sim) -> dict[str, Companion]:
        return {}

    def evaluate(self, sim, history: list[dict], companions: dict[str, Any]) -> dict[str, float]:
        raise NotImplementedError



def wall_metrics(sim) -> dict[str, float]:
    """wall_crossings (fluid beyond a walled side after the constraints) and wall_penetrations (before them)."""
    return {"wall_crossings": float(sim.n_wall_crossings), "wall_penetrations": float(sim.n_wall_penetrations)}


VALIDATORS: dict[str, type[Validator]] = {}
FIGURES: dict[str, Callable[[list[Path], Path], Path]] = {}  # validator name -> draw(run dirs, out folder)


def figure_for(validator_name: str):
    """Decorator: register ``draw(runs, out) -> png path`` as the figure of a validator's runs."""
    def deco(draw):
        FIGURES[validator_name] = draw
        return draw
    return deco


def register(cls: type[Validator]) -> type[Validator]:
    """Class decorator: add a validator to the registry under its ``name``."""
    if cls.name in VALIDATORS and VALIDATORS[cls.name] is not cls:
        raise ValueError(f"a validator named {cls.name!r} is registered already ({VALIDATORS[cls.name].__module__})")
    VALIDATORS[cls.name] = cls
    return cls


def load_entry_points() -> None:
    """Register the validators other packages declare in the entry-point group ``skelsph.validators``
    (``[project.entry-points."skelsph.validators"] my_check = "my_pkg.checks:MyCheck"``); a name the
    package registers already keeps the package's validator."""
    from importlib.metadata import entry_points

    for ep in entry_points(group="skelsph.validators"):
        if ep.name not in VALIDATORS:
            VALIDATORS[ep.name] = ep.load()


def resolve_validator(type_name: str, file: str, folder: Path | None = None) -> type[Validator]:
    """The validator a case names: a registered name (the package's, or an entry point's), or
    ``module:Class``, importable from the Python path or from the case file's folder (``folder``, else
    that of ``file`` where it is a path)."""
    if type_name not in VALIDATORS and ":" not in type_name:
        load_entry_points()
    if type_name in VALIDATORS:
        return VALIDATORS[type_name]
    if ":" in type_name:
        module, _, cls_name = type_name.partition(":")
        where = str(Path(folder if folder is not None else Path(file).parent).resolve())
        if where not in sys.path:
            sys.path.append(where)  # after the installed packages: a case's module never shadows one
        try:
            cls = getattr(importlib.import_module(module), cls_name)
        except (ImportError, AttributeError) as exc:
            raise CaseError(file, "validation.type", type_name, f"cannot import this validator ({exc})") from None
        if not (isinstance(cls, type) and issubclass(cls, Validator)):
            raise CaseError(file, "validation.type", type_name, "is not a skelsph.validators.Validator subclass")
        return cls
    raise CaseError(file, "validation.type", type_name,
                    f"unknown validator (known: {', '.join(sorted(VALIDATORS))}, or module:Class)")
