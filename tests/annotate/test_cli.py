"""The CLI end to end on generated expert demos: annotate, contract, resume, score, review, official files."""

import hashlib
import json
import re
import shutil

import h5py
import numpy as np
import pytest
from matplotlib.image import imread

from mugil_envs.annotate.cli import main
from mugil_envs.annotate.pipeline import ANNOTATION_ATTR
from mugil_envs.demos import load
from mugil_envs.demos.generate import demo_path
from mugil_envs.tasks.stages import plan_for

pytestmark = pytest.mark.sim


def sha(path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


@pytest.fixture
def dataset(expert_demos, tmp_path):
    out, task = expert_demos
    src = tmp_path / "in"
    shutil.copytree(out, src)  # .parts comes along: the annotator must skip it
    return src, task


def test_cli_annotates_to_the_contract_resumes_and_scores(dataset, tmp_path, capsys):
    src, task = dataset
    source_file, out = demo_path(src, task), tmp_path / "out"
    before = sha(source_file)
    main(["--in", str(src), "--out", str(out), "--no-progress"])
    assert "| annotated | 2 |" in capsys.readouterr().out
    annotated = demo_path(out, task)
    assert sha(source_file) == before and not (out / ".parts").exists()
    with load(annotated, expect_task=task) as f, load(source_file) as s:
        config = json.loads(f.file["data"].attrs[ANNOTATION_ATTR])
        assert config["generator"] == "template" and config["S"] == 4 and config["thresholds"]["stopping_delta"] == 0.1
        assert config["source"] == str(source_file.resolve())
        for i in range(2):
            labels, t = f.labels(i), int(f.demo(i).attrs["num_samples"])
            for key in ("stage", "tracker_stage", "primitive"):  # ours, untouched
                np.testing.assert_array_equal(labels[key], s.labels(i)[key])
            kf, seg, stage = labels["keyframes"], labels["segment"], labels["stage_label"]
            assert kf.dtype == np.int32 and kf[-1] == t - 1 and np.all(np.diff(kf) > 0)
            assert seg.dtype == np.int16 and seg.shape == (t,) and stage.dtype == np.int16
            assert stage.min() >= 0 and stage.max() < 4 and labels["num_stage_classes"] == 4
            assert labels["fine_instructions"] == [st.fine for st in plan_for(task).stages]
            assert labels["annotation_generator"] == "template" and labels["annotation_version"] == 1
            np.testing.assert_array_equal(f.demo(i)["actions"][()], s.demo(i)["actions"][()])
    stamp = annotated.stat().st_mtime_ns
    main(["--in", str(src), "--out", str(out), "--no-progress"])  # resumes: nothing to do
    assert "| skipped |" in capsys.readouterr().out and annotated.stat().st_mtime_ns == stamp
    main(["score", "--in", str(out)])
    table = capsys.readouterr().out
    f1, agreement, oracle, lead = re.search(
        r"\| LIBERO-Object \| 2 \| \d+ \| [\d.]+ \| [\d.]+ \| ([\d.]+) \| ([\d.]+)% \| ([\d.]+)% \| ([+-][\d.]+) \|",
        table,
    ).groups()
    assert float(f1) >= 0.9 and float(agreement) >= 90.0
    # the env's tracker enters each stage when its predicate first holds, before the expert's next primitive
    assert float(lead) > 0 and float(oracle) < float(agreement)


def test_review_files_round_trip_through_accept(dataset, tmp_path, capsys, read_rrd):
    src, task = dataset
    out, reviews = tmp_path / "out", tmp_path / "reviews"
    main(["--in", str(src), "--out", str(out), "--review-dir", str(reviews), "--no-progress"])
    review_file = reviews / "libero_object" / f"{task.name}.review.json"
    body = json.loads(review_file.read_text())
    demo = body["demos"][0]
    assert body["output"] == str(demo_path(out, task).resolve()) and len(body["vocabulary"]) == 4
    thumbnail = imread(review_file.parent / demo["thumbnails"][0])
    assert thumbnail.shape[:2] == (32, 32) and len(demo["thumbnails"]) == len(demo["keyframes"])
    recording = read_rrd(review_file.parent / demo["recording"])
    assert {
        "/camera/agentview",
        "/camera/eye_in_hand",
        "/world/ee_path",
        "/stage/true",
        "/stage/segment",
        "/instruction/fine",
        "/instruction/true",
        "/keyframes",
    } <= set(recording)
    assert recording["/keyframes"]["step"] == demo["keyframes"]
    # the reviewer merges the first two segments and rewords the merged instruction
    demo["keyframes"] = demo["keyframes"][1:]
    demo["instructions"] = ["reach for the soup and close the gripper", *demo["instructions"][2:]]
    review_file.write_text(json.dumps(body))
    main(["--accept", str(review_file)])
    assert "accepted" in capsys.readouterr().out
    with load(demo_path(out, task)) as f, load(demo_path(src, task)) as s:
        labels = f.labels(0)
        assert labels["keyframes"].tolist() == demo["keyframes"] and labels["fine_instructions"] == demo["instructions"]
        assert labels["annotation_generator"] == "reviewed" and f.labels(1)["annotation_generator"] == "reviewed"
        assert labels["segment"][0] == 0 and labels["segment"][demo["keyframes"][0] + 1] == 1
        np.testing.assert_array_equal(labels["stage"], s.labels(0)["stage"])
        assert json.loads(f.file["data"].attrs[ANNOTATION_ATTR])["reviewed"] == str(review_file.resolve())
    demo["keyframes"][-1] += 1  # past the last step
    review_file.write_text(json.dumps(body))
    with pytest.raises(ValueError, match="end at the last step"):
        main(["--accept", str(review_file)])


def test_an_official_file_gets_the_label_group_and_the_openai_generator_runs(dataset, tmp_path, chat_server):
    src, task = dataset
    official = tmp_path / "official"
    target = demo_path(official, task)
    target.parent.mkdir(parents=True)
    shutil.copyfile(demo_path(src, task), target)
    with h5py.File(target, "r+") as f:  # as LIBERO ships it: no label group, no attrs of ours
        for key in f["data"]:
            del f["data"][key]["mugil"]
            del f["data"][key]["obs"]["object_state"]
        for attr in ("image_flip", "obs_convention", "render_quality", "source", "macros_image_convention"):
            del f["data"].attrs[attr]
    before = sha(target)

    def reply(body):
        segments = int(re.search(r"Segments: (\d+)", body["messages"][1]["content"][0]["text"]).group(1))
        return json.dumps(
            ["approach the can" if j < segments // 2 else "put it in the basket" for j in range(segments)]
        )

    chat_server.reply = reply
    out = tmp_path / "out"
    main(
        [
            "--in",
            str(official),
            "--out",
            str(out),
            "--generator",
            "openai",
            "--url",
            chat_server.url,
            "--model",
            "local-test",
            "--no-progress",
        ]
    )
    assert sha(target) == before and chat_server.requests  # one request per demo
    assert len(chat_server.requests) == 2 and chat_server.requests[0]["body"]["model"] == "local-test"
    with load(demo_path(out, task)) as f:
        labels = f.labels(1)
        assert labels["fine_instructions"] == ["approach the can", "put it in the basket"]
        assert labels["annotation_generator"] == "openai" and "stage" not in labels
        assert json.loads(f.file["data"].attrs[ANNOTATION_ATTR])["model"] == "local-test"
    with pytest.raises(ValueError, match="ground-truth"):
        main(["score", "--in", str(out)])


def test_cli_refuses_bad_arguments(dataset, capsys):
    src, _ = dataset
    with pytest.raises(SystemExit):
        main(["--in", str(src)])
    assert "--in and --out are required" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        main(["--in", str(src), "--out", str(src / "x"), "--generator", "openai"])
    assert "url and a model" in capsys.readouterr().err
    with pytest.raises(ValueError, match="never rewritten in place"):
        main(["--in", str(src), "--out", str(src), "--no-progress"])
