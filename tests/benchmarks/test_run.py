"""``python -m benchmarks.run`` end to end on the smoke preset, and its stage cache."""

import json

import pytest

from benchmarks.run import main

pytestmark = [pytest.mark.sim, pytest.mark.slow]


def test_smoke_preset_end_to_end_then_reuses_every_stage(tmp_path, capsys):
    out, results, board = tmp_path / "runs", tmp_path / "results", tmp_path / "board"
    argv = ["--agent", "mugil", "--preset", "smoke", "--out", str(out), "--results", str(results),
            "--leaderboard", str(board)]  # fmt: skip
    assert main(argv) == 0
    (result,) = results.glob("*.json")
    record = json.loads(result.read_text())
    assert record["agent"]["label"] == "mugil" and record["preset"] == "smoke"
    assert len(record["episodes"]) == 2 and "checkpoint_sha256" in record["config"]
    assert record["config"]["train_initial_states"] == ["sampled"]  # held out: no demo from an evaluated init state
    readme = (board / "README.md").read_text()
    assert "| mugil (smoke) |" in readme and "*reported*" in readme
    assert (board / "stagewise-LIBERO-Object.png").stat().st_size > 1000
    (checkpoint,) = out.glob("train/*/checkpoint.pt")
    stamps = {p: p.stat().st_mtime_ns for p in [checkpoint, *out.glob("demos/**/*_demo.hdf5")]}
    capsys.readouterr()

    assert main(argv) == 0  # the second run trains nothing, records nothing, evaluates nothing new
    printed = capsys.readouterr().out
    assert "reusing" in printed and "0 files annotated" in printed
    assert {p: p.stat().st_mtime_ns for p in stamps} == stamps
    assert list(results.glob("*.json")) == [result]
    assert json.loads(result.read_text())["episodes"] == record["episodes"]


def test_quick_is_the_study_protocol_on_one_suite():
    from benchmarks.run import PRESETS
    from benchmarks.study import DEMOS_PER_TASK, ROLLOUTS, TRAIN_PRESET
    quick = PRESETS["quick"]
    assert (quick.demos_per_task, quick.rollouts, quick.train_preset, quick.cameras) == (
        DEMOS_PER_TASK, ROLLOUTS, TRAIN_PRESET, ())  # fmt: skip
