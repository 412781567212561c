"""The study's jobs on CPU: ``python -m benchmarks.study`` trains and evaluates them and regenerates the leaderboard.

## Protocol

* **Data.** 20 scripted-expert demonstrations per task, every one from a scene freshly sampled
  from the task's BDDL regions (:mod:`mugil_envs.demos.generate`); LIBERO's 50 fixed init states
  are held out for evaluation. Privileged-state observations (proprio + object poses), so the
  demos record no frames. Annotated by the template annotator (S = 4).
* **Models.** The ``quick`` training preset (:mod:`agents.mdt.config`), the same network for every
  arm; an arm changes only what the paper's method and ablations change (:data:`ARMS`).
* **Evaluation.** 20 rollouts per task (n = 200 per suite), the suite step limits, 10 settle
  steps, coarse language, run seed 0. Diagnostics on the same checkpoints: LIBERO-10's MuGIL (both
  budgets) also with ``predicted`` language, and the 16000-step MuGIL on LIBERO-Goal, -Object and -Spatial also
  with ``oracle-fine`` (the fine instruction of the tracked stage: does it fail at reading the coarse
  one?) and ``oracle-both`` (coarse and fine together, the form most of its fine-grained training
  samples take).

## Units

A unit is one suite: its demos (regenerated when absent; generation is deterministic, so a later
run on another machine makes the same files, and each result records their digest), their
annotation, then one *job* per (arm, training seed): train, then evaluate. Jobs run in
``--jobs`` parallel processes (one core each). A job whose result file exists is skipped, so the
study resumes job by job; ``--arms`` and ``--seeds`` pick a subset. Results land in
``leaderboard/results`` like every other run.

Examples::

    python -m benchmarks.study                                   # everything (hours on 2 cores)
    python -m benchmarks.study --suite LIBERO-Object --arms mdt,mugil --seeds 0
    python -m benchmarks.study --list                            # the jobs and which are done
    python -m benchmarks.study --suite LIBERO-Goal --arms mdt,mugil --seeds 0 --robustness   # + swap/object/lan
"""

from __future__ import annotations

import argparse
import hashlib
import os
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

from benchmarks.pipeline import annotate_demos, checkpoint_config, expert_demos, train_or_reuse
from benchmarks.results import add_output_options, resolve_outputs
from benchmarks.study.arms import (
    ARMS,
    DEMOS_PER_TASK,
    EVAL_SEED,
    PRESET,
    ROBUSTNESS_KINDS,
    ROBUSTNESS_ROLLOUTS,
    ROLLOUTS,
    SMOKE_PRESET,
    TRAIN_PRESET,
    Job,
    jobs,
)
from mugil_envs.errors import add_debug_option
from mugil_envs.tasks.suites import check_suite, resolve_suites

__all__ = ["data_digest", "main", "robustness_variants", "run_job", "suite_data"]

# --- one suite's data ---------------------------------------------------------------------------


def suite_data(suite: str, out: Path, workers: int, frames: int = 0) -> Path:
    """The suite's annotated demos (generated and annotated when absent); returns their folder.

    ``frames``: side of the agentview frames to record (0: none, for privileged-state training).
    """
    from mugil_envs.tasks.suites import suite_tasks

    kind = f"rgb{frames}-{DEMOS_PER_TASK}" if frames else f"state-{DEMOS_PER_TASK}"
    demos = expert_demos(
        suite_tasks(suite),
        out / "demos" / kind / suite,
        DEMOS_PER_TASK,
        frames or 128,
        "fast",
        workers,
        ("agentview",) if frames else (),
    )
    annotated = out / "annotated" / kind / suite
    annotate_demos(demos, annotated, progress=False)
    return annotated


def data_digest(folder: Path) -> str:
    """sha256 over every demo file's actions, reset seeds and camera frames, in file order.

    The same demos give the same digest. Frames count where the files record them (the pixel arms read
    them); privileged-state demos record none, so their digest is that of their actions and reset seeds.
    """
    import h5py

    from mugil_envs.constants import CAMERA_KEYS
    from mugil_envs.demos import find_demo_files

    digest = hashlib.sha256()
    for path in find_demo_files(folder):
        with h5py.File(path, "r") as f:
            for key in sorted(f["data"], key=lambda k: int(k.split("_")[1])):
                group = f["data"][key]
                digest.update(group["actions"][()].tobytes())
                digest.update(str(group.attrs.get("reset_seed", "")).encode())
                for camera in sorted(CAMERA_KEYS.values()):
                    if camera in group.get("obs", {}):
                        digest.update(camera.encode())
                        digest.update(group["obs"][camera][()].tobytes())
    return digest.hexdigest()


# --- one job ------------------------------------------------------------------------------------


def robustness_variants(suite: str) -> tuple[str, ...]:
    """The variants of ``suite`` that ``--robustness`` evaluates (:data:`ROBUSTNESS_KINDS`)."""
    from mugil_envs.tasks.suites import ROBUSTNESS_SUITES

    return tuple(f"{suite}-{k}" for k in ROBUSTNESS_KINDS if f"{suite}-{k}" in ROBUSTNESS_SUITES)


def _spec(
    job: Job, language: str, checkpoint: Path, extra: dict[str, Any], suite: str | None = None, smoke: bool = False
):
    from benchmarks.evaluate import AgentFactory, EvalSpec

    config = {"arm": job.arm.name, **extra}
    kwargs = {"spec": job.arm.agent, "checkpoint": str(checkpoint)}
    suite = suite or job.suite
    rollouts = ROLLOUTS if suite == job.suite else ROBUSTNESS_ROLLOUTS
    return EvalSpec(
        agent=AgentFactory("agents.registry:make_agent", kwargs, label=job.arm.name),
        suites=(suite,),
        rollouts=1 if smoke else rollouts,
        task_ids=(0,) if smoke else None,
        seed=EVAL_SEED,
        language=language,
        preset=SMOKE_PRESET if smoke else PRESET,
        config=config,
        env_kwargs={"render_quality": "fast"},
    )


def run_job(
    job: Job, data: Path, out: Path, results: Path, robustness: bool = False, workers: int = 1, smoke: bool = False
) -> list[Path]:
    """Train ``job`` (resuming a checkpoint) and evaluate it; returns its result files.

    ``robustness``: also evaluate the checkpoint on :func:`robustness_variants` of its suite (coarse language).
    Order: the coarse base suite, the variants, then the arm's other languages.
    ``workers``: evaluation processes; 1 evaluates in this process (the episodes are the same either way).
    ``smoke``: the job at a toy scale, to check the pipeline: the ``smoke`` training preset under the arm's
    overrides, one rollout of the suite's first task, results under the preset ``study-smoke``.
    """
    from agents.checkpoint import load_checkpoint
    from benchmarks.evaluate import evaluate
    from benchmarks.results import load_result

    checkpoint = train_or_reuse(
        job.arm.agent,
        "smoke" if smoke else TRAIN_PRESET,
        data,
        out / "train" / job.key,
        job.overrides(),
        progress=False,
    )
    extra = {**checkpoint_config(checkpoint, load_checkpoint(checkpoint)), "data_digest": data_digest(data)}
    languages = job.arm.languages_for(job.suite)
    specs = [_spec(job, language, checkpoint, extra, smoke=smoke) for language in languages if language == "coarse"]
    if robustness:
        specs += [_spec(job, "coarse", checkpoint, extra, variant, smoke) for variant in robustness_variants(job.suite)]
    # the diagnostic languages last, so that a unit cut short has its coarse results first
    specs += [_spec(job, language, checkpoint, extra, smoke=smoke) for language in languages if language != "coarse"]
    paths = []
    for spec in specs:
        _write_evaluating(out / "train" / job.key, spec, results)
        evaluate(spec, results, workers=workers if workers > 1 else 0)  # a finished run's file is kept: resumes
        paths.append(results / f"{spec.run_id()}.json")
        load_result(paths[-1])
    return paths


# --- driver -------------------------------------------------------------------------------------


def _finished(results: Path) -> set[tuple[str, str, int, str]]:
    """``(arm, suite, seed, language)`` of every study result in ``results`` (read once; any checkpoint)."""
    from benchmarks.results import load_results

    return {
        (run.config.get("arm"), suite, run.config.get("seed"), run.protocol["language"])
        for run in (load_results(results) if results.exists() else [])
        if run.preset == PRESET
        for suite in run.protocol["tasks"]
    }


def _wanted(job: Job, robustness: bool = False) -> list[tuple[str, str]]:
    """``(suite, language)`` of every result ``job`` makes."""
    wanted = [(job.suite, lang) for lang in job.arm.languages_for(job.suite)]
    return wanted + ([(variant, "coarse") for variant in robustness_variants(job.suite)] if robustness else [])


def _missing(job: Job, finished: set[tuple[str, str, int, str]], robustness: bool = False) -> list[tuple[str, str]]:
    """:func:`_wanted` results of ``job`` that are not in ``finished`` (:func:`_finished`)."""
    return [(s, lang) for s, lang in _wanted(job, robustness) if (job.arm.name, s, job.seed, lang) not in finished]


def _done(job: Job, finished: set[tuple[str, str, int, str]], robustness: bool = False) -> bool:
    """Whether every result of ``job`` is in ``finished``."""
    return not _missing(job, finished, robustness)


def _write_evaluating(folder: Path, spec, results: Path) -> None:
    """Record which evaluation ``folder``'s job is running, for :func:`_job_status` in another process."""
    import json

    from mugil_envs.files import write_text_atomic

    record = {
        "journal": str(results / f"{spec.run_id()}.episodes.jsonl"),
        "episodes": len(spec.episodes()),
        "what": f"{spec.suites[0]} {spec.language}",
    }
    write_text_atomic(folder / "evaluating.json", json.dumps(record))


def _list_line(
    job: Job, finished: set[tuple[str, str, int, str]], robustness: bool = False, out: Path | None = None
) -> str:
    """``done``/``to do``, the job and its arm, and where a job under way stands (its folder in ``out``).

    A job with some results names the evaluations it lacks.
    """
    missing = _missing(job, finished, robustness)
    partly = 0 < len(missing) < len(_wanted(job, robustness))
    lacks = f"; lacks {', '.join(f'{s} {lang}' for s, lang in missing)}" if partly else ""
    status = _job_status(job, out) if missing and out is not None else ""
    at = f"  [{status.removeprefix(job.key).strip()}]" if status and not status.endswith("not started") else ""
    return f"{'to do' if missing else 'done '}  {job.key}{at}  ({job.arm.about}{lacks})"


def _seed(text: str) -> int:
    if not text.strip().isdigit():
        raise ValueError(f"--seeds expects a comma list of non-negative ints, e.g. 0,1,2; got {text!r}")
    return int(text)


def main(argv: list[str] | None = None) -> int:
    """The command line (see the module docstring)."""
    p = argparse.ArgumentParser(prog="python -m benchmarks.study", description=__doc__.splitlines()[0])
    p.add_argument("--suite", default="all", help="a suite or 'all' (the four evaluation suites)")
    p.add_argument("--arms", default=None, help=f"comma list of arms (default all: {', '.join(a.name for a in ARMS)})")
    p.add_argument("--seeds", default=None, help="comma list of training seeds (default: each arm's)")
    p.add_argument("--jobs", type=int, default=2, help="jobs in parallel, one core each")
    p.add_argument(
        "--workers",
        type=int,
        default=2,
        help="processes for demo generation; each job evaluates on --workers/--jobs of them",
    )
    p.add_argument("--out", default="runs/study", help="cache of demos, annotations and checkpoints")
    add_output_options(p)
    p.add_argument(
        "--robustness",
        action="store_true",
        help=f"also evaluate each checkpoint on its suite's {'/'.join(ROBUSTNESS_KINDS)} variants "
        f"({ROBUSTNESS_ROLLOUTS} rollouts per task)",
    )
    p.add_argument("--list", action="store_true", help="list the jobs and whether each is done, then exit")
    p.add_argument("--job", default=None, help=argparse.SUPPRESS)  # internal: run one job in this process
    p.add_argument("--data", default=None, help=argparse.SUPPRESS)  # internal: the job's annotated demos
    add_debug_option(p)
    args = p.parse_args(argv)
    if args.jobs < 1 or args.workers < 1:
        p.error("--jobs and --workers must be >= 1")
    try:
        suites = resolve_suites(args.suite)
        arms = tuple(a for a in args.arms.split(",") if a) if args.arms else None
        seeds = tuple(_seed(s) for s in args.seeds.split(",")) if args.seeds else None
        todo = jobs(suites, arms, seeds)
    except ValueError as error:  # an unknown suite or arm, or a seed that is not an int
        p.error(str(error))
    resolve_outputs(args)
    out, results = Path(args.out), Path(args.results)
    if args.job is not None:
        (job,) = [j for j in todo if j.key == args.job]
        data = Path(args.data) if args.data else suite_data(job.suite, out, 1, job.arm.frames)
        for path in run_job(job, data, out, results, args.robustness, args.workers):
            print(f"result: {path}", flush=True)
        return 0
    if args.list:
        finished = _finished(results)
        for job in todo:
            print(_list_line(job, finished, args.robustness, out))
        return 0
    return _drive(todo, suites, args, out, results)


def _job_status(job: Job, out: Path) -> str:
    """``"<job> train 4200/16000"`` while ``job`` trains, then ``"<job> eval LIBERO-10 coarse 57/200"``.

    Read from the job's losses file and its episode journal; ``"<job> not started"`` before either.
    """
    import json

    from agents.train import training_progress

    folder = out / "train" / job.key
    progress = training_progress(folder)
    if progress is None:
        return f"{job.key} not started"
    step, total = progress
    if step < total:
        return f"{job.key} train {step}/{total}"
    try:
        record = json.loads((folder / "evaluating.json").read_text())
    except FileNotFoundError:
        return f"{job.key} trained"
    journal = Path(record["journal"])
    done = max(0, len(journal.read_text().splitlines()) - 1) if journal.exists() else 0  # the header line
    return f"{job.key} eval {record['what']} {done}/{record['episodes']}"


def _drive(todo: list[Job], suites: tuple[str, ...], args, out: Path, results: Path) -> int:
    from benchmarks.leaderboard import build, write
    from benchmarks.results import load_results
    from mugil_envs.progress import progress_bar

    start = time.perf_counter()
    logs = out / "logs"
    logs.mkdir(parents=True, exist_ok=True)
    failures = []
    bar = progress_bar(total=len(todo), desc="study jobs", unit="job", dynamic_ncols=True)
    for suite in suites:
        finished = _finished(results)
        pending = [j for j in todo if j.suite == suite and not _done(j, finished, args.robustness)]
        bar.update(sum(1 for j in todo if j.suite == suite) - len(pending))
        if not pending:
            continue
        data = {f: suite_data(check_suite(suite), out, args.workers, f) for f in {j.arm.frames for j in pending}}
        running: dict[subprocess.Popen, tuple[Job, Any]] = {}
        while pending or running:
            while pending and len(running) < args.jobs:
                job = pending.pop(0)
                log = open(logs / f"{job.key}.log", "w")  # noqa: SIM115 - closed when the job ends
                cmd = [
                    sys.executable,
                    "-m",
                    "benchmarks.study",
                    "--job",
                    job.key,
                    "--data",
                    str(data[job.arm.frames]),
                    "--suite",
                    suite,
                    "--out",
                    str(out),
                    "--results",
                    str(results),
                    "--workers",
                    str(max(1, args.workers // args.jobs)),
                    *(["--robustness"] if args.robustness else []),
                ]
                env = {**os.environ, "OMP_NUM_THREADS": "1"}
                running[subprocess.Popen(cmd, stdout=log, stderr=subprocess.STDOUT, env=env)] = (job, log)
            time.sleep(2)
            bar.set_postfix_str(", ".join(_job_status(job, out) for job, _ in running.values()), refresh=False)
            for proc in [q for q in running if q.poll() is not None]:
                job, log = running.pop(proc)
                log.close()
                if proc.returncode:
                    failures.append(f"{job.key} (exit {proc.returncode}, log {logs / (job.key + '.log')})")
                bar.update(1)
    bar.close()
    write(build(load_results(results)), args.leaderboard)
    print(
        f"study: {len(todo)} jobs in {time.perf_counter() - start:.0f} s; leaderboard regenerated in "
        f"{args.leaderboard}/" + (f"; failed: {', '.join(failures)}" if failures else "")
    )
    return 1 if failures else 0
