"""Keyframe detection on hand-made trajectories: the ARM/PerAct heuristic and the added cues."""

import numpy as np
import pytest

from mugil_envs.annotate.keyframes import (
    KeyframeParams,
    Kinematics,
    departures,
    detect_keyframes,
    gripper_closed_from_actions,
    gripper_closed_from_state,
    joint_velocities,
    keypoint_discovery,
    vertical_changes,
)


def moving(t: int, still: range = range(0)) -> np.ndarray:
    v = np.full((t, 7), 0.5)
    v[list(still)] = 0.0
    return v


def test_finite_difference_velocities_at_20_hz():
    q = np.outer(np.arange(10), np.linspace(0.01, 0.07, 7))  # rad per step
    v = joint_velocities(q, hz=20.0)
    np.testing.assert_allclose(v, np.tile(np.linspace(0.2, 1.4, 7), (10, 1)))  # rad/s, ends included
    q2 = np.zeros((5, 7))
    q2[:, 0] = [0, 0, 1, 1, 1]
    np.testing.assert_allclose(joint_velocities(q2, 10.0)[:, 0], [0, 5, 5, 0, 0])  # central, one-sided ends
    with pytest.raises(ValueError, match="T >= 2"):
        joint_velocities(np.zeros((1, 7)))


def test_a_stop_fires_then_waits_out_the_refractory_buffer():
    open_ = np.ones(30, bool)
    assert keypoint_discovery(moving(30, range(10, 21)), open_) == [10, 15, 20, 29]
    assert keypoint_discovery(moving(30, range(10, 21)), open_, refractory=0) == list(range(10, 21)) + [29]
    assert keypoint_discovery(moving(30), open_) == [29]  # never stopped: only the last frame


def test_stopping_delta_is_an_inclusive_bound_on_every_joint():
    v = moving(20)
    v[8] = 0.1
    assert keypoint_discovery(v, np.ones(20, bool), stopping_delta=0.1) == [8, 19]
    v[8, 3] = 0.11
    assert keypoint_discovery(v, np.ones(20, bool), stopping_delta=0.1) == [19]
    assert keypoint_discovery(v, np.ones(20, bool), stopping_delta=0.01) == [19]


def test_gripper_toggles_are_keyframes_and_silence_stops_around_them():
    open_ = np.ones(30, bool)
    open_[12:] = False
    kf = keypoint_discovery(moving(30, range(30)), open_, refractory=0)
    assert 12 in kf and 29 in kf
    assert [k for k in kf if 10 <= k <= 15] == [10, 12, 14, 15]  # 11 and 13 see the toggle in their window


def test_last_two_consecutive_keyframes_drop_the_second_to_last():
    open_ = np.ones(20, bool)
    open_[18:] = False  # toggle at 18, last frame 19
    assert keypoint_discovery(moving(20), open_) == [19]
    open_[16:] = False
    assert keypoint_discovery(moving(20), open_) == [16, 19]


def test_negative_indices_do_not_wrap_to_the_episode_end():
    open_ = np.ones(12, bool)
    open_[-3:] = False  # ARM reads these at i = 0, 1, sees a "toggle" and adds a stop at 2
    assert keypoint_discovery(moving(12, range(0, 4)), open_) == [9, 11]  # frame 0 stops, silently


def test_gripper_state_from_actions_and_from_fingers():
    actions = np.zeros((6, 7))
    actions[:, -1] = [-1, -1, 1, 1, -1, -1]
    np.testing.assert_array_equal(gripper_closed_from_actions(actions), [0, 0, 1, 1, 0, 0])
    gap = np.array([0.08, 0.08, 0.078, 0.074, 0.063, 0.063, 0.076, 0.079, 0.08, 0.08])  # closes on a 6 cm object
    closed = gripper_closed_from_state(np.stack([gap / 2, -gap / 2], 1), margin=0.004)
    np.testing.assert_array_equal(closed, [0, 0, 0, 1, 1, 1, 1, 0, 0, 0])  # hysteresis: reopens above 0.078
    with pytest.raises(ValueError, match=r"\(T, 2\)"):
        gripper_closed_from_state(np.zeros((5, 3)))


def test_departures_and_vertical_changes():
    speed = np.array([1, 0, 0, 1, 1, 0, 1, 0])
    assert departures(speed, 0.1) == [2, 5]  # a stop at the last frame is not departed from
    z = np.concatenate([np.linspace(0, 0.1, 11), np.full(5, 0.1), np.linspace(0.1, 0.0, 11)[1:]])  # up, level, down
    assert vertical_changes(z, hz=20.0, vertical_speed=0.02) == [10, 14]  # last frame up, last frame level


def test_detect_keyframes_gives_segment_ends():
    t = 40
    q = np.cumsum(moving(t, range(15, 25)) / 20, axis=0)
    ee = np.zeros((t, 3))
    closed = np.zeros(t, bool)
    closed[18:] = True
    kin = Kinematics.from_arrays(q, ee, closed)
    arm_only = KeyframeParams(departures=False, vertical_changes=False)
    kf = detect_keyframes(kin, arm_only)
    assert 17 in kf and 18 not in kf  # the toggle at 18 ends the segment before it
    assert kf[-1] == t - 1 and np.all(np.diff(kf) > 0) and kf.dtype == np.int32
    assert (
        23 in detect_keyframes(kin) and 23 not in kf
    )  # the departure: last still frame (velocity by central differences)


def test_params_are_validated():
    with pytest.raises(ValueError, match="gripper_source"):
        KeyframeParams(gripper_source="command")
    with pytest.raises(ValueError, match="positive"):
        KeyframeParams(stopping_delta=0)
    with pytest.raises(ValueError, match="refractory"):
        KeyframeParams(refractory=-1)
