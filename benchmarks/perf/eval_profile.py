"""Where an evaluation's time goes, per env step, and how close each evaluator layout comes to the physics floor.

``python -m benchmarks.perf.eval_profile --run LABEL=CHECKPOINT [--run ...] [--suite LIBERO-Object]
[--tasks 0 1 2 3 4] [--rollouts 8] [--profile-rollouts 2] [--workers 2 4 8] [--write]``

For each checkpoint (an MDT or MuGIL run; its own observation mode, ``fast`` frames, coarse language, the
study's init states, seeds, step limits and settle steps):

1. **The profile.** ``--profile-rollouts`` episodes per task run in this process, the way
   ``benchmarks.evaluate`` runs them with ``workers=0``, with a timer around each part: scene
   construction (once per task: ``LiberoScene``, the MuJoCo model from LIBERO's XML; for image policies
   also the ``fast`` render twin and the renderer's GL context, built at the first frame), ``reset`` (besides
   the physics and frames inside it: the settle steps and the first observation count under those),
   physics (``LiberoScene.step``), the stage tracker (``StageTracker.update``), frames
   (``LiberoScene.render`` besides those builds: the cameras the agent reads), policy inference
   (``predict_action_chunk``) and the rest (observation assembly, wrappers, the episode loop). Each
   part's time is exclusive: a timed part inside another counts once, under the inner one.
2. **The layouts.** ``--rollouts`` episodes per task, evaluated whole (worker start-up, inter-process
   traffic and all) by ``benchmarks.evaluate.evaluate`` into a scratch folder: with ``--inline`` in this
   process (one core: how a study job evaluates beside another job's training), then per-episode workers
   (each with its own policy copy; the unbatched path) with 2 workers, and the batched path (envs in the
   workers, one policy call per round in the parent) with each of ``--workers``. Workers are spawned, so
   that their CPU seconds (user and system, all processes) are counted: the cost of a layout on a machine
   that other jobs keep busy.

The **floor** of a layout is its env steps' physics, plus for an image policy the frames it reads, at
the profile's cost per step, spread over the machine's cores: no layout of the same episodes on this
machine can take less. Each layout's wall time is reported against it.
"""

from __future__ import annotations

import argparse
import contextlib
import os
import sys
import tempfile
import time
from collections import defaultdict
from collections.abc import Iterator
from typing import Any

__all__ = ["main", "profile_evaluation", "time_layouts"]

_PARTS = ("construction", "reset", "physics", "tracker", "frames", "inference")
TARGETS = {"state": 1.5, "rgb": 2.0}
"""Wall time against the floor that an evaluation on the machine's cores should stay within, by observation mode."""


class _Timers:
    """Exclusive wall time per part: a part timed inside another is subtracted from the outer one."""

    def __init__(self) -> None:
        self.seconds: dict[str, float] = defaultdict(float)
        self.calls: dict[str, int] = defaultdict(int)
        self._stack: list[list] = []

    def wrap(self, part: str, fn):
        def timed(*args, **kwargs):
            frame = [part, time.perf_counter(), 0.0]  # part, start, time spent in timed children
            self._stack.append(frame)
            try:
                return fn(*args, **kwargs)
            finally:
                self._stack.pop()
                spent = time.perf_counter() - frame[1]
                self.seconds[part] += spent - frame[2]
                self.calls[part] += 1
                if self._stack:
                    self._stack[-1][2] += spent

        return timed


@contextlib.contextmanager
def _instrumented(timers: _Timers, agent_cls) -> Iterator[None]:
    """Time the parts' methods on their classes for the duration (restored afterwards)."""
    from mugil_envs.env import LiberoEnv
    from mugil_envs.sim.fast_render import FastRenderModel
    from mugil_envs.sim.render import SceneRenderer
    from mugil_envs.sim.scene import LiberoScene
    from mugil_envs.tasks.tracker import StageTracker

    patches = [
        (LiberoScene, "__init__", "construction"),
        (FastRenderModel, "__init__", "construction"),
        (SceneRenderer, "__init__", "construction"),
        (LiberoScene, "step", "physics"),
        (LiberoScene, "render", "frames"),
        (StageTracker, "update", "tracker"),
        (LiberoEnv, "reset", "reset"),
        (agent_cls, "predict_action_chunk", "inference"),
        (agent_cls, "predict_action_chunks", "inference"),
    ]
    patches = [(owner, name, part) for owner, name, part in patches if hasattr(owner, name)]
    originals = [(owner, name, owner.__dict__.get(name)) for owner, name, _ in patches]
    try:
        for owner, name, part in patches:
            setattr(owner, name, timers.wrap(part, getattr(owner, name)))
        yield
    finally:
        for owner, name, original in originals:
            if original is None:
                delattr(owner, name)
            else:
                setattr(owner, name, original)


def _spec(checkpoint: str, label: str, suite: str, tasks: tuple[int, ...], rollouts: int):
    from benchmarks.evaluate import AgentFactory, EvalSpec

    factory = AgentFactory("agents.registry:make_agent", {"spec": "mdt", "checkpoint": checkpoint}, label=label)
    return EvalSpec(
        agent=factory,
        suites=(suite,),
        task_ids=tasks,
        rollouts=rollouts,
        seed=0,  # the study's episodes
        env_kwargs={"render_quality": "fast"},
        preset="eval-profile",
    )


def profile_evaluation(spec) -> dict[str, Any]:
    """Run ``spec``'s episodes in this process and time their parts (seconds), with the env steps and frames."""
    import torch

    from benchmarks.evaluate.runner import EpisodeRunner

    torch.set_num_threads(1)
    probe = spec.agent()
    env_kwargs = {**dict(getattr(probe, "env_kwargs", None) or {}), **spec.env_kwargs}
    timers = _Timers()
    steps = 0
    with _instrumented(timers, type(probe)):
        start = time.perf_counter()
        runner = EpisodeRunner(spec, env_kwargs)
        try:
            for episode in spec.episodes():
                steps += runner.run(episode)["steps"]
        finally:
            runner.close()
        total = time.perf_counter() - start
    out: dict[str, Any] = {part: timers.seconds.get(part, 0.0) for part in _PARTS}
    out["rest"] = total - sum(out.values())
    obs_mode = env_kwargs.get("obs_mode", "state")
    return {
        **out,
        "total": total,
        "steps": steps,
        "episodes": len(spec.episodes()),
        "obs_mode": obs_mode,
        "frames_rendered": timers.calls.get("frames", 0),
        "builds": timers.calls.get("construction", 0),
    }


def time_layouts(spec, layouts: list[tuple[str, int, bool]]) -> list[dict[str, Any]]:
    """Evaluate ``spec`` whole once per ``(label, workers, batched)``; wall seconds, env steps, parent inference."""
    from benchmarks.evaluate import evaluate

    rows = []
    probe_cls = type(spec.agent())
    for label, workers, batched in layouts:
        timers = _Timers()
        with tempfile.TemporaryDirectory() as results, _instrumented(timers, probe_cls):
            start, cpu = time.perf_counter(), _cpu_seconds()
            # spawned workers are this process's children, so that their CPU time is counted once they are joined
            result = evaluate(spec, results, workers=workers, batched=batched, mp_context="spawn")
            wall, cpu = time.perf_counter() - start, _cpu_seconds() - cpu
        rows.append(
            {
                "label": label,
                "workers": workers,
                "batched": batched,
                "wall": wall,
                "cpu": cpu,
                "outcomes": {e.key: e.success for e in result.episodes},
                "steps": sum(e.steps for e in result.episodes),
                "successes": sum(e.success for e in result.episodes),
                "parent_inference": timers.seconds.get("inference", 0.0),
            }
        )
        _say(f"{label}: {wall:.1f} s wall, {cpu:.0f} CPU s, {rows[-1]['steps']} env steps")
    return rows


def _say(line: str) -> None:
    print(line, file=sys.stderr, flush=True)


def _cpu_seconds() -> float:
    """User and system CPU seconds of this process and its joined children."""
    import resource

    own, children = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
    return own.ru_utime + own.ru_stime + children.ru_utime + children.ru_stime


def report(label: str, checkpoint: str, profile: dict[str, Any], layouts: list[dict[str, Any]], cores: int) -> str:
    """One checkpoint's section: the parts table and the layouts against the floor."""
    from benchmarks.tables import markdown_table

    steps, total = profile["steps"], profile["total"]
    rows = [
        [part, f"{profile[part]:.1f}", f"{1e3 * profile[part] / steps:.2f}", f"{profile[part] / total:.0%}"]
        for part in (*_PARTS, "rest")
    ]
    rows.append(["total", f"{total:.1f}", f"{1e3 * total / steps:.2f}", "100%"])
    image = profile["obs_mode"] != "state"
    per_step = (profile["physics"] + (profile["frames"] if image else 0.0)) / steps
    target = TARGETS["rgb" if image else "state"]
    floor_name = "physics and frames" if image else "physics"
    lrows = []
    reference = layouts[0]["outcomes"]
    for r in layouts:
        gained = sum(r["outcomes"][k] and not reference[k] for k in reference)
        lost = sum(reference[k] and not r["outcomes"][k] for k in reference)
        floor = per_step * r["steps"] / cores
        ratio = r["wall"] / floor
        lrows.append(
            [
                r["label"],
                f"{r['wall']:.1f}",
                f"{r['cpu']:.0f}",
                str(r["steps"]),
                f"{floor:.1f}",
                f"**{ratio:.2f}x**",
                "yes" if ratio <= target else "no",
                f"{r['parent_inference']:.1f}" if r["batched"] else "-",
                str(r["successes"]),
                f"+{gained} / -{lost}",
            ]
        )
    return "\n".join(
        [
            f"## {label}",
            "",
            f"`{checkpoint}` ({profile['obs_mode']} observations). The profile: {profile['episodes']} episodes in one "
            f"process, one torch thread, {steps} env steps, {profile['frames_rendered']} frame renders, "
            f"{profile['builds']} scene builds.",
            "",
            markdown_table(["part", "seconds", "ms per env step", "share"], rows),
            "",
            "The layouts: the same checkpoint on more episodes, each layout "
            f"a whole `evaluate` call (start-up included). Floor: their env steps' {floor_name} at the profile's "
            f"{1e3 * per_step:.2f} ms per step, over {cores} cores. Target: within {target}x. *vs first layout*: "
            "episodes that succeeded here and failed in the first layout, and the reverse (the same episodes and "
            "seeds; a batched call may round otherwise).",
            "",
            markdown_table(
                [
                    "layout",
                    "wall s",
                    "CPU s",
                    "env steps",
                    "floor s",
                    "vs floor",
                    f"within {target}x",
                    "parent inference s",
                    "successes",
                    "vs first layout",
                ],
                lrows,
            ),
        ]
    )


def main(argv: list[str] | None = None) -> None:
    """Profile each ``--run`` checkpoint and time the layouts; print (and with ``--write`` save) the tables."""
    from benchmarks.perf.report import emit

    parser = argparse.ArgumentParser(prog="python -m benchmarks.perf.eval_profile", description=__doc__.splitlines()[0])
    parser.add_argument(
        "--run",
        action="append",
        required=True,
        metavar="LABEL=CHECKPOINT",
        help="an MDT or MuGIL checkpoint and its section's name; repeatable",
    )
    parser.add_argument("--suite", default="LIBERO-Object")
    parser.add_argument("--tasks", type=int, nargs="+", default=[0, 1, 2, 3, 4])
    parser.add_argument("--rollouts", type=int, default=8, help="episodes per task for the layouts")
    parser.add_argument("--profile-rollouts", type=int, default=2, help="episodes per task for the profile")
    parser.add_argument("--workers", type=int, nargs="+", default=[4, 8], help="batched layouts' worker counts")
    parser.add_argument("--inline", action="store_true", help="also time the in-process layout (workers=0)")
    parser.add_argument("--note", default="", help="a sentence for the table's header")
    parser.add_argument("--write", action="store_true", help="save as benchmarks/perf/results/eval_profile.md")
    args = parser.parse_args(argv)
    runs = []
    for item in args.run:
        label, sep, checkpoint = item.partition("=")
        if not sep or not label or not os.path.isfile(checkpoint):
            parser.error(f"--run expects LABEL=CHECKPOINT with an existing checkpoint file, got {item!r}")
        runs.append((label, checkpoint))
    cores = os.cpu_count() or 1
    layouts = [("in process (workers=0)", 0, False)] if args.inline else []
    layouts += [("per-episode workers, 2 workers", 2, False)]
    layouts += [(f"batched, {w} workers", w, True) for w in args.workers]
    sections = []
    for label, checkpoint in runs:
        tasks = tuple(args.tasks)
        profile = profile_evaluation(_spec(checkpoint, label, args.suite, tasks, args.profile_rollouts))
        _say(f"{label}: profiled {profile['episodes']} episodes in {profile['total']:.1f} s")
        timed = time_layouts(_spec(checkpoint, label, args.suite, tasks, args.rollouts), layouts)
        sections.append(report(label, checkpoint, profile, timed, cores))
        _say(sections[-1])  # a long run cut short keeps what it measured
    body = "\n\n".join(
        [
            f"{args.suite} tasks {args.tasks}: the profile on {args.profile_rollouts} episodes per task, the layouts "
            f"on {args.rollouts} (the study's seeds and init states, coarse language, `fast` frames).",
            *sections,
        ]
    )
    emit("eval_profile", "Where an evaluation's time goes", body, args.write, args.note)


if __name__ == "__main__":
    main()
