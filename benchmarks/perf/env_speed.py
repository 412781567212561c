"""Env steps/s, reset time and renderer fps, ours against LIBERO's own envs, in one run.

``python -m benchmarks.perf.env_speed [--suite LIBERO-10 --task 3 --steps 100] [--write]`` prints a
ratio table (ours / upstream); ``--write`` also writes it to ``benchmarks/perf/results/env_speed.md``
with the command, machine and date. Upstream "physics-only" is ``ControlEnv`` with no renderer and
no camera observations; upstream "rgb" is ``OffScreenRenderEnv`` with one 128x128 agentview, which
renders every step (with robosuite's geom-group write guarded, so that it draws the white Panda, as
LIBERO's datasets show it: :mod:`mugil_envs.sim.mjv_arrays`); upstream "renderer" is robosuite's
``sim.render`` of that camera on a fixed state. Ours: ``physics="exact"`` (the default) and
``"robosuite"`` (robosuite's own loop); rgb every step, and in open-loop chunks
(:class:`mugil_envs.wrappers.ActionChunk`, the frame of each chunk's last step rendered), as an
action-chunking agent is evaluated. Upstream is measured first, in a
clean process state (before any of our renderers exist).
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Callable

import numpy as np

import mugil_envs  # noqa: F401  (sets MUJOCO_GL before robosuite is imported)
from benchmarks.perf.upstream import libero_env, libero_init_states
from mugil_envs.constants import RENDER_QUALITIES
from mugil_envs.tasks.suites import get_task


def _time(fn: Callable[[], object], repeats: int) -> float:
    start = time.perf_counter()
    for _ in range(repeats):
        fn()
    return (time.perf_counter() - start) / repeats


class _Stepper:
    """One env under measurement: ``reset()`` to the same start, ``step(action)``."""

    def __init__(self, env, reset: Callable[[], object], step: Callable[[np.ndarray], object]):
        self.env, self.reset, self.step = env, reset, step


def _upstream(task, size: int | None = None) -> _Stepper:
    """LIBERO's ``ControlEnv`` (no renderer), or with ``size`` its guarded ``OffScreenRenderEnv`` (one agentview)."""
    env, init = libero_env(task, size), libero_init_states(task)

    def reset():  # hard resets, as shipped
        env.seed(0)
        env.reset()
        env.set_init_state(init[0])

    return _Stepper(env, reset, env.step)


def measure_upstream_rgb(task, steps: int, size: int) -> dict[str, float]:
    """Steps/s, reset seconds and renderer fps of LIBERO's ``OffScreenRenderEnv`` (renders every step)."""
    bench = _upstream(task, size)
    try:
        reset_s = _time(bench.reset, 2)
        actions = np.random.default_rng(0).uniform(-1, 1, (steps, 7))
        start = time.perf_counter()
        for action in actions:
            bench.step(action)
        result = {"steps_per_s": steps / (time.perf_counter() - start), "reset_s": reset_s}
        sim = bench.env.env.sim
        result["render_fps"] = 1 / _time(lambda: sim.render(camera_name="agentview", width=size, height=size), 20)
        return result
    finally:
        bench.env.close()


def _our_physics(task, physics: str) -> _Stepper:
    import gymnasium as gym

    env = gym.make(f"MuGIL/{task.suite}", task_id=task.index, obs_mode="state", physics=physics)
    env.reset(seed=0, options={"init_state": 0})  # builds the scene: not timed
    return _Stepper(env, lambda: env.reset(seed=0, options={"init_state": 0}), env.step)


def measure_physics_interleaved(task, steps: int, repeats: int, modes: tuple[str, ...]) -> list[dict[str, float]]:
    """Steps/s and reset seconds of LIBERO's ``ControlEnv``, then of ours in each physics mode, interleaved.

    All envs are built first; then each of ``repeats`` rounds resets every env and times ``steps`` random
    actions on each in turn, so a change in the machine's load falls on all of them alike. Returns, per env
    (upstream first), the median over rounds. No renderer exists in this process yet.
    """
    envs = [_upstream(task), *(_our_physics(task, m) for m in modes)]
    actions = np.random.default_rng(0).uniform(-1, 1, (steps, 7))
    rates: list[list[float]] = [[] for _ in envs]
    resets: list[list[float]] = [[] for _ in envs]
    try:
        for _ in range(repeats):
            for i, bench in enumerate(envs):
                resets[i].append(_time(bench.reset, 1))
                start = time.perf_counter()
                for action in actions:
                    bench.step(action)
                rates[i].append(steps / (time.perf_counter() - start))
        return [
            {"steps_per_s": float(np.median(r)), "reset_s": float(np.median(t))}
            for r, t in zip(rates, resets, strict=True)
        ]
    finally:
        for bench in envs:
            bench.env.close()


def measure_ours_rgb(task, steps: int, size: int, quality: str, chunk: int = 1) -> dict[str, float]:
    """Steps/s, reset seconds (settle steps included) and renderer fps of ``MuGIL/<suite>`` with one camera.

    ``chunk > 1`` steps open-loop chunks through :class:`mugil_envs.wrappers.ActionChunk`. The first
    reset, which builds the scene (and for ``fast`` the decimated render model, from the mesh cache
    once it is warm), is not timed.
    """
    import gymnasium as gym

    env = gym.make(f"MuGIL/{task.suite}", task_id=task.index, obs_mode="rgb", camera_size=size, render_quality=quality)
    if chunk > 1:
        from mugil_envs.wrappers import ActionChunk

        env = ActionChunk(env, max_actions=chunk)
    try:
        env.reset(seed=0, options={"init_state": 0})
        reset_s = _time(lambda: env.reset(seed=0, options={"init_state": 0}), 2)
        actions = np.random.default_rng(0).uniform(-1, 1, (steps, 7)).astype(np.float32)
        start = time.perf_counter()
        for i in range(0, steps, chunk):
            env.step(actions[i : i + chunk] if chunk > 1 else actions[i])
        result = {"steps_per_s": steps / (time.perf_counter() - start), "reset_s": reset_s}
        scene = env.unwrapped.scene
        result["render_fps"] = 1 / _time(lambda: scene.render(("agentview",), size), 20)
        return result
    finally:
        env.close()


def main(argv: list[str] | None = None) -> None:
    """Measure upstream first, then ours, and print (and with ``--write`` save) the ratio tables."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--suite", default="LIBERO-10")
    parser.add_argument("--task", type=int, default=3)
    parser.add_argument("--steps", type=int, default=100)
    parser.add_argument("--size", type=int, default=128)
    parser.add_argument("--repeats", type=int, default=5, help="interleaved rounds of the physics-only rows")
    parser.add_argument("--write", action="store_true", help="also write benchmarks/perf/results/env_speed.md")
    parser.add_argument("--note", default="", help="a sentence for the header, e.g. what else ran on the machine")
    args = parser.parse_args(argv)
    task = get_task(args.suite, args.task)
    upstream, *physics = measure_physics_interleaved(task, args.steps, args.repeats, ("exact", "robosuite", "lean"))
    upstream_rgb = measure_upstream_rgb(task, args.steps, args.size)
    n, size = args.steps, args.size
    rows = [
        ("physics only, exact", physics[0], upstream),
        ("physics only, robosuite's loop", physics[1], upstream),
        ("physics only, lean (not bit-identical)", physics[2], upstream),
        *((f"rgb {size}² agentview, {q}", measure_ours_rgb(task, n, size, q), upstream_rgb) for q in RENDER_QUALITIES),
        *(
            (
                f"rgb {size}² agentview, fast, chunks of {k}",
                measure_ours_rgb(task, n, size, "fast", chunk=k),
                upstream_rgb,
            )
            for k in (5, 10)
        ),
    ]
    lines = [
        f"{task.name}; ours and LIBERO's envs in the same run. Physics only: the median of {args.repeats} "
        f"interleaved rounds of {n} steps (LIBERO's env, then ours in each mode, every round). Rgb: LIBERO's "
        "first, before any of our renderers exists, then ours.",
        "",
        "| mode | ours steps/s | LIBERO steps/s | ratio | ours reset s | LIBERO reset s | ratio |",
        "|---|---|---|---|---|---|---|",
        *(
            f"| {mode} | {o['steps_per_s']:.1f} | {u['steps_per_s']:.1f} | {o['steps_per_s'] / u['steps_per_s']:.2f}x "
            f"| {o['reset_s']:.2f} | {u['reset_s']:.2f} | {u['reset_s'] / o['reset_s']:.1f}x faster |"
            for mode, o, u in rows
        ),
        "",
        f"| renderer alone, one {size}² camera | ours fps | LIBERO fps | ratio |",
        "|---|---|---|---|",
        *(
            f"| {mode.split(', ')[1]} | {o['render_fps']:.1f} | {u['render_fps']:.1f} | "
            f"{o['render_fps'] / u['render_fps']:.2f}x |"
            for mode, o, u in rows[3:5]
        ),
    ]
    text = "\n".join(lines) + "\n"
    print(text)
    if args.write:
        from benchmarks.perf.report import write_report

        write_report("env_speed", "Env speed: ours against LIBERO's own envs", text, args.note)


if __name__ == "__main__":
    main()
