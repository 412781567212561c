"""Frame orientation: what ``image_flip`` means, in one place.

Every frame the env returns, and every frame a demo file stores, is an *upright* frame (what a
person sees) flipped as its ``image_flip`` says (:data:`mugil_envs.constants.IMAGE_FLIPS`):

* ``"none"``: upright;
* ``"vertical"``: upside down, robosuite's raw OpenGL order, as official LIBERO HDF5 files store it
  (a demo file without the attr is taken to be ``"vertical"``);
* ``"horizontal"``: mirrored left-right, which is the raw frame rotated 180 degrees: the orientation
  of OpenVLA, OFT, openpi's LIBERO client and the LeRobot LIBERO datasets.

Each flip is its own inverse, so :func:`flip` both applies and undoes one.
"""

from __future__ import annotations

import numpy as np

from mugil_envs.constants import IMAGE_FLIPS

__all__ = ["flip"]


def flip(frames: np.ndarray, image_flip: str) -> np.ndarray:
    """``frames`` (``(..., H, W, 3)``) flipped as ``image_flip`` says, as a view; applying it twice is the identity."""
    if image_flip == "none":
        return frames
    if image_flip == "vertical":
        return frames[..., ::-1, :, :]
    if image_flip == "horizontal":
        return frames[..., :, ::-1, :]
    raise ValueError(f"image_flip must be one of {IMAGE_FLIPS}, got {image_flip!r}")
