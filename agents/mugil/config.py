"""MuGIL's configuration: MDT's plus the mixed language strategy and the subtask-aware loss."""

from __future__ import annotations

from dataclasses import dataclass

from agents.data import FINE_KINDS, check_language_ratios
from agents.mdt.config import MDTConfig

__all__ = ["MuGILConfig"]


@dataclass
class MuGILConfig(MDTConfig):
    """MDT's fields (same presets) plus MuGIL's; the defaults are the paper's."""

    language_ratios: tuple[float, float, float] = (0.6, 0.1, 0.3)
    """Per-timestep language mode sampling ratio p_coarse : p_fine : p_both (paper: 0.6 : 0.1 : 0.3; sums to 1)."""
    fine_kind: str = "semantic"
    """``semantic`` fine instructions, or the paper's ``non_semantic`` ablation "Task k. Step j"."""
    sal_weight: float = 0.2
    """lambda of the subtask-aware loss (paper: 0.2); 0 gives the paper's "mixed language only" row."""

    def __post_init__(self) -> None:
        super().__post_init__()
        self.language_ratios = check_language_ratios(self.language_ratios)
        if self.fine_kind not in FINE_KINDS:
            raise ValueError(f"fine_kind must be one of {list(FINE_KINDS)}, got {self.fine_kind!r}")
        if self.sal_weight < 0:
            raise ValueError(f"sal_weight must be >= 0, got {self.sal_weight}")
