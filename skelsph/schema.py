"""Case tables checked against their parameter specs (reference.params.Param), the suite's error, and
the resolved case's type.

``resolve_table`` refuses unknown and missing keys and fills defaults; ``coerce`` type-checks one value
and runs its physical check. Every refusal is a ``CaseError`` naming the file, the key and the value.
``Case`` is what skelsph.case.load_case returns (and a run directory's case.toml reads back as): the
resolved tables with the quantities derived from them (spacing, support radius), in the bottom layer so
that every layer, the figures' readers included, may hold one. A Case is frozen, its tables too
(``frozen``: dicts and lists that refuse changes, still dicts and lists to json, TOML and ==): every
holder sees the case that was resolved; a changed case is loaded again with overrides, or built from
``thawed(case.data)``. Its tables of fixed keys are also typed: ``case.time.end``, ``case.sph.spacing``
are fields of frozen dataclasses generated from their specs (``typed_table``; the specs are the case
schema's, registered by skelsph.case in ``TABLE_SPECS``).
"""

from __future__ import annotations

import hashlib
import json
import math
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass, make_dataclass
from functools import lru_cache
from pathlib import Path
from typing import Any

from reference.params import REQUIRED, Param


class CaseError(ValueError):
    """A case file (or override) holds a value skelsph refuses. ``str()`` is one line naming
    the file, the key and the value."""

    def __init__(self, file: str, key: str, value: Any, reason: str):
        self.file, self.key, self.value, self.reason = str(file), key, value, reason
        super().__init__(f"{self.file}: key '{key}' = {value!r}: {reason}")


def _is_number(v):
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def coerce(file: str, key: str, value: Any, p: Param, dim: int | None) -> Any:
    """Type-check and convert ``value`` for ``p``; raise CaseError naming file, key and value."""
    def bad(reason):
        raise CaseError(file, key, value, reason)

    def finite_float(v):
        if not _is_number(v):
            bad(f"expected a number, got {type(v).__name__}")
        v = float(v)
        if math.isnan(v) or (math.isinf(v) and not (p.kind == "float" and p.default == math.inf)):
            bad("must be a finite number")
        return v

    k = p.kind
    if k == "float":
        out = finite_float(value)
    elif k == "int":
        if isinstance(value, bool) or not isinstance(value, int):
            bad(f"expected an integer, got {type(value).__name__}")
        out = int(value)
    elif k == "bool":
        if not isinstance(value, bool):
            bad(f"expected true or false, got {type(value).__name__}")
        out = value
    elif k == "str":
        if not isinstance(value, str):
            bad(f"expected a string, got {type(value).__name__}")
        if p.choices is not None and value not in p.choices:
            bad(f"must be one of {', '.join(map(str, p.choices))}")
        out = value
    elif k in ("vector", "floats"):
        if not isinstance(value, list):
            bad(f"expected a list of numbers, got {type(value).__name__}")
        if k == "vector" and dim is not None and len(value) != dim:
            bad(f"expected {dim} components (the case dimension), got {len(value)}")
        out = [finite_float(v) for v in value]
    elif k in ("strs", "bools"):
        want = str if k == "strs" else bool
        if not isinstance(value, list) or not all(isinstance(v, want) for v in value):
            bad(f"expected a list of {'strings' if want is str else 'booleans'}")
        if p.choices is not None:
            for v in value:
                if v not in p.choices:
                    bad(f"entry {v!r} must be one of {', '.join(map(str, p.choices))}")
        out = list(value)
    elif k == "table":
        if not isinstance(value, dict):
            bad(f"expected a table, got {type(value).__name__}")
        out = value
    elif k == "tables":
        if not isinstance(value, list) or not all(isinstance(v, dict) for v in value):
            bad("expected an array of tables")
        out = value
    else:  # pragma: no cover - programming error
        raise AssertionError(k)
    if p.check is not None:
        reason = p.check(out)
        if reason:
            bad(reason)
    return out


def resolve_table(file: str, prefix: str, table: Any, spec: dict[str, Param], dim: int | None) -> dict:
    """Check a table against ``spec``: unknown keys and missing required keys are refused, defaults
    are filled in. Returns a new dict of coerced values."""
    if not isinstance(table, dict):
        raise CaseError(file, prefix, table, "expected a table")
    for key in table:
        if key not in spec:
            known = ", ".join(sorted(spec)) or "none"
            raise CaseError(file, f"{prefix}.{key}" if prefix else key, table[key], f"unknown key (known keys: {known})")
    out = {}
    for key, p in spec.items():
        full = f"{prefix}.{key}" if prefix else key
        if key in table:
            out[key] = coerce(file, full, table[key], p, dim)
        elif p.default is REQUIRED:
            raise CaseError(file, full, "<missing>", "required key is missing")
        else:
            out[key] = p.default
    return out


def _read_only(self, *args, **kwargs):
    raise TypeError("a resolved case is read-only: load it again with overrides (skelsph.case.load_case), "
                    "or build a Case from skelsph.schema.thawed(case.data)")


class FrozenTable(dict):
    """A resolved table: a dict that refuses changes (a copy, ``dict(t)`` or ``copy.deepcopy``, is plain)."""

    __setitem__ = __delitem__ = __ior__ = clear = pop = popitem = setdefault = update = _read_only

    def __deepcopy__(self, memo):
        return thawed(self)

    def __reduce__(self):
        return frozen, (thawed(self),)


class FrozenList(list):
    """A resolved list (effects, blocks, points): a list that refuses changes."""

    __setitem__ = __delitem__ = __iadd__ = __imul__ = append = extend = insert = pop = remove = clear = sort = \
        reverse = _read_only

    def __deepcopy__(self, memo):
        return thawed(self)

    def __reduce__(self):
        return frozen, (thawed(self),)


def frozen(value):
    """``value`` with every dict and list in it read-only (FrozenTable, FrozenList)."""
    if isinstance(value, dict):
        return value if type(value) is FrozenTable else FrozenTable({k: frozen(v) for k, v in value.items()})
    if isinstance(value, list):
        return value if type(value) is FrozenList else FrozenList(frozen(v) for v in value)
    return value


def thawed(value):
    """A plain, changeable deep copy of ``value`` (dicts and lists, frozen or not)."""
    if isinstance(value, dict):
        return {k: thawed(v) for k, v in value.items()}
    if isinstance(value, list):
        return [thawed(v) for v in value]
    return value


TABLE_SPECS: dict[str, dict[str, Param]] = {}  # the case tables of fixed keys, by name (skelsph.case fills it)
_KIND_TYPES = {"float": float, "int": int, "bool": bool, "str": str, "vector": list, "floats": list, "strs": list,
               "bools": list, "table": Mapping, "tables": list}


@lru_cache(maxsize=None)
def _table_class(name: str, fields: tuple[tuple[str, str], ...]) -> type:
    title = "".join(part.title() for part in name.split("_"))
    return make_dataclass(f"{title}Table", [(key, _KIND_TYPES.get(kind, Any)) for key, kind in fields], frozen=True)


def typed_table(name: str, spec: dict[str, Param], values: Mapping):
    """The resolved table ``values`` as a frozen dataclass generated from ``spec``: one field per key the
    table holds (a case may drop one of its base's), annotated with its kind's Python type (a list or
    table field holds the case's frozen value)."""
    kinds = tuple((key, spec[key].kind if key in spec else "") for key in values)
    return _table_class(name, kinds)(**values)


@dataclass(frozen=True)
class Case:
    """A resolved case: every key present, defaults filled, values checked; read-only (module doc)."""

    name: str
    file: str
    tier: str | None
    data: dict  # the resolved tables (what case.toml in a run directory holds), frozen

    def __post_init__(self):
        object.__setattr__(self, "data", frozen(self.data))

    def __getattr__(self, name: str):
        """A table of fixed keys, typed (``typed_table``): ``case.time.end``, ``case.pressure_solver.type``."""
        spec = TABLE_SPECS.get(name)
        table = self.data.get(name) if spec is not None else None  # ("data" has no spec: no recursion)
        if table is None:
            raise AttributeError(f"{type(self).__name__} has no attribute or typed table {name!r}")
        return typed_table(name, spec, table)

    @property
    def dim(self) -> int:
        return self.data["case"]["dimension"]

    def __getitem__(self, key):
        return self.data[key]

    def get(self, key, default=None):
        return self.data.get(key, default)

    def __contains__(self, key) -> bool:
        return key in self.data

    @classmethod
    def of_run(cls, run: Path) -> Case:
        """The resolved case a run directory saved (its ``case.toml``), as written: not resolved again."""
        path = Path(run) / "case.toml"
        data = tomllib.loads(path.read_text())
        return cls(name=data["case"]["name"], file=str(path), tier=None, data=data)

    @property
    def spacing(self) -> float:
        """The initial particle spacing dx, m (``sph.spacing``)."""
        return self.data["sph"]["spacing"]

    @property
    def support_radius(self) -> float:
        """The density kernel's support radius, m: ``sph.support_factor`` x dx, computed here only."""
        return self.data["sph"]["support_factor"] * self.data["sph"]["spacing"]

    @property
    def hash(self) -> str:
        """Hash of the resolved case (the tier tables themselves excluded: only their effect counts)."""
        resolved = {k: v for k, v in self.data.items() if k != "tiers"}
        blob = json.dumps(resolved, sort_keys=True, default=str).encode()
        return hashlib.sha256(blob).hexdigest()[:16]

    def effect(self, type_name: str) -> dict | None:
        for e in self.data["effects"]:
            if e["type"] == type_name:
                return e
        return None
