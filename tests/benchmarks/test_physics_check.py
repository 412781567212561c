"""Validating a physics mode by outcomes: per-task intervals and paired flips (``benchmarks.perf.physics_check``)."""

from __future__ import annotations

import dataclasses

import pytest
from run_builders import study_run

from benchmarks.perf.physics_check import compare
from benchmarks.results import EpisodeRecord


def _episodes(successes: list[int], n: int = 50) -> list[EpisodeRecord]:
    return [
        EpisodeRecord(
            suite="LIBERO-Object",
            task_id=t,
            task_name=f"t{t}",
            episode=e,
            init_state=e,
            seed=e,
            success=e < k,
            steps=100,
            num_stages=2,
            stages_reached=[True, e < k],
            furthest_stage=2,
            stage_first_step=[0, 5],
            premise_ok=True,
            host="test",
            wall_s=1.0,
        )
        for t, k in enumerate(successes)
        for e in range(n)
    ]


def test_a_task_whose_rate_leaves_the_reference_interval_is_flagged_and_flips_are_counted():
    reference = study_run("exact", "scripted", _episodes([50, 40, 45]), {})
    lean = _episodes([50, 20, 45])
    lean = [
        dataclasses.replace(e, success=not e.success) if (e.task_id, e.episode) in ((2, 0), (2, 49)) else e
        for e in lean
    ]  # fmt: skip  (task 2: two outcomes swapped, the rate unchanged)
    rows, inside, total = compare(reference, study_run("lean", "scripted", lean, {}))
    assert (inside, total) == (2, 3)
    assert [r[4] for r in rows] == ["yes", "**no**", "yes"] and [r[5] for r in rows] == ["0", "20", "2"]
    assert rows[1][2].startswith("40/50 [") and rows[1][3].startswith("20/50 [")
    other = study_run("x", "scripted", [dataclasses.replace(e, suite="LIBERO-Goal") for e in _episodes([1])], {})
    with pytest.raises(ValueError, match="share no task"):
        compare(reference, other)


def test_candidates_split_by_suite_are_compared_as_one_run():
    goal = [dataclasses.replace(e, suite="LIBERO-Goal") for e in _episodes([30, 50])]
    reference = study_run("exact", "scripted", _episodes([50, 40]) + goal, {})
    whole = compare(reference, study_run("lean", "scripted", _episodes([50, 41]) + goal, {}))
    split = compare(
        reference,
        study_run("lean-object", "scripted", _episodes([50, 41]), {}),
        study_run("lean-goal", "scripted", goal, {}),
    )
    assert split == whole and whole[1:] == (4, 4)
    assert [r[:2] for r in split[0]] == [
        ["LIBERO-Goal", "0"],
        ["LIBERO-Goal", "1"],
        ["LIBERO-Object", "0"],
        ["LIBERO-Object", "1"],
    ]


def test_the_suite_summary_gives_both_pooled_rates_and_the_difference_with_its_interval():
    from benchmarks.perf.physics_check import suite_summary

    reference = study_run("exact", "mdt", _episodes([20, 20], n=20), {})
    same = suite_summary(reference, study_run("lean", "mdt", _episodes([20, 20], n=20), {}))
    assert same == [["LIBERO-Object", same[0][1], same[0][1], "+0.0 [+0.0, +0.0]"]]
    assert same[0][1].startswith("40/40 = 100.0% [")
    reference = study_run("exact", "mdt", _episodes([20] * 4, n=20), {})
    ((_, ref, cand, diff),) = suite_summary(reference, study_run("lean", "mdt", _episodes([10] * 4, n=20), {}))
    assert ref.startswith("80/80") and cand.startswith("40/80 = 50.0% [")
    value, lo, hi = (float(x) for x in diff.replace("[", "").replace("]", "").replace(",", "").split())
    assert value == -50.0 and lo < value < hi < 0
