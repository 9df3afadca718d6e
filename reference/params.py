"""Declarative parameter specs of the effects (and of the suite's case schema and validators).

A ``Param`` states a key's type, default (or REQUIRED), unit and physical check, so every parameter's
meaning and unit is written once. Checking a table against its specs, and the error that names the
file, key and value, are the suite's (skelsph/schema.py): the physics only declares.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Callable

REQUIRED = object()


class EffectParamError(ValueError):
    """An effect refuses one of its parameters (the suite names the file and ``effects.<type>.<key>``
    when it reports it)."""

    def __init__(self, key: str, value: Any, reason: str):
        self.key, self.value, self.reason = key, value, reason
        super().__init__(f"{key} = {value!r}: {reason}")


@dataclass(frozen=True)
class Param:
    """One key: kind is 'float', 'int', 'bool', 'str', 'vector' (dim floats), 'floats', 'strs',
    'bools', 'table', 'tables' (array of tables); ``choices`` limits a str; ``check(value) -> reason | None`` tests physics."""

    kind: str
    default: Any = REQUIRED
    unit: str = ""
    doc: str = ""
    choices: tuple | None = None
    check: Callable[[Any], str | None] | None = None


def positive(v):
    return None if v > 0 else "must be > 0"


def non_negative(v):
    return None if v >= 0 else "must be >= 0"


