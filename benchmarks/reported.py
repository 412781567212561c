"""The paper's own success rates, shown on the leaderboard as *reported* rows (never pooled with measured ones).

Source: Y.-P. Chiu and W.-T. Chu, "Multi-Granularity Language-Guided Imitation Learning via
Instruction Decomposition" (MuGIL), Sec. IV: Table II (success rates on the LIBERO suites),
Table III (semantic vs non-semantic fine language) and Table IV (language-mode sampling ratios).
Their protocol (Sec. IV-A): 20 demonstrations per task for training, 20 rollouts per task, the
mean success rate over a suite's tasks, static-camera images at 224 x 224, the final checkpoint
of 50 epochs. Column order as in the paper: LIBERO-Goal, -Object, -Spatial, -10.

Each row's ``config`` uses the keys measured runs echo, i.e. the fields of
:class:`agents.mugil.config.MuGILConfig` (``language_ratios`` as coarse, fine, both;
``sal_weight``, the paper's lambda; ``fine_kind``), so ablation tables line both up.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from agents.mugil.config import MUGIL_FIELDS
from mugil_envs.tasks.suites import EVAL_SUITES

__all__ = ["ABLATIONS", "PAPER", "REPORTED", "ReportedRow", "rows_for"]

PAPER = 'Y.-P. Chiu and W.-T. Chu, "Multi-Granularity Language-Guided Imitation Learning via Instruction Decomposition"'

_TITLES = {
    "fine_kind": "Semantic vs non-semantic fine language",
    "language_ratios": "Language-mode sampling ratios (coarse : fine : both)",
    "sal_weight": "Subtask-aware loss (SAL) on / off",
    "sal_input": "What the SAL head reads (pooled tokens / observation tokens)",
}
ABLATIONS = {key: _TITLES[key] for key in MUGIL_FIELDS}
"""Config keys the leaderboard builds ablation tables for -> table title: every field MuGIL's config
adds to MDT's (a new field without a title here fails at import, so the keys cannot drift)."""


@dataclass(frozen=True)
class ReportedRow:
    """One row of a paper table.

    Attributes:
        method: the row name, e.g. ``"MuGIL (mixed language + SAL)"``.
        table: where it is printed, e.g. ``"Table II"``.
        success: per suite, the success rate in percent as printed.
        stated_average: the paper's ``Avg.`` column as printed.
        config: the settings the row stands for, in measured runs' config keys.
        ablations: the ablation tables (keys of :data:`ABLATIONS`) the row belongs to.
    """

    method: str
    table: str
    success: dict[str, float]
    stated_average: float
    config: dict[str, Any] = field(default_factory=dict)
    ablations: tuple[str, ...] = ()

    @property
    def average(self) -> float:
        """Mean of the four suites' rates (the paper's ``Avg.``, before its rounding)."""
        return sum(self.success[s] for s in EVAL_SUITES) / len(EVAL_SUITES)


def _row(method, table, goal, obj, spatial, ten, avg, config, ablations=()) -> ReportedRow:
    success = dict(zip(EVAL_SUITES, (goal, obj, spatial, ten), strict=True))
    return ReportedRow(method, table, success, avg, config, ablations)


_MUGIL = {"language_ratios": [0.6, 0.1, 0.3], "fine_kind": "semantic"}

REPORTED: tuple[ReportedRow, ...] = (
    _row("MDT", "Table II", 63.0, 88.0, 73.5, 48.0, 68.13, {"language_ratios": [1.0, 0.0, 0.0], "sal_weight": 0.0}),
    _row(
        "MuGIL (mixed language)",
        "Table II",
        70.0,
        96.0,
        77.5,
        46.5,
        72.50,
        {**_MUGIL, "sal_weight": 0.0},
        ("sal_weight",),
    ),
    _row(
        "MuGIL (mixed language + SAL)",
        "Table II",
        77.5,
        94.5,
        73.5,
        63.5,
        77.25,
        {**_MUGIL, "sal_weight": 0.2},
        ("sal_weight", "fine_kind", "language_ratios"),
    ),
    _row(
        "MuGIL w/ non-semantic fine",
        "Table III",
        72.5,
        91.0,
        65.0,
        53.5,
        70.50,
        {**_MUGIL, "fine_kind": "non_semantic", "sal_weight": 0.2},
        ("fine_kind",),
    ),
    _row(
        "MuGIL 0.5:0.2:0.3",
        "Table IV",
        77.0,
        94.0,
        68.0,
        53.5,
        73.13,
        {**_MUGIL, "language_ratios": [0.5, 0.2, 0.3], "sal_weight": 0.2},
        ("language_ratios",),
    ),
    _row(
        "MuGIL 0.7:0.0:0.3",
        "Table IV",
        74.0,
        86.0,
        69.0,
        56.5,
        71.38,
        {**_MUGIL, "language_ratios": [0.7, 0.0, 0.3], "sal_weight": 0.2},
        ("language_ratios",),
    ),
)
"""Every reported row. Table III's semantic row and Table IV's 0.6:0.1:0.3 row are Table II's
"mixed language + SAL" row (same numbers, same model), kept once."""


def rows_for(table: str | None = None, ablation: str | None = None) -> list[ReportedRow]:
    """Reported rows printed in ``table`` (e.g. ``"Table II"``) and/or belonging to ``ablation``."""
    if ablation is not None and ablation not in ABLATIONS:
        raise ValueError(f"ablation must be one of {list(ABLATIONS)}, got {ablation!r}")
    return [
        r for r in REPORTED if (table is None or r.table == table) and (ablation is None or ablation in r.ablations)
    ]
