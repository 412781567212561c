"""The frozen task table: complete, consistent, and still LIBERO's."""

import json

import pytest

from mugil_envs.tasks.suites import SUITE_MAX_STEPS, SUITES, TABLE_PATH, build_table_from_libero, get_task, suite_tasks


def test_every_suite_has_its_tasks_in_order():
    sizes = {suite: len(suite_tasks(suite)) for suite in SUITES}
    assert sizes == {"LIBERO-Goal": 10, "LIBERO-Object": 10, "LIBERO-Spatial": 10, "LIBERO-10": 10, "LIBERO-90": 90}
    for suite in SUITES:
        tasks = suite_tasks(suite)
        assert [t.index for t in tasks] == list(range(len(tasks)))
        assert all(t.max_episode_steps == SUITE_MAX_STEPS[suite] for t in tasks)
        assert all(t.language and t.bddl_file.endswith(".bddl") and t.num_init_states == 50 for t in tasks)


def test_coarse_language_is_libero_task_language_not_bddl():
    task = get_task("LIBERO-Spatial", 0)
    assert task.language == "pick up the black bowl between the plate and the ramekin and place it on the plate"
    assert "akita" in task.bddl_language and "akita" not in task.language


def test_table_matches_installed_libero():
    assert json.loads(TABLE_PATH.read_text()) == build_table_from_libero()


@pytest.mark.parametrize(
    ("suite", "task_id", "match"),
    [
        ("LIBERO-11", 0, "unknown suite 'LIBERO-11'"),
        ("LIBERO-10", 10, r"task_id must be an int in \[0, 10\)"),
        ("LIBERO-10", -1, r"got -1"),
        ("LIBERO-10", 1.0, r"got 1.0"),
        ("LIBERO-10", True, r"got True"),
    ],
)
def test_bad_suite_or_task_id_is_a_clear_error(suite, task_id, match):
    with pytest.raises(ValueError, match=match):
        get_task(suite, task_id)
