"""The scripted expert: one short episode per primitive type succeeds on a fixed init state.

(The side entry uses init state 1: it fails on state 0, see the README's expert table.)
"""

import gymnasium as gym
import numpy as np
import pytest

import mugil_envs  # noqa: F401
from mugil_envs.expert import PRIMITIVES, run_episode

pytestmark = pytest.mark.sim

CASES = {
    "pick_place": ("LIBERO-Object", 0, "transport", 0),
    "drawer_open": ("LIBERO-Goal", 0, "pull", 0),
    "drawer_close": ("LIBERO-90", 0, "press", 0),
    "knob": ("LIBERO-Goal", 7, "turn", 0),
    "push": ("LIBERO-Goal", 5, "push", 0),
    "door_close": ("LIBERO-90", 33, "press", 0),
    "handle_grasp": ("LIBERO-10", 2, "turn", 0),  # knob, then the moka pot held by its handle
    "side_entry": ("LIBERO-10", 9, "press", 1),  # the mug slid into the microwave, then the door shut
    "under_drawer": ("LIBERO-Goal", 3, "pull", 0),  # the drawer opened over the bowl, then the bowl put inside
    "pan_handle": ("LIBERO-10-task", 2, "transport", 0),  # the frying pan held by its long handle
}


@pytest.mark.parametrize("case", list(CASES))
def test_primitive_episode_succeeds(case):
    suite, task_id, primitive, init_state = CASES[case]
    env = gym.make(f"MuGIL/{suite}", task_id=task_id, obs_mode="state")
    try:
        steps = list(run_episode(env, init_state=init_state))
    finally:
        env.close()
    *acting, (_, _, _, _, last) = steps
    assert last["is_success"], f"{case}: expert failed, furthest stage {last['stage']}/{last['num_stages']}"
    assert all(last["stages_reached"]) and last["stage"] == last["num_stages"], "success completes every stage"
    actions = np.array([a for _, a, *_ in acting])
    assert actions.shape[1] == 7 and np.abs(actions).max() <= 1.0
    used = {p for _, _, p, *_ in acting}
    assert primitive in used and used <= set(PRIMITIVES)
    plan_stages = np.array([s for *_, s, _ in acting])
    assert plan_stages[0] == 0 and np.all(np.diff(plan_stages) >= 0), "plan stages run in order"


def _drawer_over_bowl(opening: float):
    """LIBERO-Goal task 3 at init state 0 with the top drawer's joint at ``opening`` (m), and its expert."""
    import mujoco

    from mugil_envs.expert import ScriptedExpert

    env = gym.make("MuGIL/LIBERO-Goal", task_id=3, obs_mode="state")
    env.reset(seed=0, options={"init_state": 0})
    scene = env.unwrapped.scene
    model, data = scene.model, scene.data
    data.qpos[model.jnt_qposadr[model.joint("wooden_cabinet_1_top_level").id]] = opening
    mujoco.mj_forward(model, data)
    expert = ScriptedExpert(env.unwrapped)
    expert.reset()
    return env, expert


@pytest.mark.parametrize("opening", [0.0, -0.148])
def test_overhang_escape_only_under_an_open_drawer(opening):
    """The bowl in front of the cabinet: a shift out from under the drawer only when it is open over it."""
    from mugil_envs.expert.geometry import gripper_boxes, object_geometry, overhang_escape, overlap

    env, expert = _drawer_over_bowl(opening)
    try:
        scene = env.unwrapped.scene
        g = object_geometry(scene, "akita_black_bowl_1")
        grasp, yaw = expert.pick_place.grasp_pose("akita_black_bowl_1")
        parts = [(g.centre[:2], g.half[:2])] + [(c, h) for c, h, _ in gripper_boxes(grasp, yaw)]
        shift = overhang_escape(scene, "akita_black_bowl_1", parts, g.centre[2] - g.half[2], g.top, 0.25)
        model, data = scene.model, scene.data
        drawer = model.body("wooden_cabinet_1_cabinet_top").id
        boxes = []
        for k in range(model.ngeom):
            if model.geom_bodyid[k] == drawer and (model.geom_contype[k] or model.geom_conaffinity[k]):
                half = np.abs(data.geom_xmat[k].reshape(3, 3)) @ model.geom_size[k]  # a box geom's world AABB
                boxes.append((data.geom_xpos[k][:2], half[:2]))
        under = any(overlap(c, h, box) for c, h in parts for box in boxes)
    finally:
        env.close()
    if opening == 0.0:
        assert not under and not shift.any(), shift
    else:
        assert under, "the open drawer lies over the bowl or the hand"
        assert 0.0 < np.linalg.norm(shift) <= 0.16
        assert not any(overlap(c + shift, h, box) for c, h in parts for box in boxes), "shifted clear of the drawer"


def test_only_a_long_handle_sticking_out_is_held_as_a_handle_bar():
    """A frying pan's handle is found and gripped across, near the pan; a bowl and a mug have no handle bar."""
    from mugil_envs.expert import ScriptedExpert
    from mugil_envs.expert.geometry import object_geometry

    cases = [
        ("LIBERO-10-task", 2, "chefmate_8_frypan_1"),
        ("LIBERO-10", 4, "white_yellow_mug_1"),
        ("LIBERO-Goal", 3, "akita_black_bowl_1"),
    ]
    found = {}
    for suite, task_id, obj in cases:
        env = gym.make(f"MuGIL/{suite}", task_id=task_id, obs_mode="state")
        try:
            env.reset(seed=0, options={"init_state": 0})
            expert = ScriptedExpert(env.unwrapped)
            found[obj] = expert.pick_place.handle_bar(obj), object_geometry(env.unwrapped.scene, obj)
        finally:
            env.close()
    (point, yaw), pan = found["chefmate_8_frypan_1"]
    assert found["white_yellow_mug_1"][0] is None and found["akita_black_bowl_1"][0] is None
    off = point[:2] - pan.centre[:2]
    assert np.all(np.abs(point - pan.centre) <= pan.half), "the grip point is on the pan"
    assert np.linalg.norm(off) > 0.07, "out on the handle, away from the pan's middle"
    fingers = np.array([np.cos(yaw), np.sin(yaw)])
    assert abs(fingers @ off) / np.linalg.norm(off) < 0.2, "the finger line lies across the handle"


def test_a_slipped_object_is_picked_again():
    """An object that stays on the table as the hand rises (here: the fingers forced open) is picked again."""
    from mugil_envs.expert import ScriptedExpert

    env = gym.make("MuGIL/LIBERO-Object", task_id=0, obs_mode="state")
    try:
        env.reset(seed=0, options={"init_state": 0})
        expert = ScriptedExpert(env.unwrapped)
        expert.reset()
        trail, done, slipped = [], False, False
        while not done:
            action, primitive = expert.act()
            slipped |= bool(trail) and expert.stage_index < trail[-1][1]  # the expert went back: stop forcing
            if primitive == "lift" and expert.stage_index == 2 and not slipped:  # carrying's lift: it slips out
                action[6] = -1.0
            trail.append((primitive, expert.stage_index))
            _, _, terminated, truncated, info = env.step(action)
            done = terminated or truncated
    finally:
        env.close()
    assert info["is_success"], f"furthest stage {info['stage']}/{info['num_stages']}"
    plan = np.array([stage for _, stage in trail])
    back = int(np.flatnonzero(np.diff(plan) < 0)[0]) + 1
    assert trail[back] == ("approach", 0), "back to reaching the same object"
    forced = next(t for t, (p, stage) in enumerate(trail) if p == "lift" and stage == 2)  # a full lift: 18 steps
    assert back - forced <= 12, f"the slip is caught at once: {back - forced} steps of lifting after the fingers opened"


def test_an_object_touching_only_the_robot_is_not_supported():
    """``supported``: an object at rest is (the table), the same object lifted into the air is not."""
    import mujoco

    from mugil_envs.expert.geometry import supported

    env = gym.make("MuGIL/LIBERO-Object", task_id=0, obs_mode="state")
    try:
        env.reset(seed=0, options={"init_state": 0})
        scene = env.unwrapped.scene
        obj = "alphabet_soup_1"
        assert supported(scene, obj), "on the table"
        model, data = scene.model, scene.data
        joint = next(j for j in range(model.njnt) if model.jnt_bodyid[j] == scene.base.obj_body_id[obj])
        data.qpos[model.jnt_qposadr[joint] + 2] += 0.3  # 30 cm up, in free air
        mujoco.mj_forward(model, data)
        assert not supported(scene, obj), "lifted clear of everything"
    finally:
        env.close()


RECOVERED = {  # (suite, task, leaderboard episode): episodes that failed before a fix
    # lifted straight up, the bowl met the open drawer and fell out; the way out from under it ran
    # into the cream cheese, 1.8 cm tall, which the bowl now clears by rising first
    "overhang_beside_a_flat_box": ("LIBERO-Goal", 3, 1),
    # the bowl reached the drawer at the step limit: the drawer approach waited for its turn, and
    # the release waited for the hand to stall
    "in_time": ("LIBERO-Goal", 3, 9),
    # turning to the cream cheese's grasp the shorter way ran the wrist into its joint limit, and
    # the hand stopped short of the box
    "wrist_the_other_way": ("LIBERO-10", 7, 7),
    # a plate held at its rim slipped as it rose; picked again with a retry's wall-centred grasp, it
    # was carried tilted; picked again the way it was first, it is carried level
    "repick_the_same_way": ("LIBERO-Goal-lan", 5, 1),
    # the plate fell out of the fingers early in the carry, and the hand went on "correcting" the carry
    # for where the fallen plate lay, off the table; the drop is now caught and the plate picked again
    "dropped_in_the_carry": ("LIBERO-Goal-lan", 5, 0),
    # the moka pot placed on the stove first, the hand's way down to the knob swept it off the stove;
    # it now goes across over the pot, then down
    "over_the_pot_to_the_knob": ("LIBERO-10-lan", 2, 0),
}


@pytest.mark.parametrize("case", list(RECOVERED))
def test_recovered_episodes_succeed(case):
    """With the leaderboard's seed for that episode (run seed 0), within the suite's step limit."""
    from benchmarks.evaluate import episode_seed

    suite, task_id, episode = RECOVERED[case]
    env = gym.make(f"MuGIL/{suite}", task_id=task_id, obs_mode="state")
    try:
        *_, (_, _, _, _, last) = run_episode(env, init_state=episode, seed=episode_seed(0, suite, task_id, episode))
    finally:
        env.close()
    assert last["is_success"], f"furthest stage {last['stage']}/{last['num_stages']}"


def test_a_tilted_hand_grasps_pointing_down():
    """A hand tilted 0.15 rad before a pick (under the 0.2 rad limit over the object) is turned down to close."""
    from mugil_envs.expert import ScriptedExpert
    from mugil_envs.expert.motion import TILT_DOWN

    def tilt() -> float:
        return float(np.arccos(-expert.hand.frame()[2, 2]))

    env = gym.make("MuGIL/LIBERO-Object", task_id=0, obs_mode="state")
    try:
        env.reset(seed=0, options={"init_state": 0})
        expert = ScriptedExpert(env.unwrapped)
        expert.reset()
        for _ in range(30):
            if tilt() >= 0.15:
                break
            env.step(np.array([0, 0, 0, 0, 0.1, 0, -1.0], np.float32))
        assert 0.15 <= tilt() < 0.2, f"set-up: tilt {tilt():.3f} rad"
        primitive = "approach"
        while primitive != "grasp":
            action, primitive = expert.act()
            env.step(action)
        assert tilt() < TILT_DOWN, f"closing with the hand tilted {tilt():.3f} rad"
    finally:
        env.close()


LANDINGS = {  # (suite, task, leaderboard episode, objects, region): episodes that failed before a fix
    # the second moka pot went to the region's edge and slid off it (before the pots had a slot each)
    "two_on_one_region": ("LIBERO-10", 8, 9, ("moka_pot_1", "moka_pot_2"), "flat_stove_1_cook_region"),
    # the hand, not the mug, was on the microwave's centre line, and the mug met its wall
    "side_entry_centred": ("LIBERO-10", 9, 36, ("white_yellow_mug_1",), "microwave_1_heating_region"),
}


@pytest.mark.parametrize("case", list(LANDINGS))
def test_placed_objects_land_in_their_region(case):
    """The objects end with their body origins over the region (what LIBERO's goal checks), and the task succeeds.

    With the leaderboard's seed for that episode (run seed 0).
    """
    from benchmarks.evaluate import episode_seed

    suite, task_id, episode, objects, region = LANDINGS[case]
    seed = episode_seed(0, suite, task_id, episode)
    env = gym.make(f"MuGIL/{suite}", task_id=task_id, obs_mode="state")
    try:
        *_, (_, _, _, _, last) = run_episode(env, init_state=episode, seed=seed)
        scene = env.unwrapped.scene
        centre = scene.sim.data.get_site_xpos(region)[:2]
        frame = scene.sim.data.site_xmat[scene.sim.model.site_name2id(region)].reshape(3, 3)
        half = (np.abs(frame) @ np.abs(np.asarray(scene.base.object_sites_dict[region].size, float)))[:2]
        origins = {o: scene.data.xpos[scene.base.obj_body_id[o]][:2] for o in objects}
    finally:
        env.close()
    for name, xy in origins.items():
        assert (np.abs(xy - centre) < half).all(), f"{name} at {xy}, the region {centre} +- {half}"
    assert last["is_success"], f"furthest stage {last['stage']}/{last['num_stages']}"
