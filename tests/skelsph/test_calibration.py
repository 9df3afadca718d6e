"""Budgets in calibration units: a machine twice as slow (its unit twice as long) meets a budget with twice
the seconds, and the same seconds on the reference machine's unit are judged by the wall-clock target."""

import pytest

from skelsph.studies import calibration as calib


def test_a_budget_is_held_in_units_not_seconds():
    ref = {"unit_seconds": calib.REFERENCE_UNIT_SECONDS}
    slow = {"unit_seconds": 2 * calib.REFERENCE_UNIT_SECONDS}
    target = calib.BUDGET_SECONDS["make report"]
    assert calib.budget_verdict("make report", {"cases": 0.9 * target}, ref)["met"]
    assert not calib.budget_verdict("make report", {"cases": 1.1 * target}, ref)["met"]
    on_slow = calib.budget_verdict("make report", {"cases": 400.0, "page": 1.5 * target}, slow)
    assert on_slow["met"] and on_slow["budget_seconds_here"] == pytest.approx(2 * target)
    assert on_slow["total_units"] == pytest.approx((400.0 + 1.5 * target) / (2 * calib.REFERENCE_UNIT_SECONDS))
    assert on_slow["phases"]["cases"]["units"] == pytest.approx(400.0 / (2 * calib.REFERENCE_UNIT_SECONDS))
    assert "met" in calib.describe(on_slow) and "OVER" in calib.describe(
        calib.budget_verdict("make test", {"tests": 10 * calib.BUDGET_SECONDS["make test"]}, ref))


def test_the_workload_is_timed_without_its_compilation():
    m = calib.measure(repeats=1)
    assert m["unit_seconds"] > 0 and len(m["repeats"]) == 1
    assert m["numba_seconds"] is None or m["unit_seconds"] == pytest.approx(m["numpy_seconds"] + m["numba_seconds"])
