"""Frames as a person sees them: upright orientation and PNG bytes (thumbnails, chat requests)."""

from __future__ import annotations

import io
import os

import numpy as np

from mugil_envs.frames import flip

__all__ = ["png_bytes", "upright", "write_png"]


def upright(frames: np.ndarray, image_flip: str | None) -> np.ndarray:
    """Undo a demo file's stored orientation.

    Args:
        frames: (..., H, W, 3) uint8 frames as stored.
        image_flip: the file's ``image_flip`` attr; official files have none and store
            robosuite's OpenGL order (vertically flipped), as ours do with ``"vertical"``.

    Returns:
        The frames upright (a view).
    """
    return flip(frames, image_flip or "vertical")


def png_bytes(frame: np.ndarray) -> bytes:
    """PNG encoding of one (H, W, 3) uint8 frame (matplotlib's writer, no pyplot)."""
    from matplotlib.image import imsave

    frame = np.asarray(frame)
    if frame.ndim != 3 or frame.shape[2] != 3 or frame.dtype != np.uint8:
        raise ValueError(f"expected an (H, W, 3) uint8 frame, got {frame.shape} {frame.dtype}")
    buffer = io.BytesIO()
    imsave(buffer, frame, format="png")
    return buffer.getvalue()


def write_png(path: str | os.PathLike, frame: np.ndarray) -> None:
    """Write one frame as a PNG file."""
    with open(path, "wb") as f:
        f.write(png_bytes(frame))
