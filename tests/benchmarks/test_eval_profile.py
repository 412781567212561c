"""The evaluation profile's report: ratios against the floor and outcome flips between layouts."""

from benchmarks.perf.eval_profile import report


def _profile(obs_mode: str) -> dict:
    parts = {"construction": 2.0, "reset": 0.5, "physics": 10.0, "tracker": 0.1, "frames": 4.0, "inference": 3.0}
    return {
        **parts,
        "rest": 0.4,
        "total": 20.0,
        "steps": 2000,
        "episodes": 10,
        "obs_mode": obs_mode,
        "frames_rendered": 400,
        "builds": 10,
    }


def _layout(label: str, wall: float, outcomes: dict, batched: bool) -> dict:
    return {
        "label": label,
        "workers": 2,
        "batched": batched,
        "wall": wall,
        "cpu": 2 * wall,
        "steps": 4000,
        "successes": sum(outcomes.values()),
        "outcomes": outcomes,
        "parent_inference": 1.0,
    }


def test_the_floor_is_physics_for_state_and_physics_plus_frames_for_images():
    first = _layout("per-episode", 30.0, {("S", 0, 0): True, ("S", 0, 1): False}, False)
    second = _layout("batched", 45.0, {("S", 0, 0): False, ("S", 0, 1): True}, True)
    state = report("state", "ckpt", _profile("state"), [first, second], cores=2)
    # floor: 5 ms of physics per step x 4000 steps / 2 cores = 10 s
    assert "| per-episode | 30.0 | 60 | 4000 | 10.0 | **3.00x** | no | - | 1 | +0 / -0 |" in state
    assert "| batched | 45.0 | 90 | 4000 | 10.0 | **4.50x** | no | 1.0 | 1 | +1 / -1 |" in state
    image = report("image", "ckpt", _profile("rgb"), [first], cores=2)
    # floor: (10 + 4) s over 2000 steps = 7 ms per step x 4000 / 2 = 14 s; target 2x
    assert "| per-episode | 30.0 | 60 | 4000 | 14.0 | **2.14x** | no |" in image
