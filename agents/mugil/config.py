"""MuGIL's configuration: MDT's plus the mixed language strategy and the subtask-aware loss."""

from __future__ import annotations

from dataclasses import dataclass, fields

from agents.data import FINE_KINDS, check_language_ratios
from agents.mdt.config import MDTConfig

__all__ = ["MUGIL_FIELDS", "SAL_INPUTS", "MuGILConfig"]

SAL_INPUTS = ("pooled", "observation")


@dataclass
class MuGILConfig(MDTConfig):
    """MDT's fields (same presets) plus MuGIL's; the defaults are the paper's."""

    language_ratios: tuple[float, float, float] = (0.6, 0.1, 0.3)
    """Per-timestep language mode sampling ratio p_coarse : p_fine : p_both (paper: 0.6 : 0.1 : 0.3; sums to 1)."""
    fine_kind: str = "semantic"
    """``semantic`` fine instructions, or the paper's ``non_semantic`` ablation "Task k. Step j"."""
    sal_weight: float = 0.2
    """lambda of the subtask-aware loss (paper: 0.2); 0 gives the paper's "mixed language only" row."""
    sal_input: str = "pooled"
    """What the stage head reads: ``pooled`` = the mean of all encoder output tokens (the paper), or
    ``observation`` = the mean of the observation tokens only, without the language goal's token."""

    def __post_init__(self) -> None:
        super().__post_init__()
        self.language_ratios = check_language_ratios(self.language_ratios)
        if self.fine_kind not in FINE_KINDS:
            raise ValueError(f"fine_kind must be one of {list(FINE_KINDS)}, got {self.fine_kind!r}")
        if self.sal_input not in SAL_INPUTS:
            raise ValueError(f"sal_input must be one of {list(SAL_INPUTS)}, got {self.sal_input!r}")
        if self.sal_weight < 0:
            raise ValueError(f"sal_weight must be >= 0, got {self.sal_weight}")


MUGIL_FIELDS: tuple[str, ...] = tuple(
    f.name for f in fields(MuGILConfig) if f.name not in {g.name for g in fields(MDTConfig)}
)
"""The config fields MuGIL adds to MDT's: the paper's ablation axes, as result files echo them."""
