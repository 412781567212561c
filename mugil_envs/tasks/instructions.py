"""Readable names and the fine / non-semantic / combined instruction of each stage."""

from __future__ import annotations

import re

from mugil_envs.tasks.bddl import Problem

__all__ = ["both_instruction", "fine_instruction", "name_of", "non_semantic_instruction"]

CATEGORY_NAMES = {
    "akita_black_bowl": "black bowl",
    "glazed_rim_porcelain_ramekin": "ramekin",
    "cookies": "cookie box",
    "wooden_cabinet": "cabinet",
    "white_cabinet": "cabinet",
    "flat_stove": "stove",
    "new_salad_dressing": "salad dressing",
    "porcelain_mug": "white mug",
    "white_yellow_mug": "yellow and white mug",
    "black_book": "book",
    "desk_caddy": "caddy",
    "chefmate_8_frypan": "frying pan",
    "wooden_two_layer_shelf": "shelf",
}
"""BDDL categories whose plain name is not the category with spaces."""

_TABLE_REGION = re.compile(
    r"^(?:main|kitchen|living_room|study|coffee)?_?table_(?P<of>.+)_(?P<side>front|back|left|right)_region$"
)
_QUALIFIER = re.compile(r"_(left|right|front|back)_region$")
_ORDINALS = ("first", "second", "third", "fourth")


def name_of(problem: Problem, name: str) -> str:
    """Plain words for an object, fixture or region of ``problem`` ("black bowl", "top drawer of the cabinet").

    Two instances of one category that both appear in the goal are told apart by the side of
    the table they start on ("left plate") or else by order ("first moka pot").
    """
    category = problem.category(name)
    if category is not None:
        return f"{_qualifier(problem, name, category)}{_category_words(category)}"
    match = _TABLE_REGION.match(name)
    if match:
        return f"{match['side']} of the {_category_words(match['of'])}"
    for owner in sorted({**problem.objects, **problem.fixtures}, key=len, reverse=True):
        if name.startswith(owner + "_"):
            return _site_phrase(problem.category(owner), name[len(owner) + 1 :], name_of(problem, owner))
    return name.replace("_", " ")


def _site_phrase(category: str, site: str, owner: str) -> str:
    """A fixture site in words: drawers of cabinets, layers of shelves, compartments, tops."""
    level = site.split("_")[0]
    if "cabinet" in category and site in ("top_region", "middle_region", "bottom_region"):
        return f"{level} drawer of the {owner}"
    if "shelf" in category and site in ("top_region", "bottom_region"):
        return f"{level} layer of the {owner}"
    if site == "top_side":
        return f"top of the {owner}"
    if site.endswith("_contain_region"):
        return f"{level} compartment of the {owner}"
    return owner  # contain / cook / heating region, a rack's top: the fixture itself


def _category_words(category: str) -> str:
    return CATEGORY_NAMES.get(category, category.replace("_", " "))


def _qualifier(problem: Problem, name: str, category: str) -> str:
    in_goal = sorted({a for atom in problem.goal for a in atom[1:] if problem.category(a) == category})
    if len(in_goal) < 2 or name not in in_goal:
        return ""
    for atom in problem.init:
        if atom[0] == "on" and atom[1] == name and (side := _QUALIFIER.search(atom[2])):
            return f"{side.group(1)} "
    return f"{_ORDINALS[in_goal.index(name)]} "


_FINE = {
    "reach": "move the gripper towards the {obj}",
    "grasp": "close the gripper to pick up the {obj}",
    "carry": "move the {obj} above the {target}",
    "place_on": "open the gripper to place the {obj} on the {target}",
    "place_in": "open the gripper to place the {obj} in the {target}",
    "reach_handle": "move the gripper to the handle of the {obj}",
    "reach_door": "move the gripper to the door of the {obj}",
    "open": "pull the {obj} open",
    "close": "push the {obj} closed",
    "reach_knob": "move the gripper to the knob of the {obj}",
    "turn_on": "turn the knob to switch on the {obj}",
    "turn_off": "turn the knob to switch off the {obj}",
    "push": "push the {obj} to the {target}",
}
"""Stage kind -> fine instruction template (the vocabulary shared with the annotator)."""


def fine_instruction(problem: Problem, kind: str, obj: str, target: str | None) -> str:
    """The semantic fine instruction of one stage."""
    words = {"obj": name_of(problem, obj), "target": name_of(problem, target) if target else ""}
    return _FINE[kind].format(**words)


def non_semantic_instruction(task_index: int, stage_index: int) -> str:
    """The paper's non-semantic ablation: "Task k. Step j" (both counted from 1)."""
    return f"Task {task_index + 1}. Step {stage_index + 1}"


def both_instruction(coarse: str, fine: str) -> str:
    """Concat(coarse, fine), as the paper's "both" mode."""
    return f"{coarse}. {fine}"
