"""Per-step labels from keyframes: segment boundaries, merging, the S-way stage classes."""

import numpy as np
import pytest

from mugil_envs.annotate.assign import (
    check_keyframes,
    first_segment_of_class,
    keyframes_of,
    merge_segments,
    segment_index,
    stage_labels,
)


def test_each_keyframe_ends_its_segment():
    seg = segment_index([2, 5, 9], 10)
    np.testing.assert_array_equal(seg, [0, 0, 0, 1, 1, 1, 2, 2, 2, 2])
    assert seg.dtype == np.int16
    np.testing.assert_array_equal(keyframes_of(seg), [2, 5, 9])
    np.testing.assert_array_equal(segment_index([0, 9], 10)[:2], [0, 1])  # a one-step first segment


def test_keyframes_of_a_sequence_that_goes_back():
    np.testing.assert_array_equal(keyframes_of(np.array([0, 0, 1, 1, 0, 0, 1, 2])), [1, 3, 5, 6, 7])


@pytest.mark.parametrize("bad", [[], [3, 3, 9], [5, 2, 9], [2, 5, 8], [-1, 9], [2.0, 9.0]])
def test_bad_keyframes_are_refused(bad):
    with pytest.raises(ValueError, match="keyframes"):
        check_keyframes(bad, 10)


def test_merging_joins_neighbours_with_one_instruction():
    kf, ins = merge_segments([3, 6, 8, 12, 15], ["a", "a", "b", "b", "a"])
    np.testing.assert_array_equal(kf, [6, 12, 15])
    assert ins == ["a", "b", "a"]
    with pytest.raises(ValueError, match="one instruction per segment"):
        merge_segments([3, 6], ["a"])


def test_stage_classes_map_more_segments_onto_s_in_time_order():
    seg = np.repeat(np.arange(8), 3)
    np.testing.assert_array_equal(np.unique(stage_labels(seg, 8, 4)), [0, 1, 2, 3])
    np.testing.assert_array_equal(stage_labels(np.arange(8), 8, 4), [0, 0, 1, 1, 2, 2, 3, 3])
    np.testing.assert_array_equal(stage_labels(np.arange(6), 6, 4), [0, 0, 1, 2, 2, 3])
    np.testing.assert_array_equal(stage_labels(np.arange(3), 3, 4), [0, 1, 2])  # fewer: class 3 unused
    labels = stage_labels(np.arange(11), 11, 4)
    assert np.all(np.diff(labels) >= 0) and labels[0] == 0 and labels[-1] == 3
    with pytest.raises(ValueError, match=r"\[0, 3\)"):
        stage_labels(np.arange(4), 3, 4)


@pytest.mark.parametrize("num_segments", range(1, 11))
def test_a_stage_class_maps_back_to_the_first_stage_of_its_range(num_segments):
    """``predicted`` language: class s -> the earliest segment that ``stage_labels`` gives class s."""
    labels = stage_labels(np.arange(num_segments), num_segments, num_classes=4)
    for s in range(4):
        j = first_segment_of_class(s, num_segments, 4)
        if s in labels:
            assert labels[j] == s and (j == 0 or labels[j - 1] < s)  # in the range, and its first step
        else:  # K < S: classes K..S-1 never occur; they map to the last segment
            assert j == num_segments - 1
    if num_segments == 8:  # LIBERO-10's two-object tasks: class 1 covers carry + place of the first object
        assert [first_segment_of_class(s, 8) for s in range(4)] == [0, 2, 4, 6]
    with pytest.raises(ValueError, match="stage_class must lie in"):
        first_segment_of_class(4, num_segments, 4)
