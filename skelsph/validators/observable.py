"""Validator: metrics a case file writes without code, from the pure observables of reference.observables.

    [validation]
    type = "observables"
    [[validation.measures]]
    metric = "late_speed"            # the metric's name (its gate goes in [validation.tolerances])
    observable = "max_speed"         # a function of reference.observables taking the state
    reduce = "max"                   # over the observations: max | min | mean | last | first
    from_time = 0.5                  # only observations at t >= from_time (s)
    scale = 1.0                      # the metric is the reduced value / scale
    unit = "m/s"                     # optional: the metric's unit and meaning, for metrics.json
    meaning = "largest particle speed after 0.5 s"

Observables that need more than the state (``front_position``, ``column_height`` ...) take their extra
arguments from ``arguments = { axis = 0, ... }``. A user adds a metric this way without editing the
package; a validator class of one's own registers through an entry point or ``type = "module:Class"``
(skelsph.validators.base).
"""

from __future__ import annotations

import inspect
import math

import numpy as np

from reference import observables
from reference.params import Param
from skelsph.schema import CaseError

from .base import Validator, register

REDUCTIONS = {"max": np.max, "min": np.min, "mean": np.mean, "last": lambda v: v[-1], "first": lambda v: v[0]}
OBSERVABLES = {name: fn for name, fn in vars(observables).items()
               if inspect.isfunction(fn) and fn.__module__ == observables.__name__ and not name.startswith("_")}
MEASURE = {
    "metric": Param("str", doc="metric name"),
    "observable": Param("str", doc="function of reference.observables", choices=tuple(sorted(OBSERVABLES))),
    "reduce": Param("str", "max", doc="over the observations", choices=tuple(REDUCTIONS)),
    "from_time": Param("float", 0.0, "s", "observations before this are ignored"),
    "scale": Param("float", 1.0, doc="metric = reduced value / scale"),
    "arguments": Param("table", {}, doc="extra keyword arguments of the observable"),
    "unit": Param("str", "", doc="the metric's unit (after the scale), written to metrics.json"),
    "meaning": Param("str", "", doc="the metric's meaning in words, written to metrics.json"),
}


@register
class ObservableMetrics(Validator):
    """Metrics from observables, reductions and scales written in the case file."""

    name = "observables"
    parameters = {"measures": Param("tables", doc="[[validation.measures]]: metric, observable, reduce, from_time, scale, unit, meaning")}
    metrics = ()  # the case's own: every measures[].metric

    @classmethod
    def metric_names(cls, params):
        return tuple(m.get("metric") for m in params["measures"] if isinstance(m, dict))

    def __init__(self, params, case):
        from skelsph.schema import resolve_table

        super().__init__(params, case)
        self.measures = [resolve_table(case.file, f"validation.measures[{k}]", m, MEASURE, case.dim)
                         for k, m in enumerate(params["measures"])]
        if not self.measures:
            raise CaseError(case.file, "validation.measures", [], "give at least one [[validation.measures]]")

    def describe(self, metric):
        """The unit and meaning the case file gives a measure, else the glossaries'."""
        m = next((m for m in self.measures if m["metric"] == metric), None)
        if m is not None and (m["unit"] or m["meaning"]):
            return m["unit"], m["meaning"] or f"{m['reduce']} of {m['observable']} / {m['scale']:g}"
        return super().describe(metric)

    def observe(self, sim):
        out = {"t": sim.state.time}
        for m in self.measures:
            value = OBSERVABLES[m["observable"]](sim.state, **m["arguments"])
            out[m["metric"]] = float(np.asarray(value).sum()) if np.ndim(value) else float(value)
        return out

    def evaluate(self, sim, history, companions):
        out = {}
        for m in self.measures:
            values = np.array([h[m["metric"]] for h in history if h["t"] >= m["from_time"] - 1e-12])
            out[m["metric"]] = float(REDUCTIONS[m["reduce"]](values)) / m["scale"] if len(values) else math.nan
        return out
