"""Annotation quality against the scripted expert's ground truth (``python -m mugil_envs.annotate score``).

Our generated demos record the plan stage whose primitive produced each step
(``mugil/stage``), so their true segment ends are known. Per demo:

* boundaries: the segment ends other than the last step, predicted (``mugil/keyframes``) and
  true (the steps before ``stage`` changes). A predicted boundary matches a true one within
  ``tolerance`` steps, one-to-one (closest pairs first); precision, recall and F1 over all
  boundaries of a suite;
* agreement: the share of steps whose assigned fine instruction equals the true stage's
  (:meth:`mugil_envs.tasks.stages.StagePlan.instruction`);
* oracle agreement: the share of steps whose assigned fine instruction equals that of the stage the
  env's tracker reports (``mugil/tracker_stage``), the one ``oracle-fine`` evaluation feeds; and the
  tracker's lead: by how many steps, on average, the tracker enters a stage before the expert's
  primitive for it begins (positive: the tracker is early).

Files without ground truth (official LIBERO files) are skipped.
"""

from __future__ import annotations

import os
from dataclasses import dataclass

import numpy as np

from mugil_envs.annotate.assign import keyframes_of, segment_index
from mugil_envs.annotate.pipeline import is_annotated
from mugil_envs.demos import load
from mugil_envs.demos.io import find_demo_files
from mugil_envs.tasks.stages import plan_for

__all__ = ["Counts", "format_table", "match_boundaries", "score_demo", "score_dir"]


@dataclass
class Counts:
    """Summed counts over demos; the metrics are properties."""

    matched: int = 0
    predicted: int = 0
    true: int = 0
    agreeing_steps: int = 0
    steps: int = 0
    demos: int = 0
    oracle_agreeing_steps: int = 0
    oracle_steps: int = 0
    lead_steps: int = 0
    leads: int = 0

    def add(self, other: Counts) -> None:
        """Accumulate ``other`` into this one."""
        for name in self.__dataclass_fields__:
            setattr(self, name, getattr(self, name) + getattr(other, name))

    @property
    def precision(self) -> float:
        """Matched / predicted boundaries (1 when nothing was predicted)."""
        return self.matched / self.predicted if self.predicted else 1.0

    @property
    def recall(self) -> float:
        """Matched / true boundaries (1 when there are none)."""
        return self.matched / self.true if self.true else 1.0

    @property
    def f1(self) -> float:
        """Harmonic mean of precision and recall."""
        p, r = self.precision, self.recall
        return 2 * p * r / (p + r) if p + r else 0.0

    @property
    def agreement(self) -> float:
        """Share of steps whose fine instruction is the true one."""
        return self.agreeing_steps / self.steps if self.steps else 0.0

    @property
    def oracle_agreement(self) -> float | None:
        """Share of steps whose fine instruction is the tracked stage's (``None`` without tracker stages)."""
        return self.oracle_agreeing_steps / self.oracle_steps if self.oracle_steps else None

    @property
    def tracker_lead(self) -> float | None:
        """Mean steps by which the tracker enters a stage before the expert does (``None`` without any)."""
        return self.lead_steps / self.leads if self.leads else None


def match_boundaries(predicted, true, tolerance: int = 3) -> int:
    """Number of one-to-one matches within ``tolerance`` steps, closest pairs first."""
    pairs = sorted(
        (abs(int(p) - int(t)), i, j)
        for i, p in enumerate(predicted)
        for j, t in enumerate(true)
        if abs(p - t) <= tolerance
    )
    used_p, used_t = set(), set()
    for _, i, j in pairs:
        if i not in used_p and j not in used_t:
            used_p.add(i)
            used_t.add(j)
    return len(used_p)


def score_demo(
    keyframes: np.ndarray,
    instructions: list[str],
    true_stage: np.ndarray,
    true_fine: list[str],
    tolerance: int = 3,
    tracker_stage: np.ndarray | None = None,
) -> Counts:
    """Counts of one demo.

    Args:
        keyframes: (K,) predicted segment ends (last T-1).
        instructions: K predicted fine instructions.
        true_stage: (T,) true stage index per step.
        true_fine: the fine instruction of each stage index.
        tolerance: boundary match window in steps.
        tracker_stage: (T,) the env tracker's stage per step, for the oracle agreement and the lead.
    """
    t = len(true_stage)
    predicted, true = np.asarray(keyframes)[:-1], keyframes_of(true_stage)[:-1]
    assigned = np.array(instructions, dtype=object)[segment_index(keyframes, t)]
    fine, last = np.array(true_fine, dtype=object), len(true_fine) - 1
    truth = fine[np.minimum(true_stage, last)]
    counts = Counts(
        match_boundaries(predicted, true, tolerance), len(predicted), len(true), int(np.sum(assigned == truth)), t, 1
    )
    if tracker_stage is not None:
        tracker_stage = np.asarray(tracker_stage)
        if tracker_stage.shape != (t,):
            raise ValueError(f"tracker_stage must have shape ({t},) like true_stage, got {tracker_stage.shape}")
        tracked = fine[np.minimum(tracker_stage, last)]
        counts.oracle_agreeing_steps, counts.oracle_steps = int(np.sum(assigned == tracked)), t
        for j in range(1, int(true_stage.max()) + 1):
            if (tracker_stage >= j).any():
                counts.lead_steps += int(np.argmax(true_stage >= j)) - int(np.argmax(tracker_stage >= j))
                counts.leads += 1
    return counts


def score_dir(in_dir: str | os.PathLike, tolerance: int = 3) -> dict[str, Counts]:
    """Suite -> summed counts over the annotated files with ground truth under ``in_dir`` (plus ``"all"``)."""
    scores: dict[str, Counts] = {}
    for path in find_demo_files(in_dir):
        if not is_annotated(path):
            continue
        with load(path) as f:
            fine = [s.fine for s in plan_for(f.task).stages]
            for i in range(f.num_demos):
                labels = f.labels(i)
                if "stage" not in labels:
                    break
                counts = score_demo(
                    labels["keyframes"],
                    labels["fine_instructions"],
                    labels["stage"],
                    fine,
                    tolerance,
                    labels.get("tracker_stage"),
                )
                scores.setdefault(f.task.suite, Counts()).add(counts)
    if not scores:
        raise ValueError(f"no annotated demo files with ground-truth stages (ours) under {in_dir}")
    total = Counts()
    for counts in scores.values():
        total.add(counts)
    return {**dict(sorted(scores.items())), "all": total}


def format_table(scores: dict[str, Counts], tolerance: int = 3) -> str:
    """A Markdown table of :func:`score_dir`'s result."""
    lines = [
        f"| suite | demos | boundaries (true) | precision | recall | F1 (±{tolerance} steps) | step agreement "
        "| oracle agreement | tracker lead (steps) |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for suite, c in scores.items():
        oracle = "—" if c.oracle_agreement is None else f"{c.oracle_agreement:.1%}"
        lead = "—" if c.tracker_lead is None else f"{c.tracker_lead:+.1f}"
        lines.append(
            f"| {suite} | {c.demos} | {c.true} | {c.precision:.3f} | {c.recall:.3f} | {c.f1:.3f} | {c.agreement:.1%} "
            f"| {oracle} | {lead} |"
        )
    return "\n".join(lines)
