"""The fair search: both methods of a figure case get the same budget, a point's score is its worst gate
ratio, a grid is followed one step past its edge by its own spacing, and a finished run is reused only
by code whose physics is byte-identical."""

import math

import pytest

from skelsph.case import load_case
from skelsph.studies import search as S


@pytest.mark.parametrize("figure", list(S.ROWS))
def test_both_methods_get_the_same_budget(figure):
    skeletal, published = S.ROWS[figure]
    budgets = []
    for method, name in (("published", published), ("skeletal", skeletal)):
        grid, stages = S.space(figure, method, load_case(name))
        (_, a), (_, b) = grid
        budgets.append(len(a) * len(b) + len(grid) + sum(len(v) for _, v in stages))  # grid, edges, stages
        start = S.start(figure, method)
        assert all(k in start for k, _ in grid), "every grid axis starts from the start table"
        load_case(name, overrides=start)  # the start is a valid case
    assert budgets[0] == budgets[1] >= 12, budgets


def test_the_score_is_the_worst_gate_ratio_and_a_missing_metric_scores_zero():
    tol = {"iou": {"min": 0.8}, "density_inside_mean": {"max": 1.25}}
    assert S.score({"iou": 0.88, "density_inside_mean": 1.0}, tol) == pytest.approx(1.1)
    assert S.score({"iou": 0.88, "density_inside_mean": 2.5}, tol) == pytest.approx(0.5)
    assert S.score({"iou": 0.88}, tol) == 0.0 and S.score({"iou": math.nan, "density_inside_mean": 1.0}, tol) == 0.0


def test_an_edge_steps_by_the_grids_own_spacing():
    assert S.beyond([0.4, 0.5, 0.6, 0.7], True) == pytest.approx(0.8)  # a level stays in (0, 1)
    assert S.beyond([0.4, 0.5, 0.6, 0.7], False) == pytest.approx(0.3)
    assert S.beyond([2.5, 5.0, 10.0, 20.0, 40.0], True) == pytest.approx(80.0)  # a gain by its ratio
    assert S.beyond([7.5, 15.0, 30.0, 60.0], False) == pytest.approx(3.75)
    assert S.beyond([15.0, 60.0], False) == pytest.approx(3.75)  # a two-value gain axis stays positive
    assert S.beyond([0.5, 0.7], True) == pytest.approx(0.9)


def test_the_physics_version_names_the_physics_trees():
    current = S.physics_version("HEAD")
    assert current is not None and len(current.split()) == len(S.PHYSICS_PATHS)
    assert S.physics_version("HEAD~0") == current and S.physics_version("no-such-commit") is None
