"""Fault injection: each plausible bug in skelsph.studies.faults.FAULTS (wrong integrator, wrong gravity,
a truncated wall, free-slip walls, wrong viscosity, halved surface tension, doubled artificial viscosity,
control without its shape force) makes its case FAIL its gates, and a metric it was written for is among those that fail."""

import pytest

from skelsph.studies.faults import FAULTS, run_fault


@pytest.mark.slow
@pytest.mark.parametrize("fault", FAULTS, ids=[f.name for f in FAULTS])
def test_the_gates_catch_the_fault(fault, tmp_path):
    r = run_fault(fault, str(tmp_path))
    assert r["caught"], f"{fault.name} passed every gate of {fault.case}: {r}"
    assert r["caught_by"], f"{fault.name} failed {r['failed_metrics']}, none of {fault.caught_by}"
