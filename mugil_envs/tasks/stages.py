"""Subtask stage plans derived from BDDL goals, and stage-wise success counting.

A plan is built from a small table of templates, one per goal predicate:

* ``On/In(X, Y)``: reach X -> grasp X -> carry X above Y -> place X (goal holds, gripper released)
* ``Open/Close(D)``: reach the handle (drawer) or door -> pull / push until the predicate holds
* ``Turnon/Turnoff(K)``: reach the knob -> turn it

Rules on top of the templates, each general rather than per task:

* conjuncts are ordered as the instruction says (by the position of their verb, then of their
  object): "turn on the stove and put the moka pot on it" turns the stove on first, while
  "put the black bowl in the bottom drawer ... and close it" places the bowl first although
  its BDDL lists ``Close`` first;
* an ``On`` whose instruction verb is "push" is a push (reach X -> push X to Y), not a pick
  ("push the plate to the front of the stove");
* ``In(X, drawer or microwave)`` whose container does not start open gets an opening first
  ("open the top drawer and put the bowl inside": the BDDL goal only says ``In``);
* a goal conjunct that already holds in ``:init`` is not a stage but must be *kept* (LIBERO-10
  task 8 requires the stove, already on, to stay on).
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from functools import cache

from mugil_envs.tasks.bddl import Predicate, Problem, load_problem
from mugil_envs.tasks.instructions import both_instruction, fine_instruction, non_semantic_instruction
from mugil_envs.tasks.suites import TaskSpec

__all__ = ["Stage", "StagePlan", "count_stage_reaches", "plan_for"]

_VERBS = {
    "on": ("put", "place", "pick", "push"),
    "in": ("put", "place", "pick"),
    "open": ("open",),
    "close": ("close",),
    "turnon": ("turn",),
    "turnoff": ("turn",),
}
_OPENABLE_SITES = ("top_region", "middle_region", "bottom_region")
_CONTAINER_CATEGORIES_WITH_DOORS = ("microwave",)


@dataclass(frozen=True)
class Stage:
    """One subtask stage.

    Attributes:
        kind: ``reach | grasp | carry | place_on | place_in | reach_handle | reach_door | open |
            close | reach_knob | turn_on | turn_off | push``.
        obj: the object, fixture or drawer region acted on.
        target: where ``obj`` goes (``carry``, ``place_*``, ``push``), else ``None``.
        goal: the BDDL atom this stage completes (``place_*``, ``open``, ``push`` ...), else ``None``.
        fine: the semantic fine instruction.
        non_semantic: "Task k. Step j".
    """

    kind: str
    obj: str
    target: str | None
    goal: Predicate | None
    fine: str
    non_semantic: str

    @property
    def name(self) -> str:
        """Short id such as ``grasp:akita_black_bowl_1``."""
        return f"{self.kind}:{self.obj}"


@dataclass(frozen=True)
class StagePlan:
    """The ordered stages of a task, and goal atoms that must keep holding."""

    task: TaskSpec
    stages: tuple[Stage, ...]
    keep: tuple[Predicate, ...]

    @property
    def num_stages(self) -> int:
        """Number of stages."""
        return len(self.stages)

    def instruction(self, stage: int) -> dict[str, str]:
        """``{"coarse", "fine", "both", "non_semantic"}`` for stage index ``stage`` (clamped to the last)."""
        s = self.stages[min(stage, self.num_stages - 1)]
        coarse = self.task.language
        return {
            "coarse": coarse,
            "fine": s.fine,
            "both": both_instruction(coarse, s.fine),
            "non_semantic": s.non_semantic,
        }


def _templates(problem: Problem, atom: Predicate, push: bool) -> list[tuple[str, str, str | None, Predicate | None]]:
    kind = atom[0]
    if kind in ("on", "in"):
        obj, target = atom[1], atom[2]
        if push and kind == "on":
            return [("reach", obj, None, None), ("push", obj, target, atom)]
        return [
            ("reach", obj, None, None),
            ("grasp", obj, None, None),
            ("carry", obj, target, None),
            (f"place_{kind}", obj, target, atom),
        ]
    if kind in ("open", "close"):
        reach = "reach_door" if problem.category(atom[1]) in _CONTAINER_CATEGORIES_WITH_DOORS else "reach_handle"
        return [(reach, atom[1], None, None), (kind, atom[1], None, atom)]
    if kind in ("turnon", "turnoff"):
        return [("reach_knob", atom[1], None, None), (kind.replace("turn", "turn_"), atom[1], None, atom)]
    raise ValueError(f"no stage template for the BDDL predicate {atom}")


def _opening_needed(problem: Problem, atom: Predicate) -> Predicate | None:
    if atom[0] != "in":
        return None
    region = atom[2]
    owner = next((f for f in problem.fixtures if region.startswith(f + "_")), None)
    category = problem.category(owner) if owner else ""
    if "cabinet" in category and region.endswith(_OPENABLE_SITES):
        container = region  # a drawer: the region itself opens
    elif category in _CONTAINER_CATEGORIES_WITH_DOORS:
        container = owner
    else:
        return None
    opened = ("open", container)
    return None if opened in problem.init else opened


def _order_key(problem: Problem, language: list[str], atom: Predicate, bddl_index: int) -> tuple[int, int, int]:
    verb_pos = min((i for i, w in enumerate(language) if w in _VERBS[atom[0]]), default=len(language))
    mention = problem.category(atom[1]) or atom[1]
    head = mention.split("_")[-1]
    mention_pos = min((i for i, w in enumerate(language) if w.startswith(head)), default=len(language))
    return verb_pos, mention_pos, bddl_index


@cache
def plan_for(task: TaskSpec) -> StagePlan:
    """The stage plan of ``task`` (cached; needs only the BDDL file, no simulator)."""
    problem = load_problem(task)
    language = task.language.lower().split()
    push = language[:1] == ["push"]
    keep = tuple(a for a in problem.goal if a in problem.init)
    todo = [a for a in problem.goal if a not in problem.init]
    ordered = sorted(todo, key=lambda a: _order_key(problem, language, a, problem.goal.index(a)))
    atoms: list[Predicate] = []
    for atom in ordered:
        opening = _opening_needed(problem, atom)
        if opening is not None and opening not in atoms:
            atoms.append(opening)
        atoms.append(atom)
    rows = [row for atom in atoms for row in _templates(problem, atom, push)]
    stages = tuple(
        Stage(
            kind,
            obj,
            target,
            goal,
            fine_instruction(problem, kind, obj, target),
            non_semantic_instruction(task.index, j),
        )
        for j, (kind, obj, target, goal) in enumerate(rows)
    )
    return StagePlan(task=task, stages=stages, keep=keep)


def count_stage_reaches(records: Iterable[Mapping], num_stages: int) -> dict[str, list[int]]:
    """Stage-wise success counts over episode records (the paper's stage-wise figure).

    Args:
        records: per-episode mappings with ``stages_reached`` (list of bools, latched flags)
            and ``furthest_stage`` (ordered prefix depth: stages completed in order).
        num_stages: stages of the task the records belong to.

    Returns:
        ``{"ordered": c, "unordered": u}`` where ``c[k]`` counts episodes that completed stages
        0..k in order and ``u[k]`` those whose stage-k flag was ever set.
    """
    ordered, unordered = [0] * num_stages, [0] * num_stages
    for record in records:
        flags = list(record["stages_reached"])
        depth = int(record["furthest_stage"])
        if len(flags) != num_stages or not 0 <= depth <= num_stages:
            raise ValueError(
                f"record has {len(flags)} stage flags and furthest_stage {depth}; expected {num_stages} flags "
                f"and a depth in [0, {num_stages}]"
            )
        for k in range(depth):
            ordered[k] += 1
        for k, flag in enumerate(flags):
            unordered[k] += bool(flag)
    return {"ordered": ordered, "unordered": unordered}
