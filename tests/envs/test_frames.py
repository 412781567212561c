"""One orientation convention (``mugil_envs.frames.flip``) for the env, demo files, annotation and openpi."""

import numpy as np
import pytest

from mugil_envs.annotate.images import upright
from mugil_envs.constants import IMAGE_FLIPS
from mugil_envs.frames import flip


@pytest.fixture
def frame():
    return np.random.default_rng(0).integers(0, 256, (2, 5, 7, 3), dtype=np.uint8)  # (T, H, W, 3), H != W


@pytest.mark.parametrize("image_flip", IMAGE_FLIPS)
def test_each_flip_undoes_itself_and_the_annotators_upright_undoes_a_stored_flip(frame, image_flip):
    stored = flip(frame, image_flip)
    assert stored.shape == frame.shape
    np.testing.assert_array_equal(flip(stored, image_flip), frame)
    np.testing.assert_array_equal(upright(stored, image_flip), frame)


def test_the_flips_are_the_documented_orientations(frame):
    raw = flip(frame, "vertical")  # robosuite's OpenGL order: upside down
    np.testing.assert_array_equal(raw, frame[:, ::-1])
    rotated = np.rot90(raw, 2, axes=(1, 2))  # openpi / OpenVLA / LeRobot LIBERO: the raw frame turned 180 degrees
    np.testing.assert_array_equal(flip(frame, "horizontal"), rotated)
    np.testing.assert_array_equal(upright(raw, None), frame)  # a file without the attr is an official one
    with pytest.raises(ValueError, match="image_flip must be one of"):
        flip(frame, "diagonal")


def test_png_round_trips_a_frame_and_refuses_what_is_not_one(frame):
    from mugil_envs.frames import from_png, png_bytes

    data = png_bytes(frame[0])
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    np.testing.assert_array_equal(from_png(data), frame[0])
    with pytest.raises(ValueError, match=r"expected an \(H, W, 3\) uint8 frame"):
        png_bytes(frame[0].astype(np.float32))
