"""The offline instruction generator: the task's stage plan aligned to the candidate segments.

The BDDL goal gives the ordered stages (:func:`mugil_envs.tasks.stages.plan_for`) with their fine
instructions -- the same vocabulary the environments report. Each step of the demo gets a
symbol from its robot state: gripper open or closed, and the arm still (every joint within
``stopping_delta``), moving up, down or level (end-effector vertical speed against
``vertical_speed``). Every stage kind says how typical each symbol is of it (0 typical,
0.1 to 3 atypical, 10 contradicts), set from what the stage means (and checked, a few
adjusted, on scripted-expert pick-and-place demos: see the README's annotation section):

* reach (before a grasp): the hand is open and moves, mostly level or down;
* grasp: the gripper is closed while the arm holds still or settles; it never lifts (lifting
  is carrying);
* carry: closed, moving up or level (lift, move above the target), possibly pausing;
* place: closed and moving down (rarely up again), then open (release) and still or moving up
  (retreat);
* reaching a handle, knob or door, and pushing, pulling or turning: the gripper is free; a
  reach ends where the arm first stops at the part.

A Viterbi pass assigns every candidate segment one stage, in plan order, so that the summed
symbol costs are lowest. Skipping a stage costs ``skip_cost``, and so does entering a grasp at
a segment that does not start with the gripper closing. The one step back allowed is from a
grasp to its reach where the gripper reopens (another try, ``retry_cost``). The pipeline merges
neighbouring segments of one stage, so the surviving keyframes are the stage boundaries.
"""

from __future__ import annotations

import numpy as np

from mugil_envs.annotate.generator import SegmentRequest
from mugil_envs.tasks.stages import plan_for

__all__ = ["SYMBOL_COSTS", "TemplateGenerator", "step_symbols"]

STILL, UP, DOWN, LEVEL = range(4)

X = 10.0
"""Cost of a symbol that contradicts the stage."""

SYMBOL_COSTS: dict[str, tuple[tuple[float, ...], tuple[float, ...]]] = {
    # family: ((open: still, up, down, level), (closed: still, up, down, level))
    "reach_pick": ((0.5, 0.5, 0.0, 0.0), (X, X, X, X)),
    "reach_part": ((1.0, 0.0, 0.0, 0.0), (1.0, 0.0, 0.0, 0.0)),
    "grasp": ((X, X, X, X), (0.0, X, 1.0, 0.0)),
    "carry": ((X, X, X, X), (0.5, 0.0, 1.0, 0.1)),
    "place": ((0.0, 0.0, 1.0, 1.0), (0.5, 3.0, 0.0, 1.0)),
    "manipulate": ((0.5, 0.25, 0.25, 0.25), (0.5, 0.25, 0.25, 0.25)),
}
"""Per-step cost of each (gripper, motion) symbol under each stage family."""

_FAMILY = {
    "grasp": "grasp",
    "carry": "carry",
    "place_on": "place",
    "place_in": "place",
    "reach_handle": "reach_part",
    "reach_door": "reach_part",
    "reach_knob": "reach_part",
    "open": "manipulate",
    "close": "manipulate",
    "turn_on": "manipulate",
    "turn_off": "manipulate",
    "push": "manipulate",
}


def step_symbols(request: SegmentRequest, still_gap: int = 2) -> tuple[np.ndarray, np.ndarray]:
    """(T,) gripper closed (0/1) and (T,) motion symbol (STILL, UP, DOWN, LEVEL) of each step.

    Motion of at most ``still_gap`` steps between still steps counts as still (contact jitter
    while the fingers close does not end a stop).
    """
    k, p = request.kinematics, request.params
    still = k.speed <= p.stopping_delta
    idx = np.flatnonzero(still)
    for a, b in zip(idx[:-1], idx[1:], strict=True):
        if 1 < b - a <= still_gap + 1:
            still[a:b] = True
    motion = np.where(k.vz > p.vertical_speed, UP, np.where(k.vz < -p.vertical_speed, DOWN, LEVEL))
    return k.closed.astype(np.int64), np.where(still, STILL, motion)


class TemplateGenerator:
    """Offline generator: the plan's fine instructions, aligned by gripper events and motion.

    Args:
        skip_cost: cost of leaving a plan stage without any segment, and of entering a grasp
            at a segment that does not start with the gripper closing (20: two contradicting
            steps).
        retry_cost: cost of going back from a grasp to its reach, allowed only where the
            gripper opens (a failed grasp).
        still_gap: see :func:`step_symbols`.
    """

    name = "template"
    uses_frames = False

    def __init__(self, skip_cost: float = 20.0, retry_cost: float = 5.0, still_gap: int = 2):
        if skip_cost < 0 or retry_cost < 0 or still_gap < 0:
            raise ValueError(
                f"skip_cost, retry_cost and still_gap must be >= 0, got {skip_cost}, {retry_cost}, {still_gap}"
            )
        self.skip_cost = skip_cost
        self.retry_cost = retry_cost
        self.still_gap = still_gap

    def stage_path(self, request: SegmentRequest) -> list[int]:
        """The plan stage index of each segment."""
        stages = plan_for(request.task).stages
        kinds = [s.kind for s in stages]
        families = [_family(kinds, i) for i in range(len(kinds))]
        table = np.array([SYMBOL_COSTS[f] for f in families])  # (N, 2, 4)
        closed, motion = step_symbols(request, self.still_gap)
        per_step = table[:, closed, motion].T  # (T, N)
        cumulative = np.vstack([np.zeros(len(stages)), np.cumsum(per_step, axis=0)])
        bounds = [request.bounds(j) for j in range(request.num_segments)]
        cost = np.array([cumulative[end + 1] - cumulative[start] for start, end in bounds])  # (K, N)
        n = len(stages)
        start = self.skip_cost * np.arange(n, dtype=float)
        start[[i for i in range(n) if families[i] == "grasp"]] += self.skip_cost  # step 0 never closes the gripper
        end = self.skip_cost * (n - 1 - np.arange(n, dtype=float))
        return _viterbi(cost, self._transitions(request, families), start, end)

    def _transitions(self, request: SegmentRequest, families: list[str]) -> np.ndarray:
        """(K, N, N) cost of moving from stage a (segment j-1) to stage b (segment j)."""
        n = len(families)
        stages = np.arange(n)
        skipped = stages[None, :] - stages[:, None] - 1  # -1: stay, 0: next stage, ...
        base = np.where(skipped >= -1, self.skip_cost * np.maximum(skipped, 0), np.inf)
        grasps = [i for i in range(n) if families[i] == "grasp"]
        out = np.repeat(base[None], request.num_segments, axis=0)
        for j in range(request.num_segments):
            event = request.events(j)["gripper_event"]
            for b in grasps:
                if event != "closes":
                    out[j, :b, b] += self.skip_cost
                if event == "opens" and families[b - 1] == "reach_pick":
                    out[j, b, b - 1] = self.retry_cost
        return out

    def generate(self, request: SegmentRequest) -> list[str]:
        """The fine instruction of the stage each segment is aligned to."""
        stages = plan_for(request.task).stages
        return [stages[i].fine for i in self.stage_path(request)]


def _family(kinds: list[str], i: int) -> str:
    if kinds[i] == "reach":
        return "reach_pick" if i + 1 < len(kinds) and kinds[i + 1] == "grasp" else "reach_part"
    return _FAMILY[kinds[i]]


def _viterbi(cost: np.ndarray, transition: np.ndarray, start: np.ndarray, end: np.ndarray) -> list[int]:
    """Lowest-cost assignment of K segments to N stages.

    Args:
        cost: (K, N) cost of giving segment j stage i.
        transition: (K, N, N) cost of stage a at segment j-1 followed by stage b at segment j
            (``inf``: not allowed; row 0 is unused).
        start: (N,) cost of the first segment's stage (the stages before it are skipped).
        end: (N,) cost of the last segment's stage (the stages after it are skipped).

    Returns:
        K stage indices.
    """
    k, n = cost.shape
    total = start + cost[0]
    previous = np.zeros((k, n), np.int64)
    for j in range(1, k):
        options = total[:, None] + transition[j]  # (from, to)
        previous[j] = np.argmin(options, axis=0)
        total = options[previous[j], np.arange(n)] + cost[j]
    path = [int(np.argmin(total + end))]
    for j in range(k - 1, 0, -1):
        path.append(int(previous[j, path[-1]]))
    return path[::-1]
