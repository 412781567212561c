"""The review file: written, edited by a person, read back with validation."""

import json

import pytest

from mugil_envs.annotate.review import DemoReview, Review, ReviewError, read_review, review_path, write_review


def make_review() -> Review:
    demo = DemoReview(
        "demo_0", 40, [9, 19, 39], ["reach", "grasp", "carry"], ["t/demo_0/kf_00_0009.png"], "t/demo_0.rrd"
    )
    return Review(
        "LIBERO-Object",
        0,
        "task",
        "coarse",
        "/src.hdf5",
        "/out.hdf5",
        "libero_object/task_demo.hdf5",
        4,
        ["reach", "grasp", "carry"],
        [demo],
    )


def test_round_trip_and_an_edit(tmp_path):
    path = review_path(tmp_path, "libero_object/task_demo.hdf5")
    assert path == tmp_path / "libero_object" / "task.review.json"
    write_review(path, make_review())
    assert read_review(path) == make_review()
    body = json.loads(path.read_text())
    body["demos"][0]["keyframes"] = [9, 39]
    body["demos"][0]["instructions"] = ["reach", "carry it"]
    path.write_text(json.dumps(body))
    edited = read_review(path).demos[0]
    assert edited.keyframes == [9, 39] and edited.instructions == ["reach", "carry it"]


@pytest.mark.parametrize(
    ("edit", "message"),
    [
        (lambda b: b["demos"][0].update(keyframes=[9, 19, 38]), "end at the last step 39"),
        (lambda b: b["demos"][0].update(instructions=["reach"]), "one instruction per keyframe"),
        (lambda b: b["demos"][0].update(instructions=["a", "", "c"]), "non-empty"),
        (lambda b: b["demos"][0].update(extra=1), "unexpected keyword"),
        (lambda b: b.pop("vocabulary"), "missing the fields"),
        (lambda b: b.update(format="other"), "expected format"),
    ],
)
def test_bad_edits_are_refused_with_the_reason(tmp_path, edit, message):
    path = tmp_path / "r.review.json"
    write_review(path, make_review())
    body = json.loads(path.read_text())
    edit(body)
    path.write_text(json.dumps(body))
    with pytest.raises(ReviewError, match=message):
        read_review(path)


def test_unreadable_files(tmp_path):
    with pytest.raises(ReviewError, match="no such review file"):
        read_review(tmp_path / "missing.json")
    (tmp_path / "bad.json").write_text("{")
    with pytest.raises(ReviewError, match="not valid JSON"):
        read_review(tmp_path / "bad.json")
