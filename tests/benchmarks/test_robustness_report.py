"""The leaderboard's robustness section: base vs perturbed per row, the drop with its interval, overlaid curves."""

from __future__ import annotations

import pytest
from run_builders import study_run

from benchmarks import leaderboard as lb
from benchmarks.results import EpisodeRecord, RunResult
from benchmarks.robustness_report import variants_measured
from mugil_envs.tasks.stages import plan_for
from mugil_envs.tasks.suites import get_task


def _episodes(suite: str, per_task: int, stage_fail: int | None = None) -> list[EpisodeRecord]:
    """20 episodes of each of the suite's 10 tasks, ``per_task`` of them successes; failures stop at ``stage_fail``."""
    out = []
    for task_id in range(10):
        task = get_task(suite, task_id)
        n = plan_for(task).num_stages
        for ep in range(20):
            ok = ep < per_task
            done = n if ok else min(n - 1, stage_fail if stage_fail is not None else 1)
            out.append(
                EpisodeRecord(
                    suite=suite,
                    task_id=task_id,
                    task_name=task.name,
                    episode=ep,
                    init_state=ep % task.num_init_states,
                    seed=ep,
                    success=ok,
                    steps=100,
                    num_stages=n,
                    stages_reached=[i < done for i in range(n)],
                    furthest_stage=done,
                    stage_first_step=[10 * (i + 1) if i < done else None for i in range(n)],
                    premise_ok=True,
                    host="test",
                    wall_s=1.0,
                )
            )
    return out


def _run(run_id: str, episodes: list[EpisodeRecord]) -> RunResult:
    return study_run(run_id, "mdt", episodes, {"arm": "mdt", "seed": 0})


def test_a_checkpoint_on_a_variant_gets_its_drop_interval_page_and_overlaid_curves():
    results = [
        _run("mdt-base", _episodes("LIBERO-Object", 16)),
        _run("mdt-swap", _episodes("LIBERO-Object-swap", 4, stage_fail=0)),
    ]
    rows = lb.rows_from(results)
    assert len(rows) == 1 and variants_measured(rows) == ["LIBERO-Object-swap"]  # one row: the same model
    files = lb.build(results)
    readme = files["README.md"]
    assert "## Robustness (LIBERO-PRO perturbations)" in readme
    line = next(ln for ln in readme.splitlines() if ln.startswith("| [LIBERO-Object-swap](LIBERO-Object-swap.md)"))
    cells = [c.strip() for c in line.strip("|").split("|")]
    assert cells[2].startswith("80.0 [") and cells[3].startswith("20.0 [") and cells[3].endswith("n=200")
    drop, lo, hi = (float(x) for x in cells[4].replace("[", "").replace("]", "").replace(",", "").split())
    assert drop == pytest.approx(60.0) and 50.0 < lo < drop < hi < 70.0
    assert files["robustness-stagewise-LIBERO-Object-swap.png"][:8] == b"\x89PNG\r\n\x1a\n"
    assert "# LIBERO-Object-swap" in files["LIBERO-Object-swap.md"]  # a page like every suite's
    assert "[LIBERO-Object-swap](LIBERO-Object-swap.md)" in readme


def test_the_drop_compares_the_checkpoints_that_were_perturbed_not_every_seed_on_the_base_suite():
    seed1 = {"arm": "mdt", "seed": 1}
    results = [
        _run("mdt-base", _episodes("LIBERO-Object", 16)),
        _run("mdt-swap", _episodes("LIBERO-Object-swap", 4)),
        study_run("mdt-base-s1", "mdt", _episodes("LIBERO-Object", 6), seed1),  # seed 1: base suite only
    ]
    rows = lb.rows_from(results)
    assert len(rows) == 1 and rows[0].rate("LIBERO-Object").n == 400  # the row pools both seeds
    readme = lb.build(results)["README.md"]
    line = next(ln for ln in readme.splitlines() if ln.startswith("| [LIBERO-Object-swap](LIBERO-Object-swap.md)"))
    cells = [c.strip() for c in line.strip("|").split("|")]
    assert cells[2].startswith("80.0 [") and cells[2].endswith(
        "n=200 (seed 0)"
    )  # seed 0's base episodes alone, and it says so
    assert cells[4].startswith("+60.0 [")  # not 55 - 20 = +35 from the pooled base suite


def test_no_variant_episodes_no_section():
    files = lb.build([_run("mdt-base", _episodes("LIBERO-Object", 16))])
    assert "Robustness" not in files["README.md"] and not any(f.startswith("robustness-") for f in files)


def test_a_variant_with_other_tasks_gets_its_drop_without_a_paired_interval():
    results = [
        _run("mdt-base", _episodes("LIBERO-Object", 16)),
        _run("mdt-mug", _episodes("LIBERO-Object-with_mug", 4)),  # LIBERO-PRO's floor scene: its own task order
    ]
    readme = lb.build(results)["README.md"]
    line = next(ln for ln in readme.splitlines() if ln.startswith("| [LIBERO-Object-with_mug]"))
    assert line.rstrip(" |").endswith("+60.0 (other tasks: no paired interval)")
