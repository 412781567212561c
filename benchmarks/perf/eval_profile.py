"""Where an evaluation's time goes, per env step: construction, reset, physics, tracker, frames, inference, the rest.

``python -m benchmarks.perf.eval_profile --agent SPEC [--checkpoint PATH] [--suite LIBERO-Object]
[--episodes 10] [--write]`` runs episodes of the study's protocol (its init states, seeds, step limits
and settle steps; coarse language, ``fast`` frames) in this process, the way ``benchmarks.evaluate``
runs them with ``workers=0``, with a timer around each part:

* env construction (``gymnasium.make``) and ``reset`` (besides the physics and frames inside it:
  the settle steps and the first observation are counted under those);
* physics (``LiberoScene.step``), the stage tracker (``StageTracker.update``), frames
  (``LiberoScene.render``: the cameras the agent reads);
* policy inference (the agent's ``predict_action_chunk``);
* the rest: observation assembly, wrappers, the episode loop.

Each part's time is exclusive (a timed part inside another counts once, under the inner one). In
this layout nothing crosses processes; with worker processes the records of finished episodes do,
once per episode. The "physics only" line is what the same env steps cost in physics alone, the
floor any layout of this evaluation on one core has, and "frames" the floor for the frames the agent
reads; the ratios say how far the whole evaluation is from them.
"""

from __future__ import annotations

import argparse
import contextlib
import time
from collections import defaultdict
from collections.abc import Iterator

__all__ = ["main", "profile_evaluation"]

_PARTS = ("construction", "reset", "physics", "tracker", "frames", "inference")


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
    import gymnasium

    from mugil_envs.env import LiberoEnv
    from mugil_envs.sim.scene import LiberoScene
    from mugil_envs.tasks.tracker import StageTracker

    patches = [(LiberoScene, "step", "physics"), (LiberoScene, "render", "frames"), (StageTracker, "update", "tracker"),
               (LiberoEnv, "reset", "reset"), (agent_cls, "predict_action_chunk", "inference")]  # fmt: skip
    originals = [(owner, name, owner.__dict__.get(name)) for owner, name, _ in patches]
    make = gymnasium.make
    try:
        for owner, name, part in patches:
            setattr(owner, name, timers.wrap(part, getattr(owner, name)))
        gymnasium.make = timers.wrap("construction", make)
        yield
    finally:
        for owner, name, original in originals:
            if original is None:
                delattr(owner, name)
            else:
                setattr(owner, name, original)
        gymnasium.make = make


def profile_evaluation(agent: str, checkpoint: str | None, suite: str, episodes: int) -> dict[str, float]:
    """Run ``episodes`` (the study's first ones of ``suite``: task by task) and time their parts (seconds)."""
    import torch

    from benchmarks.evaluate import AgentFactory, EvalSpec
    from benchmarks.evaluate.runner import EpisodeRunner
    from benchmarks.study import EVAL_SEED, ROLLOUTS

    torch.set_num_threads(1)
    kwargs = {"spec": agent, **({"checkpoint": checkpoint} if checkpoint else {})}
    spec = EvalSpec(agent=AgentFactory("agents.registry:make_agent", kwargs, label=agent), suites=(suite,),
                    rollouts=ROLLOUTS, seed=EVAL_SEED, env_kwargs={"render_quality": "fast"})  # fmt: skip
    probe = spec.agent()
    env_kwargs = {**dict(getattr(probe, "env_kwargs", None) or {}), **spec.env_kwargs}
    todo = spec.episodes()[::ROLLOUTS][:episodes]  # the first episode of each task, then further ones
    if len(todo) < episodes:
        todo += [e for e in spec.episodes() if e not in todo][: episodes - len(todo)]
    timers = _Timers()
    steps = 0
    with _instrumented(timers, type(probe)):
        start = time.perf_counter()
        runner = EpisodeRunner(spec, env_kwargs)
        try:
            for episode in todo:
                steps += runner.run(episode)["steps"]
        finally:
            runner.close()
        total = time.perf_counter() - start
    out = {part: timers.seconds.get(part, 0.0) for part in _PARTS}
    out["rest"] = total - sum(out.values())
    return {**out, "total": total, "steps": float(steps), "episodes": float(len(todo)),
            "frames_rendered": float(timers.calls.get("frames", 0))}  # fmt: skip


def main(argv: list[str] | None = None) -> None:
    """Profile one agent's evaluation; print (and with ``--write`` save) the table."""
    from benchmarks.perf.report import emit
    from benchmarks.tables import markdown_table

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--agent", required=True, help="an agent spec (mdt, mugil, scripted, random, ...)")
    parser.add_argument("--checkpoint", default=None)
    parser.add_argument("--suite", default="LIBERO-Object")
    parser.add_argument("--episodes", type=int, default=10)
    parser.add_argument("--name", default="eval_profile", help="with --write: results/NAME.md")
    parser.add_argument("--write", action="store_true")
    args = parser.parse_args(argv)
    t = profile_evaluation(args.agent, args.checkpoint, args.suite, args.episodes)
    steps, total = t["steps"], t["total"]
    rows = [[part, f"{t[part]:.1f}", f"{1e3 * t[part] / steps:.2f}", f"{t[part] / total:.0%}"]
            for part in (*_PARTS, "rest")]  # fmt: skip
    rows.append(["total", f"{total:.1f}", f"{1e3 * total / steps:.2f}", "100%"])
    body = "\n".join([
        f"`{args.agent}`{f' (`{args.checkpoint}`)' if args.checkpoint else ''} on {args.suite}, {int(t['episodes'])} "
        f"episodes of the study's protocol in one process, one torch thread: {int(steps)} env steps, "
        f"{int(t['frames_rendered'])} frame renders.", "",
        markdown_table(["part", "seconds", "ms per env step", "share"], rows), "",
        f"Against physics alone (the same env steps): **{total / t['physics']:.2f}x**; against physics plus the "
        f"frames: **{total / (t['physics'] + t['frames']):.2f}x**.",
    ])  # fmt: skip
    emit(args.name, "Where an evaluation's time goes", body, args.write)


if __name__ == "__main__":
    main()
