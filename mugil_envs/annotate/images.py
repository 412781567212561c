"""Frames as a person sees them: upright, and as PNG files (thumbnails) or bytes (chat requests)."""

from __future__ import annotations

import os

import numpy as np

from mugil_envs.frames import flip, png_bytes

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


def write_png(path: str | os.PathLike, frame: np.ndarray) -> None:
    """Write one frame as a PNG file."""
    with open(path, "wb") as f:
        f.write(png_bytes(frame))
