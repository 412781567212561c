"""The benchmark job: demos -> annotation -> training -> evaluation -> results -> leaderboard.

``python -m benchmarks.run --agent mugil`` runs the ``quick`` preset end to end; every stage is
cached under ``--out`` (default ``runs/``), so a second run reuses what exists and an
interrupted one resumes (demo generation, annotation, training and evaluation are each
resumable). Results go to ``leaderboard/results/<run id>.json`` and the leaderboard pages
(``leaderboard/README.md``, per-suite tables, stage-wise plots) are regenerated from all of them.

Examples::

    python -m benchmarks.run --agent mugil                         # quick: one suite on a laptop CPU
    python -m benchmarks.run --agent mdt --preset smoke            # CI-sized, about two minutes
    python -m benchmarks.run --agent scripted --suite all --rollouts 20
    python -m benchmarks.run --agent scripted --suite LIBERO-Goal --tasks 3 5 --rollouts 10   # a quick check
    python -m benchmarks.run --agent mugil --preset paper --suite all --data /path/to/libero/datasets
    python -m benchmarks.run --agent mugil --checkpoint runs/train/x/checkpoint.pt --eval-language oracle-fine
"""

from __future__ import annotations

import argparse
import hashlib
import sys
import time
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

from agents.names import LEARNED
from benchmarks.pipeline import annotate_demos, checkpoint_config, expert_demos, say, train_or_reuse
from benchmarks.results import add_output_options, resolve_outputs
from mugil_envs.constants import PHYSICS_MODES
from mugil_envs.errors import add_debug_option, run_main
from mugil_envs.tasks.suites import resolve_suites, select_tasks

__all__ = ["PRESETS", "RunPreset", "check_requirements", "main", "parser", "run"]


@dataclass(frozen=True)
class RunPreset:
    """What one preset runs. Sizes were chosen by measurement on a 2-core CPU (README "Presets").

    Attributes:
        suite: default suite (``--suite`` overrides; ``all`` = the four evaluation suites).
        task_ids: tasks per suite (``None``: all).
        demos_per_task: expert demonstrations generated per task.
        image_size: demo frame side (pixels).
        cameras: cameras the demos record (``()``: none, for privileged-state training).
        render_quality: ``fast`` or ``full`` for demos and evaluation.
        train_preset: the ``agents.train`` preset.
        rollouts: evaluation episodes per task.
        max_steps: one step limit for every suite, or ``None`` for the per-suite limits.
        settle_steps: uncounted settle no-ops after each reset.
    """

    suite: str
    task_ids: tuple[int, ...] | None
    demos_per_task: int
    image_size: int
    render_quality: str
    train_preset: str
    rollouts: int
    max_steps: int | None = None
    settle_steps: int = 10
    cameras: tuple[str, ...] = ("agentview", "eye_in_hand")


PRESETS = {
    "smoke": RunPreset(
        "LIBERO-Object", (0,), demos_per_task=2, image_size=32, render_quality="fast", train_preset="smoke", rollouts=2
    ),
    # The study's protocol on one suite (benchmarks.study): 20 state-only demos (the quick policy reads privileged
    # state) and 20 rollouts per task.
    "quick": RunPreset(
        "LIBERO-Object",
        None,
        demos_per_task=20,
        image_size=32,
        render_quality="fast",
        train_preset="quick",
        rollouts=20,
        cameras=(),
    ),
    # The paper's protocol: 20 demos and 20 rollouts per task, MDT/MoDE's 520 steps and 5 settle steps.
    "paper": RunPreset(
        "all",
        None,
        demos_per_task=20,
        image_size=128,
        render_quality="full",
        train_preset="paper",
        rollouts=20,
        max_steps=520,
        settle_steps=5,
    ),
}
"""Every preset trains on demos from freshly sampled scenes; LIBERO's fixed init states are the evaluation's."""


def make_demos(preset: RunPreset, suites: tuple[str, ...], out: Path, workers: int) -> Path:
    """Generate (or finish generating) the preset's expert demos; returns their folder."""
    frames = f"{preset.image_size}-{preset.render_quality}" if preset.cameras else "state"
    folder = out / "demos" / f"sampled-{preset.demos_per_task}x{frames}"
    tasks = select_tasks(suites, preset.task_ids)
    say(
        f"demos: {len(tasks)} tasks x {preset.demos_per_task} expert demos from sampled scenes "
        f"({f'{preset.image_size}px' if preset.cameras else 'no frames'}) -> {folder}"
    )
    return expert_demos(
        tasks, folder, preset.demos_per_task, preset.image_size, preset.render_quality, workers, preset.cameras
    )


def annotate(data: Path, out: Path) -> Path:
    """Annotate every demo file of ``data`` (template generator, S = 4); returns the annotated folder."""
    key = hashlib.sha256(str(data.resolve()).encode()).hexdigest()[:10]
    folder = out / "annotated" / f"{data.name}-{key}"
    rows = annotate_demos(data, folder)
    done = sum(r["status"] == "annotated" for r in rows)
    say(f"annotate: {done} files annotated, {len(rows) - done} reused -> {folder}")
    return folder


def train_agent(
    agent: str, preset: RunPreset, data: Path, out: Path, suite_key: str, overrides: dict[str, Any] | None = None
) -> Path:
    """Train ``agent`` on ``data`` (or resume / reuse a finished run); returns the checkpoint.

    ``overrides`` (``--set``) change the training config; the run's folder carries their digest, so
    runs with other overrides never reuse each other's checkpoints.
    """
    folder = f"{agent}-{preset.train_preset}-{suite_key}-{data.name}" + (f"-{_digest(overrides)}" if overrides else "")
    return train_or_reuse(agent, preset.train_preset, data, out / "train" / folder, overrides)


def check_requirements(args: argparse.Namespace) -> None:
    """What the run will need, checked before any demo is made: the training config and its text encoder.

    Sets ``args.overrides`` from ``--set``. Raises ``ValueError`` for a bad ``--set`` and for a text
    encoder that cannot load here (the ``paper`` preset's CLIP without ``open_clip`` or its weights),
    naming the way out.
    """
    args.overrides = {}
    if args.set:
        from agents.train import parse_overrides

        args.overrides = parse_overrides(args.set)
    trains = args.agent in LEARNED and not args.checkpoint
    if args.overrides and not trains:
        raise ValueError(
            f"--set changes a training config: it is for --agent {'/'.join(LEARNED)} without "
            f"--checkpoint, got --agent {args.agent}" + (" --checkpoint" if args.checkpoint else "")
        )
    if not trains:
        return
    from agents.checkpoint import policy_class
    from agents.language import LanguageEncoderUnavailable, require_encoder

    config = policy_class(args.agent).config_class.preset(PRESETS[args.preset].train_preset, **args.overrides)
    try:
        require_encoder(config.language_encoder)
    except LanguageEncoderUnavailable as error:  # the user's set-up, not a bug: a one-line error
        raise ValueError(f"--preset {args.preset}: {error}") from error


def run(args: argparse.Namespace) -> Path:
    """Run the pipeline for parsed ``args``; returns the result file."""
    from benchmarks.evaluate import AgentFactory, EvalSpec, evaluate
    from benchmarks.leaderboard import build, write
    from benchmarks.results import load_results

    preset = PRESETS[args.preset]
    if args.rollouts is not None:
        preset = replace(preset, rollouts=args.rollouts)
    suites = resolve_suites(args.suite or preset.suite)
    if args.tasks is not None:
        try:  # a clear error for an id out of range, before any work
            select_tasks(suites, args.tasks)
        except ValueError as error:
            raise ValueError(f"--tasks {' '.join(map(str, args.tasks))}: {error}") from error
        preset = replace(preset, task_ids=tuple(args.tasks))
    suite_key = "all" if len(suites) > 1 else suites[0]
    out = Path(args.out)
    plugin = _is_plugin(args.agent)
    outside = plugin or args.agent.startswith(("openpi:", "sb3:"))
    agent_kwargs: dict[str, Any] = dict(args.agent_arg) if plugin else {"spec": args.agent}
    if args.agent_arg and not outside:
        raise ValueError(
            f"--agent-arg is for outside agents (package.module:factory, openpi:HOST:PORT, sb3:PATH), "
            f"got --agent {args.agent}"
        )
    if args.agent_arg and not plugin:  # openpi: and sb3: take them as constructor keywords
        agent_kwargs.update(dict(args.agent_arg))
    config: dict[str, Any] = {}
    # frames: the flag; else an outside agent's declared quality (LIBERO's `full` meshes unless it declares one),
    # a learned agent's training quality (below) and the preset's for the rest
    quality = args.render_quality or (None if outside else preset.render_quality)
    env_kwargs: dict[str, Any] = {"render_quality": quality} if quality else {}
    if args.physics != "exact":  # the default stays out of the run's identity, so earlier runs still resume
        env_kwargs["physics"] = args.physics
    if args.agent in LEARNED:
        checkpoint = Path(args.checkpoint) if args.checkpoint else None
        if checkpoint is None:
            data = Path(args.data) if args.data else make_demos(preset, suites, out, args.workers)
            checkpoint = train_agent(args.agent, preset, annotate(data, out), out, suite_key, args.overrides)
        from agents.checkpoint import load_checkpoint

        payload = load_checkpoint(checkpoint)
        if not args.render_quality:  # the frames it was trained on
            env_kwargs["render_quality"] = payload["env_kwargs"].get("render_quality") or preset.render_quality
        agent_kwargs["checkpoint"] = str(checkpoint)
        config = checkpoint_config(checkpoint, payload)
    elif args.agent == "random":
        agent_kwargs["seed"] = args.seed
    if args.agent in ("scripted", "random"):
        env_kwargs["obs_mode"] = "state"  # no frames needed: privileged or blind
    if args.checkpoint and args.agent not in LEARNED:
        raise ValueError(f"--checkpoint is for the learned agents {LEARNED}, got --agent {args.agent}")
    label = args.agent_label or args.agent
    if args.agent.startswith("openpi:"):  # the policy behind the address is part of the run: its metadata
        config["server_metadata"] = server_metadata(args.agent, {k: v for k, v in agent_kwargs.items() if k != "spec"})
        if not args.agent_label and config["server_metadata"]:
            label = f"{args.agent} [{_digest(config['server_metadata'])}]"
    factory = (
        AgentFactory(args.agent, agent_kwargs, label=label)
        if plugin
        else AgentFactory("agents.registry:make_agent", agent_kwargs, label=label)
    )
    spec = EvalSpec(
        agent=factory,
        suites=suites,
        task_ids=preset.task_ids,
        rollouts=preset.rollouts,
        seed=args.seed,
        language=args.eval_language,
        max_steps=preset.max_steps,
        settle_steps=preset.settle_steps,
        env_kwargs=env_kwargs,
        preset=args.preset,
        config=config,
    )
    recorder = None
    if args.rerun:
        from benchmarks.recording import RerunRecorder

        recorder = RerunRecorder(str(args.rerun))
    episodes = len(spec.episodes())
    say(f"evaluate: {args.agent} on {', '.join(suites)}, {episodes} episodes, {args.workers} workers")
    from mugil_envs.progress import progress_bar

    bar = progress_bar(total=episodes, desc="evaluate", unit="episode", dynamic_ncols=True)

    def progress(record, done: int, total: int) -> None:
        if bar.n == 0:  # resumed from a journal: the rate counts only the episodes run now
            bar.initial = bar.n = done - 1
        bar.total = total
        bar.set_postfix(success=f"{record.success}")
        bar.update(done - bar.n)

    try:
        result = evaluate(
            spec,
            args.results,
            workers=args.workers,
            ray_address=args.ray,
            recorder=recorder,
            progress=progress,
            batched=args.batched,
        )
    finally:
        bar.close()
    path = Path(args.results) / f"{spec.run_id()}.json"
    rate = sum(e.success for e in result.episodes) / max(1, len(result.episodes))
    from benchmarks.tables import task_table

    print(task_table(result.episodes), flush=True)
    say(f"results: {rate:.1%} success over {len(result.episodes)} episodes -> {path}")
    files = build(load_results(args.results))
    write(files, args.leaderboard)
    say(f"leaderboard: {len(files)} files regenerated in {args.leaderboard}/ (README.md, tables, stage-wise plots)")
    return path


def _agent_arg(item: str) -> tuple[str, Any]:
    from agents.train import parse_overrides

    ((key, value),) = parse_overrides([item]).items()
    return key, value


def server_metadata(spec: str, kwargs: dict[str, Any]) -> dict[str, Any]:
    """The metadata an ``openpi:HOST:PORT`` server sends on connect, as JSON (what names the policy it serves)."""
    import json

    from agents.registry import make_agent

    agent = make_agent(spec, **kwargs)
    try:
        agent.connect()
        return json.loads(json.dumps(agent.server_metadata or {}, default=str))
    finally:
        agent.close()


def _digest(value: Any) -> str:
    """Six hex digits naming ``value`` (JSON) in a row label."""
    import json

    return hashlib.sha256(json.dumps(value, sort_keys=True).encode()).hexdigest()[:6]


def _is_plugin(agent: str) -> bool:
    """``package.module:factory`` (the gymnasium entry-point form), not a built-in name or ``sb3:PATH``."""
    import re

    builtin = agent.startswith(("sb3:", "openpi:"))
    return not builtin and re.fullmatch(r"[A-Za-z_][\w.]*:[A-Za-z_][\w.]*", agent) is not None


def parser() -> argparse.ArgumentParser:
    """The command line."""
    from benchmarks.evaluate.spec import LANGUAGES  # the evaluator's package is slow to import: only when parsing

    p = argparse.ArgumentParser(prog="python -m benchmarks.run", description=__doc__.splitlines()[0])
    p.add_argument(
        "--agent",
        required=True,
        help="mugil | mdt | scripted | random | sb3:PATH | package.module:factory (your own policy)",
    )
    p.add_argument(
        "--agent-arg",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        type=_agent_arg,
        help="a keyword argument for a plug-in agent's factory (JSON value, else a string); repeatable",
    )
    p.add_argument(
        "--suite",
        default=None,
        help="LIBERO-Goal | LIBERO-Object | LIBERO-Spatial | LIBERO-10 | LIBERO-90 | all (the four evaluation "
        "suites) | a robustness variant (LIBERO-Goal-swap) | pro (every variant) | pro:<suite> (its variants); "
        "default: the preset's",
    )
    p.add_argument(
        "--preset",
        default=None,
        choices=sorted(PRESETS),
        help="what to train and evaluate (default quick; docs/evaluation.md lists them)",
    )
    p.add_argument("--data", default=None, help="demo folder (official LIBERO or generated) instead of generating")
    p.add_argument("--checkpoint", default=None, help="evaluate this checkpoint instead of training")
    p.add_argument(
        "--tasks",
        type=int,
        nargs="+",
        default=None,
        metavar="K",
        help="evaluate only these task ids of every suite (default: the preset's)",
    )
    p.add_argument("--rollouts", type=int, default=None, help="episodes per task (default: the preset's)")
    p.add_argument(
        "--workers",
        type=int,
        default=2,
        help="worker processes for demos and evaluation (default 2; 0: in this process)",
    )
    p.add_argument("--ray", default=None, metavar="ADDRESS", help="'local' or a Ray cluster address")
    p.add_argument(
        "--agent-label",
        default=None,
        help="the leaderboard row's name and part of the run's identity (default: --agent; an openpi "
        "server's adds a digest of its metadata)",
    )
    p.add_argument(
        "--render-quality",
        choices=("full", "fast"),
        default=None,
        help="the frames' meshes (default: a learned agent's training quality; an outside agent's declared "
        "one, else LIBERO's full meshes; the preset's for the rest)",
    )
    p.add_argument(
        "--batched",
        action="store_true",
        help="envs in the --workers processes, the policy here, one call per round over every due episode "
        "(MDT and MuGIL; the same episodes)",
    )
    p.add_argument("--eval-language", default="coarse", choices=LANGUAGES)
    p.add_argument(
        "--physics",
        default="exact",
        choices=PHYSICS_MODES,
        help="exact: LIBERO's trajectories bit for bit (comparable with published numbers); lean: faster, "
        "not bit-identical (docs/environments.md)",
    )
    p.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="override a field of the training config of mdt or mugil (JSON value, else a string), e.g. "
        "language_encoder=minilm; repeatable",
    )
    p.add_argument("--rerun", default=None, metavar="DIR", help="write one .rrd recording per episode here")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", default="runs", help="cache of demos, annotations and training runs")
    add_output_options(p)
    add_debug_option(p)
    return p


def main(argv: list[str] | None = None) -> int:
    """Entry point."""
    p = parser()
    args = p.parse_args(argv)
    args.preset_given, args.preset = args.preset is not None, args.preset or "quick"
    resolve_outputs(args)
    try:
        check_requirements(args)
    except ValueError as error:
        p.error(str(error))
    if args.rollouts is not None and args.rollouts <= 0:
        p.error(f"--rollouts must be positive, got {args.rollouts}")
    if args.workers < 0:
        p.error(f"--workers must be >= 0 (0: in this process), got {args.workers}")
    start = time.perf_counter()
    path = run(args)
    say(f"done in {time.perf_counter() - start:.0f} s: {used_options(args)} -> {path}")
    return 0


def used_options(args: argparse.Namespace) -> str:
    """The settings the run used, the preset's filled in where no option overrode them."""
    preset = PRESETS[args.preset]
    parts = [
        f"--agent {args.agent}",
        f"--preset {args.preset}" + ("" if args.preset_given else " (default)"),
        f"--suite {args.suite or preset.suite}",
        f"--rollouts {args.rollouts or preset.rollouts}",
        f"--workers {args.workers}",
        f"--physics {args.physics}",
        f"--eval-language {args.eval_language}",
        f"--seed {args.seed}",
    ]
    tasks = args.tasks or preset.task_ids
    if tasks:
        parts.insert(3, "--tasks " + " ".join(map(str, tasks)))
    if args.render_quality:
        parts.append(f"--render-quality {args.render_quality}")
    parts += [f"--set {item}" for item in args.set]
    return " ".join(parts)


if __name__ == "__main__":
    sys.exit(run_main(main, "python -m benchmarks.run"))
