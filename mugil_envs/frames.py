"""Frames: what ``image_flip`` means, and PNG bytes, in one place.

Every frame the env returns, and every frame a demo file stores, is an *upright* frame (what a
person sees) flipped as its ``image_flip`` says (:data:`mugil_envs.constants.IMAGE_FLIPS`):

* ``"none"``: upright;
* ``"vertical"``: upside down, robosuite's raw OpenGL order, as official LIBERO HDF5 files store it
  (a demo file without the attr is taken to be ``"vertical"``);
* ``"horizontal"``: mirrored left-right, which is the raw frame rotated 180 degrees: the orientation
  of OpenVLA, OFT, openpi's LIBERO client and the LeRobot LIBERO datasets.

Each flip is its own inverse, so :func:`flip` both applies and undoes one.

:func:`png_bytes` and :func:`from_png` encode and decode one RGB frame (Pillow), for annotation
thumbnails, chat requests and LeRobot's image features alike.
"""

from __future__ import annotations

import io

import numpy as np

from mugil_envs.constants import IMAGE_FLIPS

__all__ = ["flip", "from_png", "png_bytes"]


def flip(frames: np.ndarray, image_flip: str) -> np.ndarray:
    """``frames`` (``(..., H, W, 3)``) flipped as ``image_flip`` says, as a view; applying it twice is the identity."""
    if image_flip == "none":
        return frames
    if image_flip == "vertical":
        return frames[..., ::-1, :, :]
    if image_flip == "horizontal":
        return frames[..., :, ::-1, :]
    raise ValueError(f"image_flip must be one of {IMAGE_FLIPS}, got {image_flip!r}")


def png_bytes(frame: np.ndarray, compress_level: int = 1) -> bytes:
    """One ``(H, W, 3)`` uint8 frame as RGB PNG bytes."""
    from PIL import Image

    frame = np.asarray(frame)
    if frame.ndim != 3 or frame.shape[2] != 3 or frame.dtype != np.uint8:
        raise ValueError(f"expected an (H, W, 3) uint8 frame, got {frame.shape} {frame.dtype}")
    buffer = io.BytesIO()
    Image.fromarray(np.ascontiguousarray(frame)).save(buffer, format="PNG", compress_level=compress_level)
    return buffer.getvalue()


def from_png(data: bytes) -> np.ndarray:
    """PNG bytes as an ``(H, W, 3)`` uint8 frame."""
    from PIL import Image

    return np.asarray(Image.open(io.BytesIO(data)).convert("RGB"))
