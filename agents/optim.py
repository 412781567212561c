"""MDT's optimisation helpers: the tri-stage learning-rate schedule and EMA weights."""

from __future__ import annotations

import copy
import math

import torch
from torch import nn

__all__ = ["EMA", "make_optimizer", "tri_stage_factor"]


def make_optimizer(model: nn.Module, config) -> torch.optim.AdamW:
    """MDT's AdamW over every parameter (``config``: ``lr``, ``betas``, ``weight_decay``), one fused kernel per tensor.

    PyTorch's ``fused=True``, on CPUs and GPUs: the same update, 3x faster than the per-op loop on a CPU.
    """
    return torch.optim.AdamW(
        model.parameters(), lr=config.lr, betas=config.betas, weight_decay=config.weight_decay, fused=True
    )


def tri_stage_factor(
    step: int, total: int, phases: tuple[float, float, float], init_scale: float, final_scale: float
) -> float:
    """LR multiplier at ``step`` of MDT's ``TriStageLRScheduler``.

    Linear warm-up from ``init_scale`` to 1 over ``phases[0] * total`` steps, hold 1 for
    ``phases[1] * total``, cosine decay to ``final_scale`` over ``phases[2] * total``, then hold.
    """
    warm, hold = int(phases[0] * total), int(phases[1] * total)
    decay = max(1, total - warm - hold)
    if step < warm:
        return init_scale + (1.0 - init_scale) * step / warm
    if step < warm + hold:
        return 1.0
    progress = min(1.0, (step - warm - hold) / decay)
    return final_scale + (1.0 - final_scale) * 0.5 * (1.0 + math.cos(math.pi * progress))


class EMA:
    """Exponential moving average of a module's parameters (buffers copied), MDT's warm-up decay.

    ``decay(step) = min(max_decay, 1 - (1 + step) ** (-2/3))``.

    Args:
        model: the module being trained.
        max_decay: the decay cap (MDT: 0.9999).
    """

    def __init__(self, model: nn.Module, max_decay: float = 0.9999):
        self.max_decay = max_decay
        self.module = copy.deepcopy(model).eval().requires_grad_(False)

    def decay(self, step: int) -> float:
        """The decay used at optimiser step ``step``."""
        return min(self.max_decay, 1.0 - (1.0 + step) ** (-2.0 / 3.0))

    @torch.no_grad()
    def update(self, model: nn.Module, step: int) -> None:
        """Move the average towards ``model`` after optimiser step ``step``."""
        weight = 1.0 - self.decay(step)
        for avg, new in zip(self.module.parameters(), model.parameters(), strict=True):
            avg.lerp_(new.detach(), weight)
        for avg, new in zip(self.module.buffers(), model.buffers(), strict=True):
            avg.copy_(new)
