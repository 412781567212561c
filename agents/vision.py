"""Image encoder and image preprocessing shared by training and acting.

:class:`ResNet18GN` is MDT's ``BesoResNetEncoder``: torchvision's ResNet-18 layout trained from
scratch, every BatchNorm replaced by ``GroupNorm(C // 16, C)``, global average pool kept, the
classifier replaced by ``Linear(512 -> latent)``. It is written here because torchvision does not
import in this environment; with ``width=64`` its trunk has torchvision's 11,176,512 parameters.

:func:`prepare_images` is the one image pipeline (MDT's LIBERO transforms): uint8 frames ->
resize -> random shift (training only) -> [0, 1] -> CLIP mean/std.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import nn

__all__ = ["CLIP_MEAN", "CLIP_STD", "ResNet18GN", "prepare_images", "random_shift"]

CLIP_MEAN = (0.48145466, 0.4578275, 0.40821073)
CLIP_STD = (0.26862954, 0.26130258, 0.27577711)


def _group_norm(channels: int) -> nn.GroupNorm:
    return nn.GroupNorm(max(1, channels // 16), channels)


class _BasicBlock(nn.Module):
    def __init__(self, cin: int, cout: int, stride: int):
        super().__init__()
        self.conv1 = nn.Conv2d(cin, cout, 3, stride, 1, bias=False)
        self.norm1 = _group_norm(cout)
        self.conv2 = nn.Conv2d(cout, cout, 3, 1, 1, bias=False)
        self.norm2 = _group_norm(cout)
        self.downsample = None
        if stride != 1 or cin != cout:
            self.downsample = nn.Sequential(nn.Conv2d(cin, cout, 1, stride, bias=False), _group_norm(cout))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        out = F.relu(self.norm1(self.conv1(x)))
        out = self.norm2(self.conv2(out))
        return F.relu(out + (x if self.downsample is None else self.downsample(x)))


class ResNet18GN(nn.Module):
    """ResNet-18 with GroupNorm, from scratch: ``(B, 3, H, W)`` float -> ``(B, out_dim)``.

    Args:
        out_dim: width of the final linear projection (MDT: 512).
        width: channels of the first stage; 64 is ResNet-18, smaller values give a narrow
            variant for CPU presets (stages have width, 2, 4 and 8 times that).
    """

    def __init__(self, out_dim: int = 512, width: int = 64):
        super().__init__()
        self.stem = nn.Sequential(
            nn.Conv2d(3, width, 7, 2, 3, bias=False), _group_norm(width), nn.ReLU(), nn.MaxPool2d(3, 2, 1)
        )
        layers, cin = [], width
        for i, stride in enumerate((1, 2, 2, 2)):
            cout = width * 2**i
            layers += [_BasicBlock(cin, cout, stride), _BasicBlock(cout, cout, 1)]
            cin = cout
        self.layers = nn.Sequential(*layers)
        self.proj = nn.Linear(cin, out_dim)
        for m in self.modules():  # torchvision's ResNet init
            if isinstance(m, nn.Conv2d):
                nn.init.kaiming_normal_(m.weight, mode="fan_out", nonlinearity="relu")

    def forward(self, images: torch.Tensor) -> torch.Tensor:
        """``(B, 3, H, W)`` normalised images -> ``(B, out_dim)``."""
        return self.proj(self.layers(self.stem(images)).mean(dim=(2, 3)))


def _shift_indices(b: int, h: int, w: int, pad: int, device: torch.device) -> tuple[torch.Tensor, ...]:
    """Gather indices of :func:`random_shift`: replicate padding is a clamp of the source row and column."""
    oy = torch.randint(0, 2 * pad + 1, (b, 1), device=device)
    ox = torch.randint(0, 2 * pad + 1, (b, 1), device=device)
    rows = (oy - pad + torch.arange(h, device=device)).clamp_(0, h - 1)[:, :, None]  # (B, H, 1)
    cols = (ox - pad + torch.arange(w, device=device)).clamp_(0, w - 1)[:, None, :]  # (B, 1, W)
    return torch.arange(b, device=device)[:, None, None], rows, cols


def _shift_frames(frames: torch.Tensor, pad: int) -> torch.Tensor:
    """:func:`random_shift` of uint8 ``(B, H, W, C)`` frames, with the same draws: pad once, then slice each frame.

    3x faster than the gather for a batch of 64 on a CPU.
    """
    b, h, w, _ = frames.shape
    oy = torch.randint(0, 2 * pad + 1, (b, 1), device=frames.device).flatten().tolist()
    ox = torch.randint(0, 2 * pad + 1, (b, 1), device=frames.device).flatten().tolist()
    rows = torch.arange(-pad, h + pad, device=frames.device).clamp_(0, h - 1)
    cols = torch.arange(-pad, w + pad, device=frames.device).clamp_(0, w - 1)
    padded = frames.index_select(1, rows).index_select(2, cols)  # replicate padding
    return torch.stack([padded[i, y : y + h, x : x + w] for i, (y, x) in enumerate(zip(oy, ox, strict=True))])


def random_shift(images: torch.Tensor, pad: int) -> torch.Tensor:
    """DrQ's ``RandomShiftsAug``: replicate-pad by ``pad`` and crop back at a random integer offset per image.

    Args:
        images: ``(B, C, H, W)``, any dtype.
        pad: maximal shift in pixels (offsets are uniform in ``[0, 2 * pad]``).

    Returns:
        ``(B, C, H, W)``; integer shifts, so pixel values are copied exactly.
    """
    if pad <= 0:
        return images
    b, _, h, w = images.shape
    batch, rows, cols = _shift_indices(b, h, w, pad, images.device)
    return images.permute(0, 2, 3, 1)[batch, rows, cols].permute(0, 3, 1, 2)


def prepare_images(frames: torch.Tensor, size: int, shift_pad: int = 0) -> torch.Tensor:
    """uint8 frames -> CLIP-normalised float images for the encoders.

    Args:
        frames: uint8 ``(B, H, W, 3)`` upright frames.
        size: output side (bilinear resize, antialiased when shrinking; none when equal).
        shift_pad: random-shift augmentation pad (0 = none, as at evaluation).

    Returns:
        float32 ``(B, 3, size, size)``.
    """
    if frames.ndim != 4 or frames.shape[-1] != 3:
        raise ValueError(f"expected uint8 frames (B, H, W, 3), got shape {tuple(frames.shape)}")
    if frames.shape[1:3] == (size, size) and shift_pad > 0:  # shift the uint8 frames: a quarter of the bytes
        frames = _shift_frames(frames, shift_pad)
        shift_pad = 0
    images = frames.permute(0, 3, 1, 2).float() / 255.0
    if images.shape[-2:] != (size, size):
        images = F.interpolate(images, (size, size), mode="bilinear", antialias=size < images.shape[-1])
    images = random_shift(images, shift_pad)
    mean = images.new_tensor(CLIP_MEAN).view(1, 3, 1, 1)
    std = images.new_tensor(CLIP_STD).view(1, 3, 1, 1)
    return (images - mean) / std
