"""Task premises: whether a task's BDDL ``:init`` atoms hold on the simulator after settling.

The env reports it per episode as ``info["premise_ok"]``; ``python -m benchmarks.premises`` tabulates
it over every task and init state. A physics stack that breaks a scene (mujoco >= 3.4 drops
LIBERO-Spatial task 5's bowl off the ramekin) shows up in both.

Every ``:init`` atom of the 130 tasks is about physical placement (``On``, ``In``, ``Open``,
``Close``, ``Turnon``), so none is skipped. Atoms are evaluated with LIBERO's own predicates
(``LiberoScene.eval_predicate``, as :mod:`mugil_envs.tasks.tracker` does) with one exception:
``On(X, Z)`` where ``Z`` is a placement zone (LIBERO's ``TargetZone``, the ``:regions`` with
``:ranges`` that the initial placement is sampled from, e.g. ``main_table_plate_region``).
Those 2 cm boxes describe where the sampler drew X, and LIBERO's literal check of them
(``TargetZone.under``: origin strictly inside the box and in a thin height band) fails on the
shipped init states before any physics step (objects lie up to 9 mm outside the box, floor
objects' origins sit below the band). A zone atom holds here when X's origin lies within the
zone's footprint grown by :data:`ZONE_MARGIN`; its height is not checked (LIBERO's band would
reject every floor object, and LIBERO checks no contact for zones: their parent, the table or
floor, is not a task object). ``--strict`` reports LIBERO's literal check instead.
"""

from __future__ import annotations

import numpy as np

from mugil_envs.tasks.bddl import Predicate, Problem

__all__ = ["ZONE_MARGIN", "failing_premises", "holds", "is_zone_atom"]

ZONE_MARGIN = 0.03
"""Metres a placed object's origin may lie outside its placement zone's footprint (LIBERO's own
``On(object, object)`` tolerance)."""


def is_zone_atom(scene, atom: Predicate) -> bool:
    """Whether ``atom`` is ``On(X, Z)`` with ``Z`` a placement zone of ``scene``'s task."""
    if atom[0] != "on" or len(atom) != 3:
        return False
    site = scene.base.object_sites_dict.get(atom[2])
    return site is not None and type(site).__name__ == "TargetZone"


def holds(scene, atom: Predicate, strict: bool = False) -> bool:
    """Whether ``atom`` holds on ``scene`` (a :class:`mugil_envs.sim.scene.LiberoScene`) now.

    Args:
        scene: the live scene.
        atom: a lower-cased BDDL atom, e.g. ``("on", "plate_1", "main_table_plate_region")``.
        strict: evaluate placement-zone atoms with LIBERO's literal check (no margin).
    """
    base = scene.base
    if strict or not is_zone_atom(scene, atom):
        return scene.eval_predicate(atom)
    _, obj, zone = atom
    data = scene.sim.data
    local = data.get_site_xmat(zone).T @ (data.body_xpos[base.obj_body_id[obj]] - data.get_site_xpos(zone))
    footprint = np.abs(np.asarray(base.object_sites_dict[zone].size[:2], float)) + ZONE_MARGIN
    return bool(np.all(np.abs(local[:2]) < footprint))


def failing_premises(scene, problem: Problem, strict: bool = False) -> tuple[Predicate, ...]:
    """The ``:init`` atoms of ``problem`` that do not hold on ``scene`` (empty when all hold)."""
    return tuple(atom for atom in problem.init if not holds(scene, atom, strict))
