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


def test_eval_table_lists_each_failed_init_state(capsys):
    """``python -m mugil_envs.expert eval`` prints k/n and exactly the n - k failed states, with their stages."""
    from mugil_envs.expert import main

    main(["eval", "--suite", "LIBERO-Spatial", "--tasks", "0", "--states", "1", "3"])
    rows = [line for line in capsys.readouterr().out.splitlines() if line.startswith("| LIBERO-Spatial | 0 |")]
    assert len(rows) == 1, rows
    _, _, _, success, failed, instruction, _ = rows[0].split("|")
    wins, total = map(int, success.split("/"))
    entries = failed.split(") ")
    failures = [e.strip().rstrip(")") for e in entries if e.strip()]
    assert total == 2 and len(failures) == total - wins, rows[0]
    for entry in failures:
        state, stages = entry.split(" (")
        done, n = map(int, stages.split("/"))
        assert int(state) in (1, 3) and 0 <= done < n == 4, entry
    assert "black bowl" in instruction
