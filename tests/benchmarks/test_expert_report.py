"""The expert's report: what it sets apart and how it judges the targets.

Set apart: failed premises, unstable simulations, tasks out of reach.
"""

from benchmarks.expert_report import OUT_OF_REACH, report
from benchmarks.results import EpisodeRecord
from mugil_envs.tasks.suites import EVAL_SUITES


def _episode(
    suite: str, task: int, k: int, success: bool, premise_ok: bool | None = True, sim_stable: bool | None = None
) -> EpisodeRecord:
    return EpisodeRecord(
        suite=suite,
        task_id=task,
        task_name=f"t{task}",
        episode=k,
        init_state=k,
        seed=k,
        success=success,
        steps=10,
        num_stages=1,
        stages_reached=[success],
        furthest_stage=int(success),
        stage_first_step=[3 if success else None],
        premise_ok=premise_ok,
        host="test",
        wall_s=1.0,
        sim_stable=sim_stable,
    )


def _line(text: str, suite: str) -> list[str]:
    line = next(ln for ln in text.splitlines() if ln.startswith(f"| {suite} |"))
    return [c.strip() for c in line.strip("|").split("|")]


def test_failed_premises_unstable_simulations_and_out_of_reach_tasks_are_set_apart_not_counted():
    assert ("LIBERO-10-object", 0) in OUT_OF_REACH
    eps = [_episode("LIBERO-10-object", 0, k, False) for k in range(10)]  # out of reach
    eps += [_episode("LIBERO-10-object", 1, k, k < 9, premise_ok=k != 9) for k in range(10)]  # one premise fails
    eps += [_episode("LIBERO-10-object", 2, k, k < 8, sim_stable=k < 8) for k in range(10)]  # MuJoCo reset two
    line = _line(report(eps), "LIBERO-10-object")
    assert line[1:5] == ["30", "1", "2", "10"]
    assert line[5].startswith("100.0 [") and line[5].endswith("n=17")
    assert line[6:] == ["≥ 90% of the solvable", "yes"]


def test_a_variant_below_90_percent_misses_its_target_and_an_untargeted_one_has_none():
    eps = [_episode("LIBERO-Goal-swap", t, k, k < 8) for t in range(2) for k in range(10)]
    eps += [_episode("LIBERO-Goal-with_mug", 0, k, False) for k in range(5)]
    text = report(eps)
    assert _line(text, "LIBERO-Goal-swap")[3] == "—"  # no episode records sim_stable: the count is unknown, not 0
    assert _line(text, "LIBERO-Goal-swap")[5:] == ["80.0 [58.4, 91.9] n=20", "≥ 90% of the solvable", "no"]
    assert _line(text, "LIBERO-Goal-with_mug")[6:] == ["—", "—"]


def test_base_tasks_below_45_of_50_are_named_and_the_average_counts_every_episode():
    eps = []
    for suite in EVAL_SUITES:
        for task in range(2):
            wins = 44 if (suite, task) == ("LIBERO-Goal", 1) else 50
            eps += [_episode(suite, task, k, k < wins, premise_ok=k != 0) for k in range(50)]
    text = report(eps)
    assert _line(text, "LIBERO-Goal")[6:] == ["every task ≥ 45/50", "no: 1 task below"]
    assert _line(text, "LIBERO-Object")[7] == "yes"
    assert "Base tasks below 45/50: LIBERO-Goal task 1: 44/50." in text
    assert "Base suites, every episode: 98.5 [" in text  # 394 of 400 and "n=400 (target ≥ 96.6%: met)" in text


def test_counted_failures_name_the_stage_where_they_stop():
    from benchmarks.expert_report import failures
    from mugil_envs.tasks.stages import plan_for
    from mugil_envs.tasks.suites import get_task

    stages = plan_for(get_task("LIBERO-Goal", 8)).stages
    eps = [_episode("LIBERO-Goal", 8, k, False) for k in range(3)]  # furthest_stage 0: the first stage
    eps += [_episode("LIBERO-Goal", 8, 3, True), _episode("LIBERO-Goal", 8, 4, False, premise_ok=False)]
    eps += [_episode("LIBERO-10-object", 0, 0, False)]  # out of reach: not counted
    table = failures(eps)
    assert _line(table, "LIBERO-Goal")[1:] == ["8", "3", f"{stages[0].kind} {stages[0].obj}: 3"]
    assert "LIBERO-10-object" not in table
