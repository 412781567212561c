"""Stage plans, instructions and stage-wise counting (no simulator)."""

import json
from pathlib import Path

import pytest

from mugil_envs.tasks.export import EVAL_SUITES, export
from mugil_envs.tasks.stages import count_stage_reaches, plan_for
from mugil_envs.tasks.suites import get_task, suite_tasks

SNAPSHOT = Path(__file__).with_name("snapshots") / "stage_plans.json"


def test_all_40_plans_match_the_reviewed_snapshot():
    # Regenerate after a reviewed change: python -m mugil_envs.tasks --suite eval --format json > <SNAPSHOT>
    assert export(EVAL_SUITES) == json.loads(SNAPSHOT.read_text())


@pytest.mark.parametrize("suite", ["LIBERO-90"])
def test_every_libero_90_task_gets_a_plan(suite):
    for task in suite_tasks(suite):
        plan = plan_for(task)
        assert plan.num_stages >= 2 and all(s.fine for s in plan.stages)


def test_conjuncts_follow_the_instruction_order_and_rules():
    kinds = lambda suite, i: [s.kind for s in plan_for(get_task(suite, i)).stages]  # noqa: E731
    assert kinds("LIBERO-10", 2)[:2] == ["reach_knob", "turn_on"]  # "turn on the stove and put the moka pot on it"
    assert kinds("LIBERO-10", 3)[-2:] == ["reach_handle", "close"]  # BDDL lists Close first; the instruction last
    assert kinds("LIBERO-Goal", 5) == ["reach", "push"]  # a push, not a pick
    assert kinds("LIBERO-Goal", 3)[:2] == ["reach_handle", "open"]  # the drawer starts closed
    assert plan_for(get_task("LIBERO-10", 8)).keep == (("turnon", "flat_stove_1"),)
    assert "turn_on" not in kinds("LIBERO-10", 8)


def test_instructions_use_plain_names_and_the_three_modes():
    plan = plan_for(get_task("LIBERO-Spatial", 0))
    fines = [s.fine for s in plan.stages]
    assert fines == [
        "move the gripper towards the black bowl",
        "close the gripper to pick up the black bowl",
        "move the black bowl above the plate",
        "open the gripper to place the black bowl on the plate",
    ]
    assert all(
        "akita" not in f and "_" not in f
        for t in suite_tasks("LIBERO-10")
        for f in (s.fine for s in plan_for(t).stages)
    )
    second = plan.instruction(1)
    assert second["coarse"] == get_task("LIBERO-Spatial", 0).language
    assert second["both"] == f"{second['coarse']}. {second['fine']}"
    assert second["non_semantic"] == "Task 1. Step 2"
    assert plan.instruction(99)["fine"] == fines[-1]  # done: the last instruction stays in force
    assert [s.fine for s in plan_for(get_task("LIBERO-10", 4)).stages][2] == "move the white mug above the left plate"


def test_stage_wise_counts_ordered_and_unordered():
    records = [
        {"stages_reached": [True, True, False, False], "furthest_stage": 2},
        {"stages_reached": [True, False, True, False], "furthest_stage": 1},  # stage 2 flag out of order
        {"stages_reached": [True, True, True, True], "furthest_stage": 4},
        {"stages_reached": [False, False, False, False], "furthest_stage": 0},
    ]
    counts = count_stage_reaches(records, num_stages=4)
    assert counts == {"ordered": [3, 2, 1, 1], "unordered": [3, 2, 2, 1]}


def test_stage_counts_reject_records_of_another_task():
    with pytest.raises(ValueError, match="expected 4 flags"):
        count_stage_reaches([{"stages_reached": [True, False], "furthest_stage": 1}], num_stages=4)
