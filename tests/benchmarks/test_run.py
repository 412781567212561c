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
    from benchmarks.run import PRESETS
    from benchmarks.study import DEMOS_PER_TASK, ROLLOUTS, TRAIN_PRESET

    quick = PRESETS["quick"]
    assert (quick.demos_per_task, quick.rollouts, quick.train_preset, quick.cameras) == (
        DEMOS_PER_TASK,
        ROLLOUTS,
        TRAIN_PRESET,
        (),
    )
