"""The study's jobs and its leaderboard section: seeds, pooled intervals, differences (pure: no simulator)."""

from __future__ import annotations

import re

import pytest
from run_builders import study_run

from benchmarks import leaderboard as lb
from benchmarks.comparison import bootstrap_difference, seed_difference, seed_spread
from benchmarks.results import EpisodeRecord, RunResult
from benchmarks.study import ARMS, jobs
from benchmarks.study.provenance import OTHER_DEMOS
from mugil_envs.tasks.stages import plan_for
from mugil_envs.tasks.suites import EVAL_SUITES, get_task


def test_jobs_cover_every_arm_and_put_first_seeds_first():
    todo = jobs(("LIBERO-Object",))
    arms = [a for a in ARMS if "LIBERO-Object" in a.suites]
    assert len(todo) == sum(len(a.seeds_for("LIBERO-Object")) for a in arms)
    firsts = [j for j in todo if j.seed == j.arm.seeds_for("LIBERO-Object")[0]]
    assert todo[: len(firsts)] == firsts and todo[0].arm.name == "mdt" and todo[1].arm.name == "mugil"
    assert len({j.key for j in todo}) == len(todo)
    assert [j.key for j in jobs(("LIBERO-10",), arms=("mugil",), seeds=(1,))] == ["LIBERO-10-mugil-s1"]
    sal_off = {s: [j.seed for j in jobs((s,), arms=("mugil-nosal-rgb",))] for s in EVAL_SUITES}  # seeds per suite
    assert sal_off == {"LIBERO-Goal": [0, 1, 2], "LIBERO-Object": [0], "LIBERO-Spatial": [0], "LIBERO-10": [0, 1, 2]}
    with pytest.raises(ValueError, match="unknown study arms \\['ppo'\\]; known: \\['mdt'"):
        jobs(arms=("ppo",))
    with pytest.raises(ValueError, match="no chosen arm has training seed\\(s\\) \\[1\\]; each arm's seeds: "):
        jobs(arms=("mugil-nosal",), seeds=(1,))  # not a silent empty study


def _episodes(suite: str, successes_per_task: list[int], rollouts: int = 20) -> list[EpisodeRecord]:
    out = []
    for task_id, k in enumerate(successes_per_task):
        task = get_task(suite, task_id)
        n = plan_for(task).num_stages
        for ep in range(rollouts):
            ok = ep < k
            out.append(
                EpisodeRecord(
                    suite=suite,
                    task_id=task_id,
                    task_name=task.name,
                    episode=ep,
                    init_state=ep,
                    seed=ep,
                    success=ok,
                    steps=100,
                    num_stages=n,
                    stages_reached=[ok or i == 0 for i in range(n)],
                    furthest_stage=n if ok else 1,
                    stage_first_step=[10 * (i + 1) if ok or i == 0 else None for i in range(n)],
                    premise_ok=True,
                    host="test",
                    wall_s=1.0,
                )
            )
    return out


def test_bootstrap_difference_is_zero_for_equal_methods_and_excludes_zero_for_a_clear_gap():
    same = _episodes("LIBERO-Object", [10] * 10)
    diff, lo, hi = bootstrap_difference(same, same)
    # two methods at 50% on 200 episodes each: the difference's s.d. is sqrt(2 * 0.25 / 200) = 5 points
    assert diff == 0.0 and lo == pytest.approx(-9.8, abs=1.0) and hi == pytest.approx(9.8, abs=1.0)
    better, worse = _episodes("LIBERO-Object", [18] * 10), _episodes("LIBERO-Object", [10] * 10)
    diff, lo, hi = bootstrap_difference(better, worse)
    assert diff == pytest.approx(40.0) and 30.0 < lo < diff < hi < 50.0
    mixed = _episodes("LIBERO-Object", [20, 0] * 5)  # the spread over tasks widens the interval
    _, lo2, hi2 = bootstrap_difference(mixed, worse)
    assert hi2 - lo2 > hi - lo
    with pytest.raises(ValueError, match="same tasks"):
        bootstrap_difference(better, _episodes("LIBERO-Object", [10] * 9))
    assert seed_spread([0.5, 0.7]) == pytest.approx((0.6, 0.1414213))
    assert seed_spread([0.5]) == (0.5, None)


def _run(
    label: str,
    seed: int,
    per_suite: dict[str, int],
    language: str = "coarse",
    demos: str = "d",
    cost: tuple[int, float] | None = None,
) -> RunResult:
    eps = [e for suite, k in per_suite.items() for e in _episodes(suite, [k] * 10)]
    config = {
        "arm": label,
        "seed": seed,
        "checkpoint_sha256": f"{label}{seed}",
        "data_digest": demos,
        "language_ratios": [1.0, 0.0, 0.0] if label == "mdt" else [0.6, 0.1, 0.3],
        "sal_weight": 0.0 if label == "mdt" else 0.2,
        **({"train_samples": cost[0], "train_seconds": cost[1]} if cost else {}),
    }
    return study_run(f"{label}-study-{seed}{language}", label, eps, config, language)


def test_the_study_section_pools_seeds_and_gives_the_difference_with_its_interval():
    everywhere = dict.fromkeys(EVAL_SUITES, 0)
    results = [
        _run("mdt", 0, {**everywhere, "LIBERO-Object": 14}),
        _run("mdt", 1, {**everywhere, "LIBERO-Object": 16}),
        _run("mugil", 0, {**everywhere, "LIBERO-Object": 18}),
        _run("mugil", 1, {**everywhere, "LIBERO-Object": 18}),
        _run("mugil", 0, {"LIBERO-10": 2}, language="predicted"),
        _run("mugil", 1, {"LIBERO-Object": 20}, language="oracle-fine"),
        _run("mugil", 0, {"LIBERO-Goal": 20}, language="oracle-fine"),  # another seed on another suite
    ]
    files = lb.build(results)
    readme = files["README.md"]
    assert "## MDT vs MuGIL (study protocol)" in readme
    line = next(ln for ln in readme.splitlines() if ln.startswith("| LIBERO-Object |"))
    cells = [c.strip() for c in line.strip("|").split("|")]
    # mdt: seeds at 70% and 80% -> 75.0 ± 7.1; pooled 300 of 400
    assert cells[1].startswith("75.0 ± 7.1 (2 seeds) · 75.0 [") and cells[1].endswith("n=400")
    assert cells[2].startswith("90.0 ± 0.0 (2 seeds) · 90.0 [")
    diff, lo, hi = (float(x) for x in cells[3].replace("[", "").replace("]", "").replace(",", "").split())
    assert diff == pytest.approx(15.0) and 0 < lo < 15.0 < hi
    assert "### Language at evaluation" in readme
    assert "| mugil · LIBERO-10 | `predicted` | 10.0 [" in readme  # predicted 20 of 200; coarse of the same seed: 0
    oracle = next(ln for ln in readme.splitlines() if ln.startswith("| mugil · LIBERO-Object | `oracle-fine` |"))
    cells = [c.strip() for c in oracle.strip("|").split("|")]
    assert (
        cells[2].startswith("100.0 [") and cells[3].startswith("90.0 [") and cells[3].endswith("n=200 (seed 1)")
    )  # seed 1, and it says so
    assert cells[4].startswith("+10.0 [")
    # each suite's coarse rate pairs the seeds that suite's diagnostic ran, not the row's seeds on any suite
    oracle = next(ln for ln in readme.splitlines() if ln.startswith("| mugil · LIBERO-Goal | `oracle-fine` |"))
    assert "| 0.0 [0.0, 1.9] n=200 (seed 0) | +100.0 [" in oracle
    assert set(files) >= {f"study-stagewise-{s}.png" for s in EVAL_SUITES}
    mdt_rows = [r for r in lb.rows_from(results) if r.label == "mdt"]
    assert len(mdt_rows) == 1 and sorted(mdt_rows[0].seeds) == [0, 1]  # one row, pooled over seeds


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--arms", "ppo"], "unknown study arms"),
        (["--seeds", "x"], "--seeds expects a comma list of non-negative ints"),
        (["--suite", "LIBERO-99"], "unknown suite 'LIBERO-99'"),
        (["--jobs", "0"], "--jobs and --workers must be >= 1"),
    ],
)
def test_bad_arguments_are_usage_errors(argv, message, capsys):
    from benchmarks.study import main

    with pytest.raises(SystemExit) as raised:
        main([*argv, "--list"])
    assert raised.value.code == 2 and message in capsys.readouterr().err


def test_robustness_adds_the_swap_object_and_lan_variants_to_a_jobs_results():
    from benchmarks.study.runner import _done, robustness_variants

    assert robustness_variants("LIBERO-Goal") == ("LIBERO-Goal-swap", "LIBERO-Goal-object", "LIBERO-Goal-lan")
    (job,) = jobs(("LIBERO-Goal",), arms=("mdt",), seeds=(0,))
    base = {("mdt", "LIBERO-Goal", 0, "coarse")}
    assert _done(job, base) and not _done(job, base, robustness=True)
    every = base | {("mdt", v, 0, "coarse") for v in robustness_variants("LIBERO-Goal")}
    assert _done(job, every, robustness=True)


def test_the_listing_names_the_evaluations_a_partly_done_job_lacks():
    from benchmarks.study.runner import _list_line

    (job,) = jobs(("LIBERO-Goal",), arms=("mugil-16k",), seeds=(1,))
    assert job.arm.languages_for("LIBERO-Goal") == ("coarse", "oracle-both", "oracle-fine")
    nothing = _list_line(job, set())
    assert nothing.startswith("to do  LIBERO-Goal-mugil-16k-s1  (") and "lacks" not in nothing
    coarse = {("mugil-16k", "LIBERO-Goal", 1, "coarse")}
    assert _list_line(job, coarse).endswith("; lacks LIBERO-Goal oracle-both, LIBERO-Goal oracle-fine)")
    both = coarse | {("mugil-16k", "LIBERO-Goal", 1, lang) for lang in ("oracle-fine", "oracle-both")}
    assert _list_line(job, both).startswith("done ") and "lacks" not in _list_line(job, both)
    assert "lacks LIBERO-Goal-swap coarse" in _list_line(job, both, robustness=True)


def test_the_average_over_suites_with_unequal_episodes_is_their_mean_not_a_weighted_pool():
    everywhere = dict.fromkeys(EVAL_SUITES, 10)  # 50% on every suite at seed 0
    results = [_run("mdt", 0, {**everywhere, "LIBERO-Object": 18}), _run("mdt", 1, {"LIBERO-Object": 18})]
    line = next(ln for ln in lb.build(results)["README.md"].splitlines() if ln.startswith("| Avg. (4 suites) |"))
    mdt = line.strip("|").split("|")[1].strip()
    # seed 0: (50 + 90 + 50 + 50) / 4 = 60; the suites' pooled rates 50, 90, 50, 50 -> mean 60 (a pool would say 66.0)
    assert mdt == "60.0 (1 seed) · 60.0 (mean of the suites' pooled rates, n = 200/400/200/200)"


def test_the_budget_table_sets_a_longer_run_against_the_same_seeds_of_its_study_arm():
    results = [
        _run("mdt", 0, {"LIBERO-Object": 10}),
        _run("mdt", 1, {"LIBERO-Object": 20}),  # a seed the budget arm lacks: left out of its comparison
        _run("mdt-16k", 0, {"LIBERO-Object": 16}),
    ]
    readme = lb.build(results)["README.md"]
    assert "### Training budget" in readme
    line = next(ln for ln in readme.splitlines() if ln.startswith("| MDT · LIBERO-Object |"))
    cells = [c.strip() for c in line.strip("|").split("|")]
    assert cells[1] == "0" and cells[2] == "same" and cells[3].startswith("50.0 [") and cells[4].startswith("80.0 [")
    diff, lo, hi = (float(x) for x in cells[5].replace("[", "").replace("]", "").replace(",", "").split())
    assert diff == pytest.approx(30.0) and 0 < lo < diff < hi
    assert "### Training budget" not in lb.build(results[:2])["README.md"]
    line = next(ln for ln in readme.splitlines() if ln.startswith("| LIBERO-Object | 80.0 (1 seed)"))
    assert "### 16000 training steps" in readme and line.count("—") == 0  # MDT's cell; no MuGIL 16k row yet


def test_the_budget_table_pairs_the_seeds_each_suite_has_not_the_rows_seeds():
    results = [
        _run("mdt", 0, {"LIBERO-Object": 10, "LIBERO-Goal": 4}),
        _run("mdt", 1, {"LIBERO-Object": 12}),  # seed 1 at 4000 steps on Object only
        _run("mdt-16k", 1, {"LIBERO-Object": 18, "LIBERO-Goal": 18}),
        _run("mdt-16k", 0, {"LIBERO-Object": 16, "LIBERO-Goal": 8}),
    ]
    readme = lb.build(results)["README.md"]
    cells = {}
    for suite in ("LIBERO-Object", "LIBERO-Goal"):
        line = next(ln for ln in readme.splitlines() if ln.startswith(f"| MDT · {suite} |"))
        cells[suite] = [c.strip() for c in line.strip("|").split("|")]
    assert cells["LIBERO-Object"][1] == "0, 1" and cells["LIBERO-Object"][4].startswith("85.0 [")  # (16 + 18) / 40
    assert cells["LIBERO-Goal"][1] == "0"  # the 4000-step arm has seed 0 alone on Goal
    assert cells["LIBERO-Goal"][3].startswith("20.0 [") and cells["LIBERO-Goal"][4].startswith("40.0 [")
    assert cells["LIBERO-Goal"][4].endswith("n=200")  # seed 0's 16000-step episodes only, not seed 1's


def test_arms_trained_on_another_draw_of_a_suites_demos_are_marked_and_listed():
    results = [
        _run("mdt", 0, {"LIBERO-Goal": 10, "LIBERO-Object": 14}, demos="goal-a"),
        _run("mugil", 0, {"LIBERO-Goal": 12, "LIBERO-Object": 16}, demos="goal-a"),
        _run("mdt-16k", 0, {"LIBERO-Goal": 16}, demos="goal-b"),  # a later unit made the suite's demos again
        _run("mugil-16k", 0, {"LIBERO-Goal": 15}, demos="goal-b"),
    ]
    readme = lb.build(results)["README.md"]
    main = readme.split("## MDT vs MuGIL (study protocol)")[1].split("###")[0]
    assert OTHER_DEMOS not in main  # MDT and MuGIL on the same demos
    budget = readme.split("### Training budget")[1].split("###")[0]
    (line,) = [ln for ln in budget.splitlines() if ln.startswith("| MDT · LIBERO-Goal |")]
    assert line.split("|")[3].strip() == "other draw"
    data = readme.split("### Training data")[1].split("##")[0]
    assert "| LIBERO-Goal | `goal-a` | mdt s0, mugil s0 |" in data
    assert "| LIBERO-Goal | `goal-b` | mdt-16k s0, mugil-16k s0 |" in data
    mixed = [*results[:1], _run("mugil", 0, {"LIBERO-Goal": 12}, demos="goal-b")]
    line = next(ln for ln in lb.build(mixed)["README.md"].splitlines() if ln.startswith("| LIBERO-Goal |"))
    assert line.rstrip(" |").endswith(OTHER_DEMOS)  # MuGIL − MDT across two draws says so
    assert "### Training data" not in lb.build(results[:2])["README.md"]  # one draw per suite: nothing to list


def test_the_training_cost_table_lists_each_seeds_samples_and_hours_where_recorded():
    results = [
        _run("mdt", 0, {"LIBERO-Object": 10}, cost=(1_238_400, 7200.0)),
        _run("mdt", 1, {"LIBERO-Object": 12}, cost=(1_238_400, 10_800.0)),
        _run("mugil", 0, {"LIBERO-Object": 14}),  # recorded before results held the cost
    ]
    readme = lb.build(results)["README.md"]
    (mdt,) = [r for r in lb.rows_from(results) if r.label == "mdt"]
    assert len(mdt.seeds) == 2  # the cost differs per seed and does not split the row
    table = readme.split("### Training cost")[1].split("##")[0]
    assert "| MDT · LIBERO-Object | 0, 1 | 1.24 M | 2.0, 3.0 |" in table
    assert "MuGIL" not in table
    assert "### Training cost" not in lb.build(results[2:])["README.md"]


def test_sal_on_minus_off_and_the_16000_step_plots_appear_where_both_arms_were_measured():
    results = [
        _run("mdt-16k", 0, {"LIBERO-Object": 19}),
        _run("mugil-16k", 0, {"LIBERO-Object": 15}),
        _run("mugil-nosal-16k", 0, {"LIBERO-Object": 18}),
    ]
    files = lb.build(results)
    section = files["README.md"].split("### 16000 training steps")[1].split("##")[0]
    assert "## MDT vs MuGIL (study protocol)" in files["README.md"]  # a study of 16000-step arms alone has its section
    header, line = (ln for ln in section.splitlines() if ln.startswith("| "))
    assert header.rstrip(" |").endswith("SAL on − off")
    diff, lo, hi = (float(x) for x in re.findall(r"[-+]?\d+\.\d", line.strip(" |").split("|")[-1]))
    assert diff == pytest.approx(-15.0) and lo < diff < hi < 0  # 75% with SAL against 90% without
    plot = "study16k-stagewise-LIBERO-Object.png"
    assert plot in files and f"({plot})" in files["README.md"]
    without = lb.build(results[:2])
    assert "SAL on − off" not in without["README.md"].split("### 16000 training steps")[1].split("###")[0]


def test_the_16000_step_table_averages_the_four_suites_once_each_is_measured():
    mdt = {"LIBERO-Goal": 12, "LIBERO-Object": 18, "LIBERO-Spatial": 10, "LIBERO-10": 4}  # 60, 90, 50, 20%
    mugil = {"LIBERO-Goal": 10, "LIBERO-Object": 14, "LIBERO-Spatial": 8, "LIBERO-10": 4}  # 50, 70, 40, 20%
    readme = lb.build([_run("mdt-16k", 0, mdt), _run("mugil-16k", 0, mugil)])["README.md"]
    section = readme.split("### 16000 training steps")[1].split("###")[0]
    line = next(ln for ln in section.splitlines() if ln.startswith("| Avg. (4 suites) |"))
    cells = [c.strip() for c in line.strip(" |").split("|")]
    assert cells[1].startswith("55.0 (1 seed)") and cells[2].startswith("45.0 (1 seed)")
    diff, lo, hi = (float(x) for x in re.findall(r"[-+]?\d+\.\d", cells[3]))
    assert diff == pytest.approx(-10.0) and lo < diff < hi
    partial = lb.build([_run("mdt-16k", 0, {"LIBERO-Object": 18}), _run("mugil-16k", 0, {"LIBERO-Object": 14})])
    assert "| Avg. (4 suites) |" not in partial["README.md"].split("### 16000 training steps")[1].split("###")[0]


def test_mugil_minus_mdt_on_a_perturbed_suite_stands_beside_the_same_difference_on_its_base_suite():
    results = [
        _run("mdt-16k", 0, {"LIBERO-Object": 19, "LIBERO-Object-swap": 5}),
        _run("mugil-16k", 0, {"LIBERO-Object": 15, "LIBERO-Object-swap": 10}),
        _run("mugil-16k", 1, {"LIBERO-Object": 0, "LIBERO-Object-swap": 0}),  # a seed MDT lacks: left out
        _run("mdt-16k", 1, {"LIBERO-Object": 20}),  # both have seed 1, but MDT's is not perturbed: left out too
    ]
    readme = lb.build(results)["README.md"]
    section = readme.split("### Under perturbation (LIBERO-PRO)")[1].split("##")[0]
    (line,) = [ln for ln in section.splitlines() if ln.startswith("| LIBERO-Object-swap · mdt-16k vs mugil-16k |")]
    cells = [c.strip() for c in line.strip(" |").split("|")]
    assert cells[1].startswith("25.0 [") and cells[2].startswith("50.0 [")
    perturbed, base = ([float(x) for x in re.findall(r"[-+]?\d+\.\d", c)] for c in cells[3:5])
    assert perturbed[0] == pytest.approx(25.0) and 0 < perturbed[1] < 25.0 < perturbed[2]
    assert base[0] == pytest.approx(-20.0) and base[1] < -20.0 < base[2] < 0
    unpaired = [_run("mdt-16k", 0, {"LIBERO-Object-swap": 5}), _run("mugil-16k", 0, {"LIBERO-Object": 15})]
    assert "### Under perturbation" not in lb.build(unpaired)["README.md"]


def test_every_arm_the_report_names_is_an_arm_of_the_study():
    """The report's budget pairs and 16000-step arms are arms ``benchmarks.study`` trains, with 4x the epochs."""
    from agents.mdt.config import MDTConfig
    from benchmarks.study import TRAIN_PRESET
    from benchmarks.study.arms import (
        BUDGET_PAIRS,
        IMAGE_METHODS,
        LONG_METHODS,
        METHODS,
        PIXEL_CHECKS,
        PIXEL_METHODS,
        ROBUSTNESS_PAIRS,
        SAL_PAIRS,
        TITLES,
    )

    arms = {a.name: a for a in ARMS}
    pairs = (*BUDGET_PAIRS, *ROBUSTNESS_PAIRS, *SAL_PAIRS)
    named = {*LONG_METHODS, *METHODS, *IMAGE_METHODS, *PIXEL_METHODS, *PIXEL_CHECKS} | {m for p in pairs for m in p}
    assert named <= set(arms), sorted(named - set(arms))
    assert named <= set(TITLES), sorted(named - set(TITLES))  # every reported arm has its title
    for short, long in BUDGET_PAIRS:
        a, b = arms[short], arms[long]
        assert a.agent == b.agent and {k: v for k, v in b.overrides.items() if k != "epochs"} == a.overrides
        assert b.overrides["epochs"] == 4 * MDTConfig.preset(TRAIN_PRESET).epochs


def test_the_seed_level_interval_widens_with_the_spread_between_seeds():
    """Equal pooled rates: seeds that disagree give a wider difference interval than seeds that agree."""
    steady = {s: _episodes("LIBERO-Object", [10] * 10) for s in (0, 1, 2)}
    spread = {
        0: _episodes("LIBERO-Object", [4] * 10),
        1: _episodes("LIBERO-Object", [10] * 10),
        2: _episodes("LIBERO-Object", [16] * 10),
    }
    base = {0: _episodes("LIBERO-Object", [10] * 10)}
    d_steady, lo_s, hi_s = seed_difference(steady, base, resamples=2000)
    d_spread, lo_w, hi_w = seed_difference(spread, base, resamples=2000)
    assert d_steady == d_spread == 0.0
    assert hi_w - lo_w > 1.5 * (hi_s - lo_s)
    # one seed each, identical episodes: paired by episode, the difference is exactly 0 in every resample
    assert seed_difference(base, {7: _episodes("LIBERO-Object", [10] * 10)}, resamples=500) == (0.0, 0.0, 0.0)
    _, lo_p, hi_p = bootstrap_difference(base[0], _episodes("LIBERO-Object", [10] * 10), resamples=500)
    assert hi_p - lo_p > 5  # the pooled bootstrap resamples each method's episodes on its own
    with pytest.raises(ValueError, match="same episodes on every task"):
        seed_difference({0: base[0], 1: _episodes("LIBERO-Object", [10] * 10, rollouts=10)}, base)


def test_every_measured_row_says_its_seeds_and_why_an_average_has_no_interval():
    """A cell that pools training seeds says how many; an average over suites of unequal n says why no interval."""
    four = dict.fromkeys(("LIBERO-Goal", "LIBERO-Object", "LIBERO-Spatial", "LIBERO-10"), 10)
    runs = [_run("mdt", 0, four), _run("mdt", 1, {"LIBERO-Object": 12})]
    readme = lb.build(runs, extra=())["README.md"]
    table = readme[readme.index("## Every measured row") :]
    row = next(line for line in table.splitlines() if line.startswith("| mdt (study)"))
    cells = [c.strip() for c in row.strip("|").split("|")]
    assert "MuGIL settings" not in table  # MDT alone: no column for MuGIL's additions
    assert cells[3] == "2"  # training seeds
    assert cells[5].endswith("(2 seeds)") and not cells[4].endswith("seeds)")  # Object pools both seeds, Goal one
    assert "no pooled interval" in cells[8] and "200/400/200/200" in cells[8]


def test_an_arm_whose_epoch_is_one_pass_pools_its_suites_into_one_row():
    """The steps per epoch a study arm resolves from each suite's data do not split its row; elsewhere they do."""
    goal = _run("mdt", 0, {"LIBERO-Goal": 10})
    goal.config["steps_per_epoch"] = 415
    obj = _run("mdt", 0, {"LIBERO-Object": 12})
    obj.config["steps_per_epoch"] = 387
    rows = [r for r in lb.rows_from([goal, obj]) if r.label == "mdt"]
    assert len(rows) == 1 and {e.suite for e in rows[0].episodes} == {"LIBERO-Goal", "LIBERO-Object"}
    assert rows[0].config["steps_per_epoch"] == 0  # shown as passes over each suite's data
    (alone,) = [r for r in lb.rows_from([obj]) if r.label == "mdt"]
    assert alone.config["steps_per_epoch"] == 387
    for run in (goal, obj):
        del run.config["arm"]
    assert len([r for r in lb.rows_from([goal, obj]) if r.label == "mdt"]) == 2
