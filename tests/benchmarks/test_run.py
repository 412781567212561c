"""``python -m benchmarks.run`` end to end on the smoke preset, and its stage cache."""

import json

import pytest

from benchmarks.run import main

pytestmark = [pytest.mark.sim, pytest.mark.slow]


def test_smoke_preset_end_to_end_then_reuses_every_stage(tmp_path, capsys, monkeypatch):
    """With no folders given, everything goes under ./runs/ (which git ignores): a checkout stays clean."""
    monkeypatch.chdir(tmp_path)
    out, results, board = tmp_path / "runs", tmp_path / "runs" / "results", tmp_path / "runs" / "leaderboard"
    argv = ["--agent", "mugil", "--preset", "smoke"]
    assert main(argv) == 0
    assert [p.name for p in tmp_path.iterdir()] == ["runs"]
    (result,) = results.glob("*.json")
    record = json.loads(result.read_text())
    assert record["agent"]["label"] == "mugil" and record["preset"] == "smoke"
    assert len(record["episodes"]) == 2 and "checkpoint_sha256" in record["config"]
    assert record["config"]["train_initial_states"] == ["sampled"]  # held out: no demo from an evaluated init state
    readme = (board / "README.md").read_text()
    assert "| mugil (smoke) |" in readme and "*reported*" in readme
    assert (board / "stagewise-LIBERO-Object.png").stat().st_size > 1000
    (checkpoint,) = out.glob("train/*/checkpoint.pt")
    assert record["agent"]["kwargs"]["checkpoint"] == checkpoint.relative_to(tmp_path).as_posix()  # portable
    stamps = {p: p.stat().st_mtime_ns for p in [checkpoint, *out.glob("demos/**/*_demo.hdf5")]}
    capsys.readouterr()

    assert main(argv) == 0  # the second run trains nothing, records nothing, evaluates nothing new
    printed = capsys.readouterr().out
    assert "reusing" in printed and "0 files annotated" in printed
    assert {p: p.stat().st_mtime_ns for p in stamps} == stamps
    assert list(results.glob("*.json")) == [result]
    assert main([*argv, "--publish", "--results", str(tmp_path / "mine")]) == 0  # a given folder wins
    assert [p.name for p in (tmp_path / "mine").glob("*.json")] == [result.name]
    assert (tmp_path / "leaderboard" / "README.md").is_file()  # --publish: the project's leaderboard/
    assert json.loads(result.read_text())["episodes"] == record["episodes"]


def test_quick_is_the_study_protocol_on_one_suite():
    """``--preset quick --agent mugil`` trains the study's ``mugil`` arm at seed 0 and meets its episodes."""
    from agents.checkpoint import policy_class
    from benchmarks.evaluate import AgentFactory, EvalSpec
    from benchmarks.run import PRESETS
    from benchmarks.study import ARMS, DEMOS_PER_TASK, EVAL_SEED, ROLLOUTS, TRAIN_PRESET, Job

    quick = PRESETS["quick"]
    arm = next(a for a in ARMS if a.name == "mugil")
    config = policy_class("mugil").config_class
    # the same training config, field by field (the runner trains the preset with no overrides, at seed 0)
    assert (
        config.preset(quick.train_preset).to_dict()
        == config.preset(TRAIN_PRESET, **Job("LIBERO-Object", arm, 0).overrides()).to_dict()
    )
    assert (quick.demos_per_task, quick.cameras, arm.frames) == (DEMOS_PER_TASK, (), 0)  # state demos, same count
    # the same episodes: suites, tasks, init states and reset seeds
    factory = AgentFactory("agents.reference:RandomAgent")
    ours = EvalSpec(
        factory,
        suites=(quick.suite,),
        task_ids=quick.task_ids,
        rollouts=quick.rollouts,
        seed=0,
        max_steps=quick.max_steps,
        settle_steps=quick.settle_steps,
    )
    study = EvalSpec(factory, suites=("LIBERO-Object",), rollouts=ROLLOUTS, seed=EVAL_SEED)
    assert ours.episodes() == study.episodes() and ours.protocol() == study.protocol()
