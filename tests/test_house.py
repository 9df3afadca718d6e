"""The house rules of the code a newcomer reads first (issue: the house, readable inside), checked on the
sources: no function in ``skelsph/`` or ``reference/`` over 60 lines, no compiled loop in ``variants/``
over ten parameters (the neighbour search's internal scan loops excepted, named below), no module
importing another's private names, no object's attributes copied or probed wholesale through
``__dict__`` (one place may: a step context adopting a quantity, named below), and a resolved case that
refuses changes."""

from __future__ import annotations

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
MAX_LINES = 60
MAX_KERNEL_PARAMETERS = 10
# the cell-list scan of variants/numba/neighbours.py: its loops carry the grid, the skin and the output
# buffers through several levels of helpers. Packed into tuples they run slower (a tuple of arrays built in
# the parallel loop counts its references once per particle), so they stay flat; the rest calls the search
# through PairLists (its args / half_args tuples)
SEARCH_INTERNALS = {"_visit", "_scan", "_visit_buffer", "_search"}
DICT_ALLOWED = {("reference/context.py", "adopt")}  # StepContext.adopt: a lazily built quantity, set once


def _functions(folder: str):
    for path in sorted((ROOT / folder).rglob("*.py")):
        tree = ast.parse(path.read_text())
        for node in ast.walk(tree):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                yield path.relative_to(ROOT), node


def _compiled(node) -> bool:
    names = {d.id if isinstance(d, ast.Name) else getattr(d, "attr", "") for d in node.decorator_list}
    return bool(names & {"njit", "njit_parallel", "njit_inline"})


def test_no_function_in_the_suite_or_the_reference_is_over_60_lines():
    long = [f"{path}:{node.lineno} {node.name} ({node.end_lineno - node.lineno + 1} lines)"
            for folder in ("skelsph", "reference") for path, node in _functions(folder)
            if node.end_lineno - node.lineno + 1 > MAX_LINES]
    assert not long, long


def test_no_compiled_loop_takes_more_than_ten_parameters():
    wide = [f"{path}:{node.lineno} {node.name} ({len(node.args.args)} parameters)"
            for path, node in _functions("variants")
            if _compiled(node) and node.name not in SEARCH_INTERNALS and len(node.args.args) > MAX_KERNEL_PARAMETERS]
    assert not wide, wide


def test_no_module_imports_another_modules_private_names():
    private = []
    for folder in ("skelsph", "reference", "variants"):
        for path in sorted((ROOT / folder).rglob("*.py")):
            for node in ast.walk(ast.parse(path.read_text())):
                if isinstance(node, ast.ImportFrom):
                    private += [f"{path.relative_to(ROOT)}: {node.module}.{a.name}" for a in node.names
                                if a.name.startswith("_") and not a.name.startswith("__")]
    assert not private, private


def test_no_object_is_copied_or_probed_through_its_dict():
    found = []
    for folder in ("skelsph", "reference", "variants"):
        for path, node in _functions(folder):
            uses = [n for n in ast.walk(node) if isinstance(n, ast.Attribute) and n.attr == "__dict__"]
            if uses and (str(path), node.name) not in DICT_ALLOWED:
                found.append(f"{path}:{uses[0].lineno} {node.name}")
    assert not found, found


def test_a_resolved_case_refuses_changes_and_thaws_into_a_copy():
    import copy

    import pytest

    from skelsph.case import load_case
    from skelsph.schema import thawed

    case = load_case("dam_break_2d")
    for change in (lambda: case["sph"].update(spacing=1.0), lambda: case["effects"].append({}),
                   lambda: case.data.pop("time"), lambda: setattr(case, "tier", "fine")):
        with pytest.raises((TypeError, AttributeError)):
            change()
    copied = thawed(case.data)
    copied["sph"]["spacing"] = 1.0
    assert case.spacing != 1.0 and copy.deepcopy(case.data) == case.data
    # its tables of fixed keys are typed too: frozen dataclasses generated from the schema
    assert case.time.end == case["time"]["end"] and case.sph.spacing == case.spacing
    assert type(case.time).__name__ == "TimeTable" and case.pressure_solver.type == "weakly_compressible"
    for change in (lambda: setattr(case.time, "end", 1.0), lambda: case.no_such_table):
        with pytest.raises(AttributeError):
            change()
