"""Boundary F1 within a tolerance, step agreement with the expert's and the tracker's stages, the tracker's lead."""

import numpy as np
import pytest

from mugil_envs.annotate.score import Counts, format_table, match_boundaries, score_demo


def test_boundaries_match_one_to_one_within_the_tolerance():
    assert match_boundaries([10, 20, 30], [12, 24, 30], tolerance=3) == 2  # 20 vs 24 is 4 steps off
    assert match_boundaries([10, 11], [10], tolerance=3) == 1  # one true boundary matches once
    assert match_boundaries([12, 14], [10, 15], tolerance=3) == 2  # closest pairs first: 14-15, then 12-10
    assert match_boundaries([], [5], tolerance=3) == 0


def test_score_of_a_known_demo():
    true_stage = np.repeat([0, 1, 2, 3], [10, 5, 20, 5])  # ends 9, 14, 34, 39
    fine = ["reach", "grasp", "carry", "place"]
    keyframes = np.array([9, 18, 30, 39])  # 14 -> 18 misses, 34 -> 30 misses by 4 (tolerance 3)
    counts = score_demo(keyframes, fine, true_stage, fine, tolerance=3)
    assert (counts.matched, counts.predicted, counts.true) == (1, 3, 3)
    assert counts.precision == pytest.approx(1 / 3) and counts.f1 == pytest.approx(1 / 3)
    assert counts.agreeing_steps == 40 - 4 - 4 and counts.agreement == pytest.approx(32 / 40)
    assert score_demo(keyframes, fine, true_stage, fine, tolerance=4).matched == 3  # both are 4 steps off


def test_counts_add_up_and_print_as_a_table():
    total = Counts()
    total.add(Counts(matched=3, predicted=3, true=4, agreeing_steps=90, steps=100, demos=1))
    total.add(Counts(matched=1, predicted=2, true=1, agreeing_steps=50, steps=50, demos=1))
    assert (total.precision, total.recall, total.agreement) == (0.8, 0.8, pytest.approx(140 / 150))
    table = format_table({"LIBERO-Object": total})
    assert "| LIBERO-Object | 2 | 5 | 0.800 | 0.800 | 0.800 | 93.3% | — | — |" in table  # no tracker stages
    total.add(Counts(oracle_agreeing_steps=30, oracle_steps=40, lead_steps=9, leads=3))
    assert "| 93.3% | 75.0% | +3.0 |" in format_table({"LIBERO-Object": total})


def test_the_tracker_entering_stages_early_lowers_the_oracle_agreement_by_its_lead():
    true_stage = np.repeat([0, 1, 2, 3], [10, 5, 20, 5])
    fine = ["reach", "grasp", "carry", "place"]
    keyframes = np.array([9, 14, 34, 39])  # the annotation is exact
    tracker = np.repeat([0, 1, 2, 3], [7, 5, 21, 7])  # enters stages 1, 2, 3 at 7, 12, 33: 3, 3, 2 steps early
    counts = score_demo(keyframes, fine, true_stage, fine, tracker_stage=tracker)
    assert counts.agreement == 1.0 and counts.leads == 3 and counts.tracker_lead == pytest.approx(8 / 3)
    assert counts.oracle_agreeing_steps == 40 - 8 and counts.oracle_agreement == pytest.approx(32 / 40)
    late = np.repeat([0, 1, 2], [12, 5, 23])  # later by 2 steps, and never reaches the last stage
    counts = score_demo(keyframes, fine, true_stage, fine, tracker_stage=late)
    assert counts.leads == 2 and counts.tracker_lead == pytest.approx(-2.0)
    with pytest.raises(ValueError, match=r"tracker_stage must have shape \(40,\)"):
        score_demo(keyframes, fine, true_stage, fine, tracker_stage=tracker[:-1])
