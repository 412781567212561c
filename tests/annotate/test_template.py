"""The offline generator aligns the task's stage plan to hand-made pick-and-place trajectories."""

import numpy as np
import pytest

from mugil_envs.annotate.assign import merge_segments
from mugil_envs.annotate.factory import make_generator
from mugil_envs.annotate.generator import SegmentRequest
from mugil_envs.annotate.keyframes import KeyframeParams, Kinematics, detect_keyframes
from mugil_envs.annotate.template import TemplateGenerator
from mugil_envs.tasks.stages import plan_for
from mugil_envs.tasks.suites import get_task

TASK = get_task("LIBERO-Object", 0)  # reach, grasp, carry, place_in the alphabet soup
PARAMS = KeyframeParams()


def trajectory(phases):
    """Phases of (steps, joint speed rad/s, vertical speed m/s, gripper closed) -> Kinematics."""
    speed = np.concatenate([np.full(n, s) for n, s, _, _ in phases])
    vz = np.concatenate([np.full(n, v) for n, _, v, _ in phases])
    closed = np.concatenate([np.full(n, c, bool) for n, _, _, c in phases])
    q = np.cumsum(np.repeat(speed[:, None], 7, 1) / 20, axis=0)
    ee = np.zeros((len(speed), 3))
    ee[:, 2] = 0.3 + np.cumsum(vz) / 20
    return Kinematics.from_arrays(q, ee, closed, PARAMS)


def annotate(kin):
    candidates = detect_keyframes(kin, PARAMS)
    request = SegmentRequest(TASK, candidates, kin, PARAMS)
    return merge_segments(candidates, TemplateGenerator().generate(request))


PICK_PLACE = [
    (20, 0.5, -0.1, False),  # reach: open, moving down
    (10, 0.0, 0.0, True),  # grasp: close, hold still
    (10, 0.5, 0.1, True),  # carry: lift
    (15, 0.5, 0.0, True),  # carry: level, above the basket
    (10, 0.5, -0.1, True),  # place: lower
    (5, 0.0, 0.0, False),  # place: open
    (5, 0.5, 0.1, False),  # place: retreat
]


def test_pick_and_place_stages_land_on_their_boundaries():
    keyframes, instructions = annotate(trajectory(PICK_PLACE))
    fine = [s.fine for s in plan_for(TASK).stages]
    assert instructions == fine
    # before the close toggle (20), the departure (30) and the descent (55); central differences
    # see the motion of step 30 and 55 one step early
    np.testing.assert_array_equal(keyframes, [19, 28, 53, 74])


def test_a_failed_grasp_goes_back_to_reaching():
    retry = [PICK_PLACE[0], (8, 0.0, 0.0, True), (6, 0.0, 0.0, False), (10, 0.5, -0.1, False), *PICK_PLACE[1:]]
    _, instructions = annotate(trajectory(retry))
    reach, grasp, carry, place = (s.fine for s in plan_for(TASK).stages)
    assert instructions == [reach, grasp, reach, grasp, carry, place]


def test_a_demo_that_ends_before_the_release_still_gets_every_stage():
    keyframes, instructions = annotate(trajectory(PICK_PLACE[:5]))  # success while lowering
    assert instructions == [s.fine for s in plan_for(TASK).stages]


def test_generator_factory_and_arguments():
    assert make_generator("template").name == "template"
    with pytest.raises(ValueError, match="url and a model"):
        make_generator("openai")
    with pytest.raises(ValueError, match="generator must be one of"):
        make_generator("gpt")
    with pytest.raises(ValueError, match=">= 0"):
        TemplateGenerator(skip_cost=-1)


def test_reaching_a_handle_ends_where_the_arm_first_stops():
    drawer = get_task("LIBERO-Goal", 0)  # reach_handle, open
    kin = trajectory([(20, 0.5, -0.1, False), (6, 0.0, 0.0, False), (20, 0.5, 0.0, False)])
    candidates = detect_keyframes(kin, PARAMS)
    keyframes, instructions = merge_segments(
        candidates, TemplateGenerator().generate(SegmentRequest(drawer, candidates, kin, PARAMS))
    )
    assert instructions == [s.fine for s in plan_for(drawer).stages]
    assert 18 <= keyframes[0] <= 20  # the arrival at the handle


def test_stages_the_demo_never_reaches_are_skipped_not_forced():
    kin = trajectory([(30, 0.5, -0.1, False)])  # only reaching, e.g. a truncated demo
    candidates = detect_keyframes(kin, PARAMS)
    path = TemplateGenerator().stage_path(SegmentRequest(TASK, candidates, kin, PARAMS))
    assert set(path) == {0}
