"""Read the parts of a LIBERO BDDL file that stage planning needs, without importing robosuite."""

from __future__ import annotations

from dataclasses import dataclass
from functools import cache

from bddl.parsing import scan_tokens

from mugil_envs.tasks.suites import TaskSpec, task_file

__all__ = ["Problem", "load_problem", "parse_problem"]

Predicate = tuple[str, ...]
"""A lower-cased BDDL atom, e.g. ``("in", "akita_black_bowl_1", "basket_1_contain_region")``."""


@dataclass(frozen=True)
class Problem:
    """A task's BDDL problem.

    Attributes:
        language: the BDDL ``:language`` string.
        objects: movable object name -> category, e.g. ``akita_black_bowl_1 -> akita_black_bowl``.
        fixtures: fixture name -> category.
        init: the ``:init`` atoms.
        goal: the conjuncts of the ``:goal``, in file order.
    """

    language: str
    objects: dict[str, str]
    fixtures: dict[str, str]
    init: tuple[Predicate, ...]
    goal: tuple[Predicate, ...]

    def category(self, name: str) -> str | None:
        """Category of an object or fixture name, ``None`` for regions."""
        return self.objects.get(name) or self.fixtures.get(name)


def _typed(section: list) -> dict[str, str]:
    names, out = [], {}
    items = iter(section[1:])
    for token in items:
        if token == "-":
            category = next(items)
            out.update({n: category for n in names})
            names = []
        else:
            names.append(token)
    return out


def _atoms(section: list) -> tuple[Predicate, ...]:
    body = section[1:]
    if len(body) == 1 and body[0] and body[0][0].lower() == "and":
        body = body[0][1:]
    return tuple(tuple(str(x).lower() for x in atom) for atom in body)


@cache
def load_problem(task: TaskSpec) -> Problem:
    """Parse ``task``'s BDDL file (:func:`parse_problem`)."""
    return parse_problem(task_file(task, "bddl"))


def parse_problem(path: str) -> Problem:
    """Parse the BDDL file at ``path``.

    Raises:
        ValueError: it lacks a ``:language``, ``:goal`` or ``:init`` section, naming which.
    """
    sections = {s[0]: s for s in scan_tokens(str(path)) if isinstance(s, list) and s}
    missing = [key for key in (":language", ":goal", ":init") if key not in sections]
    if missing:
        raise ValueError(f"{path} has no {', '.join(missing)} section; a LIBERO BDDL problem needs all three")
    return Problem(
        language=" ".join(sections[":language"][1:]),
        objects=_typed(sections.get(":objects", [":objects"])),
        fixtures=_typed(sections.get(":fixtures", [":fixtures"])),
        init=_atoms(sections[":init"]),
        goal=_atoms(sections[":goal"]),
    )
