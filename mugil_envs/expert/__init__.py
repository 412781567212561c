"""A privileged-state scripted expert that executes a task's stage plan with primitive controllers.

The expert reads poses from the simulator (never from observations) and drives LIBERO's OSC
controller: each step's action is a clipped proportional move of the grip site towards a
way-point plus a finger-yaw correction, inside [-1, 1]. Primitives:

* ``approach``: above the object's grasp point, then down to it. The grasp point comes from
  the object's collision geometry: boxes, cans and bottles below their top with the fingers
  across their narrow side (read in the object's own frame), shifted within the grip's slack
  away from neighbours; wide bowls, plates and mugs at a rim point read from their top
  centimetre, on the side nearest the robot that leaves the open gripper clear of neighbours;
  tall objects wider than the grip (moka pots) by their handle. The approach height clears the
  neighbours, and after a place the hand never travels lower than where it left. Under an
  overhang (an open drawer over a bowl) the hand comes down beside it and moves in below it;
  a hand that tilts on the way (after a drawer pull, or on a long reach) is turned back down;
* ``grasp``: close; the grasp holds when both finger pads touch the object (robosuite's check) or
  both fingers do, pads or bodies (a pinch: a flared wall met below the pads); otherwise open, rise
  4 cm and approach again from there (2 retries; a rim's retries centre the fingers on its wall,
  for a bowl that cannot slide into the grip);
* ``lift`` / ``transport``: out from under an overhang, then up over the target's walls and the
  movable objects on the way (an object that stays behind is reached and grasped again), above
  the target: an object's body origin (what LIBERO's predicates compare), or a free spot of a
  region (clear of what already stands there; inside a container, the whole object within the
  region); objects bound for one surface region get side-by-side slots. A box open at a side (a
  microwave) is entered sideways: the object, held by its handle, is turned to face in, put on
  the region's centre line, lowered to the floor and slid in with the hand outside;
* ``release``: down to a height from the target's geometry, open, back up over the walls;
* ``push``: behind the object, fingers closed, sweep it to the target region;
* ``turn``: pinch a knob's handle bar, turn the wrist about the knob's axis;
* ``pull`` (open a drawer): the hand pointing into the drawer, fingers around the handle bar;
* ``press`` (close a drawer or a door): along the closing direction (doors at their far edge,
  following the arc), the hand tilted so the fingertips lead and the forearm clears what is
  above.

Every move ends early when the hand is blocked. Rays (``mj_ray``) find side openings.

Measure it with ``python -m benchmarks.run --agent scripted``.

Modules: :mod:`~mugil_envs.expert.geometry` (shapes read from the scene), :mod:`~mugil_envs.expert.motion`
(the hand and its moves), :mod:`~mugil_envs.expert.pick_place`, :mod:`~mugil_envs.expert.articulated` (push,
knobs, drawers, doors) and :mod:`~mugil_envs.expert.plan` (``ScriptedExpert``, ``run_episode``).
"""

from mugil_envs.expert.plan import PRIMITIVES, ScriptedExpert, run_episode

__all__ = ["PRIMITIVES", "ScriptedExpert", "run_episode"]
