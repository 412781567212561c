"""Rerun recordings: the .rrd a Recording writes opens with the rerun SDK and holds the logged entities."""

import numpy as np
import pytest

from mugil_envs.viz import Recording


def test_a_recording_holds_frames_path_stages_instructions_keyframes_and_success(tmp_path, read_rrd):
    path = tmp_path / "episode.rrd"
    with Recording(path, name="unit") as rec:
        for t in range(6):
            rec.set_step(t)
            rec.log_frames({"agentview": np.full((8, 8, 3), 10 * t, np.uint8)})
            rec.log_ee([0.1 * t, 0.0, 1.0])
            rec.log_stage(t // 3, flags=[t >= 2, t >= 5])
            rec.log_instruction("reach" if t < 3 else "grasp")
            if t == 2:
                rec.log_keyframe("keyframe 0")
            rec.log_success(t == 5)
    data = read_rrd(path)
    assert {
        "/camera/agentview",
        "/world/ee",
        "/world/ee_path",
        "/stage/index",
        "/stage/flags/1",
        "/keyframes",
        "/instruction/fine",
        "/success",
    } <= set(data)
    assert data["/camera/agentview"]["step"] == list(range(6))
    assert data["/instruction/fine"]["TextLog:text"] == [["reach"], ["grasp"]]  # logged on change only
    assert data["/instruction/fine"]["step"] == [0, 3]
    assert data["/keyframes"]["step"] == [2]
    assert [v[0] for v in data["/stage/flags/1"]["Scalars:scalars"]] == [0, 0, 0, 0, 0, 1]
    (strip,) = data["/world/ee_path"]["LineStrips3D:strips"][0]
    assert len(strip) == 6 and strip[-1] == pytest.approx([0.5, 0.0, 1.0])


def test_raw_frames_and_bad_quality(tmp_path, read_rrd):
    with Recording(tmp_path / "raw.rrd", jpeg_quality=None) as rec:
        rec.set_step(0)
        rec.log_frames({"wrist": np.zeros((4, 4, 3), np.uint8)})
    assert "Image:buffer" in read_rrd(tmp_path / "raw.rrd")["/camera/wrist"]
    with pytest.raises(ValueError, match="jpeg_quality"):
        Recording(tmp_path / "x.rrd", jpeg_quality=0)
