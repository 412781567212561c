"""Per-key affine normalisation whose statistics live in the policy's ``state_dict``.

MDT normalises no actions (LIBERO's are already in [-1, 1]) and feeds images through fixed CLIP
statistics; what needs fitted statistics are the low-dimensional inputs of ``obs_mode="state"``
(``proprio``, ``state``). Fit with ``policy.normalizer.fit(dataset.low_dim_arrays())``; the
buffers then travel in every checkpoint.
"""

from __future__ import annotations

import numpy as np
import torch
from torch import nn

__all__ = ["Normalizer"]


class Normalizer(nn.Module):
    """``normalize(key, x) = (x - mean) / std`` per feature, with ``std`` floored at ``min_std``.

    Args:
        dims: key -> feature width; buffers start as the identity (mean 0, std 1).
        min_std: floor on fitted standard deviations (constant or padded features stay finite).
    """

    def __init__(self, dims: dict[str, int], min_std: float = 1e-2):
        super().__init__()
        self.keys = tuple(dims)
        self.min_std = min_std
        for key, dim in dims.items():
            self.register_buffer(f"{key}_mean", torch.zeros(dim))
            self.register_buffer(f"{key}_std", torch.ones(dim))

    def fit(self, arrays: dict[str, np.ndarray]) -> None:
        """Set the statistics from ``(N, dim)`` arrays, one per key."""
        missing = set(self.keys) - set(arrays)
        if missing:
            raise ValueError(f"normalizer needs arrays for {sorted(self.keys)}, missing {sorted(missing)}")
        for key in self.keys:
            data = torch.as_tensor(np.asarray(arrays[key], np.float64))
            mean = getattr(self, f"{key}_mean")
            if data.ndim != 2 or data.shape[1] != len(mean):
                raise ValueError(f"normalizer '{key}': expected shape (N, {len(mean)}), got {tuple(data.shape)}")
            mean.copy_(data.mean(0))
            getattr(self, f"{key}_std").copy_(data.std(0).clamp_min(self.min_std))

    def normalize(self, key: str, x: torch.Tensor) -> torch.Tensor:
        """``(..., dim)`` raw -> normalised."""
        return (x - getattr(self, f"{key}_mean")) / getattr(self, f"{key}_std")

    def unnormalize(self, key: str, x: torch.Tensor) -> torch.Tensor:
        """Inverse of :meth:`normalize`."""
        return x * getattr(self, f"{key}_std") + getattr(self, f"{key}_mean")
