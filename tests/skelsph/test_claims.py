"""The claims table's verdicts follow their stated rules, and each can come out either way: synthetic
runs (metrics.json as a run writes it) where the paper's method wins and where the baseline wins, with
and without the repeats' spread."""

import json

import pytest

from skelsph.studies.claims import COUNT_SPACINGS, FIGURE_CASES, claims_table, side_by_side
from skelsph.studies.search import ROWS


def _run(path, case, iou, share, particles, setup=1.0, surface=1.0, gate=0.9, placement="skeleton", failed=()):
    path.mkdir(parents=True)
    metrics = {"iou": {"value": iou, "tolerance": {"min": gate}, "passed": "iou" not in failed},
               "control_share": {"value": share, "tolerance": None},
               "part_iou_min": {"value": iou, "tolerance": None}, "iou_later": {"value": iou, "tolerance": None},
               "chamfer_over_dx": {"value": 0.5, "tolerance": None},
               "surface_chamfer_over_dx": {"value": surface, "tolerance": None}}
    (path / "metrics.json").write_text(json.dumps({
        "case": case, "tier": "coarse", "n_fluid": 1000, "wall_seconds": 10.0, "metrics": metrics,
        "effects_info": {"skeletal_control": {"control_particles": particles, "placement": placement,
                                              "setup_seconds_per_keyframe": [setup]}}}))


def _suite(tmp_path, paper_wins: bool, spread: float = 0.0):
    runs, claims = tmp_path / "runs", tmp_path / "runs" / "claims"
    for c in FIGURE_CASES:
        skeletal, paper = ROWS[c]
        _run(runs / skeletal, skeletal, 0.95 if paper_wins else 0.80, 0.1, 30, failed=() if paper_wins else ("iou",))
        _run(runs / paper, paper, 0.95 if paper_wins else 0.5, 0.1 if paper_wins else 0.6, 30)
        _run(claims / f"df-{c}", skeletal, 0.97, 0.1, 30)
        _run(claims / f"volume-{c}", paper, 0.9, 0.3, 31, setup=0.001, placement="volume")
        _run(claims / f"uniform-{paper}", paper, 0.90 if paper_wins else 0.99, 0.1, 30)
    _run(claims / "no_contours-hand_liquid_3d_paper", "hand_liquid_3d_paper", 0.9, 0.1, 20,
         surface=2.0 if paper_wins else 0.5)
    for n, L in enumerate(sorted(COUNT_SPACINGS, reverse=True)):  # more particles at the smaller spacing
        rising = (0.80 + 0.05 * n) if paper_wins else (0.99 - 0.05 * n)
        share = 0.05 * (n + 1) if paper_wins else 0.05 * (3 - n)  # control time rising with the count, or falling
        _run(claims / f"count_{L:g}-sphere_keyframe_2d_paper", "sphere_keyframe_2d_paper", rising, share, 10 * (n + 1))
    for path, err in ((runs / "hydrostatic_column_2d", 0.001), (claims / "mean_pressure-hydrostatic_column_2d",
                                                                 0.01 if paper_wins else 1.0)):
        path.mkdir(parents=True)
        (path / "metrics.json").write_text(json.dumps({"case": "hydrostatic_column_2d", "metrics": {
            "bottom_pressure_error": {"value": err, "tolerance": {"min": None, "max": 0.02}},
            "pressure_l1": {"value": err / 2, "tolerance": {"min": None, "max": 0.01}}}}))
    search = tmp_path / "search"
    search.mkdir()
    for c in FIGURE_CASES:  # the repeats' IoU ranges around each row's value
        rows = {m: {"iou_range": [v - spread, v + spread]} for m, v in
                (("published", 0.95 if paper_wins else 0.5), ("volume_sampling", 0.9))}
        (search / f"{c}-repeats.json").write_text(json.dumps({"case": c, "rows": rows}))
    return runs, claims, search


@pytest.mark.parametrize("paper_wins", [True, False])
def test_every_claim_can_hold_and_can_fail(tmp_path, paper_wins):
    runs, claims, search = _suite(tmp_path, paper_wins)
    rows = {r["claim"].split(" (")[0]: r["verdict"] for r in claims_table(runs, claims, search)}
    assert len(rows) == 8, rows
    want = "holds" if paper_wins else "does not hold"
    for claim in ("control costs little", "skeletal particles need fewer resources than control particles sampled "
                  "through the volume", "contour particles give the liquid a plausible surface", "the published method",
                  "assigning the fit's weights to the skeletal particles", "the skeleton and its fit alone carry the shapes",
                  "Müller's mean-pressure force", "the number of skeletal particles trades resolution for cost"):
        assert rows[claim] == want, claim
    table = side_by_side(runs, claims, search)
    assert len(table) == len(FIGURE_CASES)
    assert all(set(r) >= {"published", "skeletal", "distance_field", "volume_sampling"} for r in table)


def test_a_lead_inside_the_repeats_spread_is_no_lead(tmp_path):
    """The published rows beat the baseline by 0.05 IoU: a verdict when the repeats spread 0.01, none when
    they spread 0.03 (a range 0.06 wide), and the lowest repeat decides whether a gate is reached."""
    runs, claims, search = _suite(tmp_path, True, spread=0.01)
    rows = {r["claim"].split(" (")[0]: r["verdict"] for r in claims_table(runs, claims, search)}
    assert rows["skeletal particles need fewer resources than control particles sampled through the volume"] == "holds"
    assert rows["the published method"] == "holds"  # lowest repeat 0.94 >= 0.9
    runs, claims, search = _suite(tmp_path / "wide", True, spread=0.03)
    rows = {r["claim"].split(" (")[0]: r["verdict"] for r in claims_table(runs, claims, search)}
    assert rows["skeletal particles need fewer resources than control particles sampled through the volume"] == \
        "does not hold"


def test_missing_runs_leave_a_claim_out_rather_than_judge_it(tmp_path):
    runs, claims, search = _suite(tmp_path, True)
    import shutil

    shutil.rmtree(claims / "no_contours-hand_liquid_3d_paper")
    rows = [r["claim"] for r in claims_table(runs, claims, search)]
    assert not any("contour" in r for r in rows) and len(rows) == 7
