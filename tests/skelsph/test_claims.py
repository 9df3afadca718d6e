"""The claims table's verdicts follow their stated rules, and each can come out either way: synthetic
runs (metrics.json as a run writes it) where the skeleton wins and where the baseline wins."""

import json

import pytest

from skelsph.studies.claims import COUNT_SPACINGS, FIGURE_CASES, WEIGHTING_CASES, claims_table, side_by_side


def _run(path, case, iou, share, particles, setup=1.0, surface=1.0, gate=0.9, placement="skeleton"):
    path.mkdir(parents=True)
    metrics = {"iou": {"value": iou, "tolerance": {"min": gate}}, "control_share": {"value": share, "tolerance": None},
               "part_iou_min": {"value": iou, "tolerance": None}, "iou_later": {"value": iou, "tolerance": None},
               "chamfer_over_dx": {"value": 0.5, "tolerance": None},
               "surface_chamfer_over_dx": {"value": surface, "tolerance": None}}
    (path / "metrics.json").write_text(json.dumps({
        "case": case, "tier": "coarse", "n_fluid": 1000, "wall_seconds": 10.0, "metrics": metrics,
        "effects_info": {"skeletal_control": {"control_particles": particles, "placement": placement,
                                              "setup_seconds_per_keyframe": [setup]}}}))


def _suite(tmp_path, skeleton_wins: bool):
    runs, claims = tmp_path / "runs", tmp_path / "runs" / "claims"
    for c in FIGURE_CASES:
        _run(runs / c, c, 0.95 if skeleton_wins else 0.80, 0.1 if skeleton_wins else 0.6, 30)
        _run(runs / f"{c}_paper", c + "_paper", 0.92 if skeleton_wins else 0.5, 0.1, 30)
        _run(claims / f"volume-{c}", c, 0.9, 0.3, 100 if skeleton_wins else 20, setup=0.001, placement="volume")
    _run(claims / "no_contours-hand_liquid_3d", "hand_liquid_3d", 0.9, 0.1, 20, surface=2.0 if skeleton_wins else 0.5)
    for n, L in enumerate(COUNT_SPACINGS):
        if L != 0.03:
            rising = (0.80 + 0.05 * n) if skeleton_wins else (0.99 - 0.05 * n)
            _run(claims / f"count_{L:g}-sphere_keyframe_2d", "sphere_keyframe_2d", rising, 0.05 * (n + 1), 10 * (n + 1))
    for c in WEIGHTING_CASES:  # the cases themselves run the fitted weighting (0.95 / 0.80 above)
        _run(claims / f"uniform-{c}", c, 0.90 if skeleton_wins else 0.99, 0.1, 30)
    for path, err in ((runs / "hydrostatic_column_2d", 0.001), (claims / "mean_pressure-hydrostatic_column_2d",
                                                                 0.01 if skeleton_wins else 1.0)):
        path.mkdir(parents=True)
        (path / "metrics.json").write_text(json.dumps({"case": "hydrostatic_column_2d", "metrics": {
            "bottom_pressure_error": {"value": err, "tolerance": {"min": None, "max": 0.02}},
            "pressure_l1": {"value": err / 2, "tolerance": {"min": None, "max": 0.01}}}}))
    return runs, claims


@pytest.mark.parametrize("skeleton_wins", [True, False])
def test_every_claim_can_hold_and_can_fail(tmp_path, skeleton_wins):
    runs, claims = _suite(tmp_path, skeleton_wins)
    rows = {r["claim"].split(" (")[0]: r["verdict"] for r in claims_table(runs, claims)}
    assert len(rows) == 7, rows
    if skeleton_wins:
        assert rows["control costs little"] == "holds"
        assert rows["skeletal particles need fewer resources than control particles sampled through the volume"] == "holds"
        assert rows["contour particles give the liquid a plausible surface"] == "holds"
        assert rows["the published method"] == "holds"
        assert rows["assigning the fit's weights to the skeletal particles"] == "holds"
        assert rows["Müller's mean-pressure force"] == "holds"
    else:
        assert rows["control costs little"] == "does not hold"  # share 0.6 > 0.5
        assert rows["skeletal particles need fewer resources than control particles sampled through the volume"] == "does not hold"
        assert rows["contour particles give the liquid a plausible surface"] == "does not hold"
        assert rows["the published method"] == "does not hold"
        assert rows["assigning the fit's weights to the skeletal particles"] == "does not hold"
        assert rows["Müller's mean-pressure force"] == "does not hold"  # bottom pressure 100 % off
    assert len(side_by_side(runs, claims)) == len(FIGURE_CASES)


def test_missing_runs_leave_a_claim_out_rather_than_judge_it(tmp_path):
    runs, claims = _suite(tmp_path, True)
    import shutil

    shutil.rmtree(claims / "no_contours-hand_liquid_3d")
    rows = [r["claim"] for r in claims_table(runs, claims)]
    assert not any("contour" in r for r in rows) and len(rows) == 6
