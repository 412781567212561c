"""Train MDT or MuGIL: ``python -m agents.train --agent mdt|mugil --data DIR --preset smoke|quick|paper --out DIR``.

Examples::

    python -m agents.train --agent mugil --data data/demos/libero_object --preset smoke --out runs/smoke
    python -m agents.train --agent mugil --data DIR --preset quick --out runs/q --resume   # continue
    python -m agents.train --agent mdt --data DIR --preset quick --out runs/q --set latent_dim=128
    torchrun --nproc-per-node 2 -m agents.train --agent mugil --data DIR --preset paper --out runs/p

Writes ``OUT/checkpoint.pt`` (atomically, every ``--save-every`` steps and at the end; see
:mod:`agents.checkpoint`), ``OUT/config.json``, ``OUT/losses.csv`` and ``OUT/losses.png``.
``--resume`` continues the run in ``OUT`` from its checkpoint with the same configuration (only
``epochs`` may be raised with ``--set``). Under ``torchrun`` each process trains on its share of
every batch with DDP (NCCL on GPUs, gloo on CPUs); ``batch_size`` is the global batch.
"""

from __future__ import annotations

import argparse
import csv
import io
import json
import os
import sys
import time
from collections import defaultdict
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import torch
import torch.distributed as dist
from torch import nn
from torch.utils.data import DataLoader

from agents.attention import cpu_has_bf16
from agents.checkpoint import agent_payload, load_checkpoint, policy_class, save_checkpoint
from agents.data import DemoDataset, EpochBatchSampler, collate_batch
from agents.language import build_vocabulary
from agents.mdt.config import PRESETS, MDTConfig
from agents.names import LEARNED
from agents.optim import EMA, make_optimizer, tri_stage_factor
from mugil_envs.errors import add_debug_option, run_main
from mugil_envs.files import write_bytes_atomic, write_text_atomic
from mugil_envs.progress import progress_bar

__all__ = [
    "CHECKPOINT",
    "PAPER_PARAMETERS",
    "env_kwargs",
    "main",
    "parse_overrides",
    "train",
    "training_progress",
    "training_seconds",
]

PAPER_PARAMETERS = 78.3e6
"""Trainable parameters the paper's Table I reports."""
CHECKPOINT = "checkpoint.pt"
"""File name of a run's checkpoint in its ``--out`` folder."""
SAVE_SECONDS = 300.0
"""Wall time after which a run saves its checkpoint even between ``--save-every`` steps."""


class _LossModule(nn.Module):
    """``forward = policy.compute_loss``, so DDP's gradient hooks see the training pass."""

    def __init__(self, policy: nn.Module):
        super().__init__()
        self.policy = policy

    def forward(self, batch: dict[str, torch.Tensor]) -> tuple[torch.Tensor, dict[str, float]]:
        return self.policy.compute_loss(batch)


def parse_overrides(items: list[str]) -> dict[str, Any]:
    """``["key=value", ...]`` -> dict; values parse as JSON (``3``, ``0.1``, ``["agentview"]``), else stay strings."""
    out: dict[str, Any] = {}
    for item in items:
        key, sep, value = item.partition("=")
        if not sep or not key:
            raise ValueError(f"--set expects KEY=VALUE, got {item!r}")
        try:
            out[key] = json.loads(value)
        except json.JSONDecodeError:
            out[key] = value
    return out


def training_progress(out: Path) -> tuple[int, int] | None:
    """``(last logged step, total steps)`` of the run in ``out``, from its ``config.json`` and ``losses.csv``.

    None before the run has written its configuration. Both files are written atomically, so a run in
    another process can be read while it trains.
    """
    out = Path(out)
    try:
        config = json.loads((out / "config.json").read_text())
    except FileNotFoundError:
        return None
    lines = (out / "losses.csv").read_text().splitlines() if (out / "losses.csv").exists() else []
    step = int(lines[-1].split(",", 1)[0]) if len(lines) > 1 else 0
    return step, int(config["epochs"]) * int(config["steps_per_epoch"])


def training_seconds(history: list[dict[str, float]], batch_size: int) -> float:
    """The training loop's own wall time over a run's logged ``history`` (a checkpoint's), in seconds.

    Each logged row covers the steps since the row before at its measured ``samples_per_s``; what this leaves
    out is the data loading before the first step, checkpoint saves, and steps redone after a stop.
    """
    seconds, previous = 0.0, 0
    for row in history:
        if row.get("samples_per_s", 0) > 0:
            seconds += (row["step"] - previous) * batch_size / row["samples_per_s"]
        previous = row["step"]
    return seconds


def _write_curves(out: Path, history: list[dict[str, float]]) -> None:
    """``losses.csv`` and ``losses.png`` (one log-scale panel per logged loss) from the history rows."""
    columns = list(dict.fromkeys(k for row in history for k in row))
    text = io.StringIO()
    writer = csv.DictWriter(text, columns)
    writer.writeheader()
    writer.writerows(history)
    write_text_atomic(out / "losses.csv", text.getvalue())
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = [k for k in columns if k == "loss" or k in ("diffusion", "mgf", "cla", "sal")]
    fig, axes = plt.subplots(1, len(names), figsize=(3.2 * len(names), 2.8), squeeze=False)
    for ax, name in zip(axes[0], names, strict=True):
        rows = [r for r in history if name in r]
        ax.plot([r["step"] for r in rows], [r[name] for r in rows])
        ax.set(title=name, xlabel="step", yscale="log")
    fig.tight_layout()
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png", dpi=100)
    plt.close(fig)
    write_bytes_atomic(out / "losses.png", buffer.getvalue())


def _setup_distributed(device: str | None) -> tuple[int, int, torch.device]:
    world = int(os.environ.get("WORLD_SIZE", "1"))
    cuda = torch.cuda.is_available() and device != "cpu"
    if world > 1:
        dist.init_process_group("nccl" if cuda else "gloo")
        local = int(os.environ.get("LOCAL_RANK", "0"))
        return dist.get_rank(), world, torch.device(f"cuda:{local}" if cuda else "cpu")
    return 0, 1, torch.device(device or ("cuda" if cuda else "cpu"))


def train(
    agent: str,
    data: str | os.PathLike,
    out: str | os.PathLike,
    preset: str | None = None,
    overrides: dict[str, Any] | None = None,
    resume: bool = False,
    device: str | None = None,
    cache_dir: str | os.PathLike | None = None,
    log_every: int | None = None,
    save_every: int | None = None,
    progress: bool = True,
    threads: int | None = None,
    save_seconds: float | None = SAVE_SECONDS,
) -> Path:
    """Train (or resume) one run; returns the checkpoint path. See the module docstring.

    ``threads`` sets torch's intra-op threads of this process; on a CPU it defaults to 1: with more
    threads than free cores torch's workers spin, and a shared 2-core machine trained far slower
    with 2 (``benchmarks/perf/train_speed.py`` measures it).
    The checkpoint is saved every ``save_every`` steps (default: an epoch), and also once ``save_seconds``
    of wall time have passed since the last save (None: never on time), so that a killed run loses little.
    """
    out = Path(out)
    cls = policy_class(agent)
    overrides = dict(overrides or {})
    payload = None
    if resume:
        payload = load_checkpoint(out / CHECKPOINT)
        if payload["agent"] != agent or (preset is not None and preset != payload["preset"]):
            raise ValueError(
                f"{out}: the checkpoint is a {payload['agent']} / {payload['preset']} run, "
                f"asked to resume {agent} / {preset}"
            )
        preset = payload["preset"]
        stored = cls.config_class.from_dict(payload["config"]).to_dict()
        if overrides.get("steps_per_epoch") == 0:  # "one pass over the data": the run resolved it when it started
            overrides.pop("steps_per_epoch")
        config = cls.config_class.from_dict({**payload["config"], **overrides})
        changed = sorted(k for k, v in config.to_dict().items() if k != "epochs" and v != stored[k])
        if changed:  # the run's own values (the same command again) are fine
            raise ValueError(f"--resume keeps the run's configuration; only epochs may change, got {changed}")
    else:
        preset = preset or "quick"
        config = cls.config_class.preset(preset, **overrides)
    rank, world, dev = _setup_distributed(device)
    if threads or dev.type == "cpu":
        torch.set_num_threads(threads or 1)
    if config.precision == "bf16" and dev.type == "cpu" and not cpu_has_bf16() and rank == 0:
        print(
            "warning: precision='bf16' on a CPU without avx512_bf16 or amx_bf16 is emulated, and slower than "
            "fp32; --set precision=fp32 trains the same model in float32",
            flush=True,
        )
    try:
        job = _Job(
            agent,
            cls,
            config,
            preset,
            Path(data),
            out,
            payload,
            rank,
            world,
            dev,
            cache_dir,
            log_every,
            save_every,
            progress,
            save_seconds,
        )
        return _run(job)
    finally:
        if world > 1:
            dist.destroy_process_group()


@dataclass
class _Job:
    """One process's share of :func:`train`: what to train, where, and this process's place in the run."""

    agent: str
    cls: type
    config: MDTConfig
    preset: str
    data: Path
    out: Path
    payload: dict | None  # the checkpoint to resume, or None
    rank: int
    world: int
    device: torch.device
    cache_dir: str | os.PathLike | None
    log_every: int | None  # None: a quarter epoch, at most 50 (resolved with the config, in _build)
    save_every: int | None  # None: an epoch
    progress: bool
    save_seconds: float | None = None

    def say(self, text: str) -> None:
        """Print on rank 0 only."""
        if self.rank == 0:
            print(text, flush=True)


@dataclass
class _State:
    """What the loop updates, and what it saves."""

    dataset: DemoDataset
    vocabulary: Any
    policy: nn.Module
    ema: EMA
    optimizer: torch.optim.Optimizer
    schedule: torch.optim.lr_scheduler.LambdaLR
    step: int
    history: list[dict]
    window: dict[str, list[float]]
    """The metrics of the steps since the last logged row (saved with the checkpoint)."""


def _run(job: _Job) -> Path:
    """Data, vocabulary, model and optimiser (:func:`_build`), then the loop (:func:`_loop`)."""
    if job.config.batch_size % job.world:
        raise ValueError(f"batch_size {job.config.batch_size} must be divisible by the {job.world} processes")
    state = _build(job)
    _loop(job, state)
    job.say(f"saved {job.out / CHECKPOINT} (step {state.step})")
    return job.out / CHECKPOINT


def _build(job: _Job) -> _State:
    config, payload = job.config, job.payload
    torch.manual_seed(config.seed)  # identical initial weights on every rank
    dataset = DemoDataset(job.data, seed=config.seed, **job.cls.dataset_kwargs(config))
    config = job.config = config.for_data(len(dataset))  # steps_per_epoch = 0: one pass over these samples
    job.log_every = job.log_every or max(1, min(50, config.steps_per_epoch // 4))
    job.save_every = job.save_every or config.steps_per_epoch
    job.say(
        f"data: {len(dataset)} samples, {len(dataset.tasks)} tasks, {len(dataset.demo_lengths)} demos from "
        f"{len(dataset.files)} files in {dataset.load_seconds:.1f} s"
    )
    for turn in range(2):  # rank 0 embeds (and caches) the vocabulary first; the others read its cache
        if (job.rank == 0) == (turn == 0):
            vocabulary = build_vocabulary(dataset.texts, config.language_encoder, job.cache_dir)
        if job.world > 1:
            dist.barrier()
    if payload is not None and payload["vocabulary"]["texts"][: len(dataset.texts)] != dataset.texts:
        raise ValueError(f"{job.data}: the instructions differ from the checkpoint's (other data than the run's?)")
    dataset.set_vocabulary(vocabulary)
    policy = job.cls(config, **job.cls.policy_kwargs(dataset, vocabulary))
    if config.obs_mode == "state":
        policy.normalizer.fit(dataset.low_dim)
    policy.to(job.device)
    paper = job.preset.startswith("paper")
    table = f" (Table I reports {PAPER_PARAMETERS / 1e6:.1f} M with two cameras)" if paper else ""
    job.say(f"{job.agent} ({job.preset}): {policy.num_parameters() / 1e6:.2f} M trainable parameters{table}")
    ema = EMA(policy, config.ema_max_decay)
    optimizer = make_optimizer(policy, config)
    max_steps = config.max_steps
    schedule = torch.optim.lr_scheduler.LambdaLR(
        optimizer,
        lambda s: tri_stage_factor(s, max_steps, config.lr_phases, config.lr_init_scale, config.lr_final_scale),
    )
    step, history, window = 0, [], {}
    if payload is not None:
        policy.load_state_dict(payload["model"])
        ema.module.load_state_dict(payload["ema"])
        optimizer.load_state_dict(payload["optimizer"])
        schedule.load_state_dict(payload["scheduler"])
        step, history, window = payload["step"], payload["history"], payload.get("window", {})
        job.say(f"resumed {job.out / CHECKPOINT} at step {step} of {max_steps}")
    return _State(dataset, vocabulary, policy, ema, optimizer, schedule, step, history, defaultdict(list, window))


def _batches(job: _Job, state: _State) -> Iterator[dict[str, torch.Tensor]]:
    """The loader's batches from ``state.step`` on, every generator where an uninterrupted run would have it."""
    config, dataset, step, rank = job.config, state.dataset, state.step, job.rank
    torch.manual_seed(config.seed + 1_000 * rank + 7_919 * step)  # noise, masks, shifts: fresh per rank and resume
    dataset.generator.manual_seed(config.seed + 1_000 * rank + 7_919 * step + 1)
    sampler = EpochBatchSampler(
        len(dataset), config.batch_size // job.world, config.seed, rank, job.world, start_batch=step
    )
    batches = iter(
        DataLoader(dataset, batch_sampler=sampler, collate_fn=collate_batch, pin_memory=job.device.type == "cuda")
    )
    payload = job.payload
    if payload is not None and "rng" in payload and job.world == 1:  # continue the interrupted streams exactly
        torch.set_rng_state(payload["rng"]["torch"])  # after the loader's iterator, which draws from it
        dataset.generator.set_state(payload["rng"]["data"])
    return batches


def _loop(job: _Job, state: _State) -> None:
    config, policy, optimizer, schedule = job.config, state.policy, state.optimizer, state.schedule
    model = _LossModule(policy)
    if job.world > 1:
        device_ids = [job.device.index] if job.device.type == "cuda" else None
        model = nn.parallel.DistributedDataParallel(model, device_ids=device_ids)
    batches = _batches(job, state)
    job.out.mkdir(parents=True, exist_ok=True)
    if job.rank == 0:
        record = {"agent": job.agent, "preset": job.preset, **config.to_dict()}
        write_text_atomic(job.out / "config.json", json.dumps(record, indent=2))
    window = state.window
    data_time = step_time = 0.0
    saved = time.monotonic()
    bar = progress_bar(
        total=config.max_steps,
        initial=state.step,
        desc=f"{job.agent} {job.preset}",
        disable=job.rank != 0 or not job.progress,
        dynamic_ncols=True,
    )
    policy.train()
    while state.step < config.max_steps:
        t0 = time.perf_counter()
        batch = {k: v.to(job.device, non_blocking=True) for k, v in next(batches).items()}
        t1 = time.perf_counter()
        loss, metrics = model(batch)
        optimizer.zero_grad(set_to_none=True)
        loss.backward()
        optimizer.step()
        schedule.step()
        state.step += 1
        state.ema.update(policy, state.step)
        data_time += t1 - t0
        step_time += time.perf_counter() - t0
        for k, v in metrics.items():
            window[k].append(v)
        bar.update(1)
        if state.step % job.log_every == 0 or state.step == config.max_steps:
            n = len(window["loss"])
            row = {
                "step": state.step,
                "epoch": state.step / config.steps_per_epoch,
                "lr": schedule.get_last_lr()[0],
                **{k: sum(v) / len(v) for k, v in window.items()},
                "samples_per_s": n * config.batch_size / max(step_time, 1e-9),
                "data_share": data_time / max(step_time, 1e-9),
            }
            state.history.append(row)
            window.clear()
            data_time = step_time = 0.0
            bar.set_postfix(loss=f"{row['loss']:.4f}", sps=f"{row['samples_per_s']:.0f}")
            if job.rank == 0:
                _write_curves(job.out, state.history)
        due = job.save_seconds is not None and time.monotonic() - saved >= job.save_seconds
        if job.world > 1 and job.save_seconds is not None:  # every rank saves (or not) at the same step
            flag = torch.tensor([float(due)], device=job.device)
            dist.broadcast(flag, 0)
            due = bool(flag.item())
        if due or state.step % job.save_every == 0 or state.step == config.max_steps:
            if job.rank == 0:
                _save(job, state)
            saved = time.monotonic()
            if job.world > 1:
                dist.barrier()
    bar.close()


def _save(job: _Job, state: _State) -> None:
    dataset = state.dataset
    save_checkpoint(
        job.out / CHECKPOINT,
        {
            **agent_payload(state.ema.module, state.vocabulary, env_kwargs(job.config, dataset), job.preset),
            "model": state.policy.state_dict(),
            "optimizer": state.optimizer.state_dict(),
            "scheduler": state.schedule.state_dict(),
            "step": state.step,
            "history": state.history,
            "rng": {"torch": torch.get_rng_state(), "data": dataset.generator.get_state()},
            "window": {k: list(v) for k, v in state.window.items()},
            "data": {
                "path": str(job.data),
                "files": [str(f) for f in dataset.files],
                "samples": len(dataset),
                "initial_states": sorted(dataset.initial_states),
            },
        },
    )


def env_kwargs(config: MDTConfig, dataset: DemoDataset) -> dict[str, Any]:
    """``gymnasium.make`` arguments whose observations match the training data."""
    kwargs: dict[str, Any] = {"obs_mode": config.obs_mode, "render_quality": dataset.render_quality}
    if config.obs_mode == "rgb":
        kwargs.update(cameras=list(config.cameras), camera_size=dataset.camera_size)
    return kwargs


def main(argv: list[str] | None = None) -> int:
    """The command line (see the module docstring)."""
    parser = argparse.ArgumentParser(prog="python -m agents.train", description=__doc__.splitlines()[0])
    parser.add_argument("--agent", required=True, choices=LEARNED)
    parser.add_argument("--data", required=True, help="folder of *_demo.hdf5 files (LIBERO layout) or LeRobotDataset")
    parser.add_argument("--preset", choices=sorted(PRESETS), default=None, help="default: quick")
    parser.add_argument("--out", required=True, help="run folder (checkpoint, config, loss curves)")
    parser.add_argument("--resume", action="store_true", help="continue the run in --out from its checkpoint")
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="override a config field")
    parser.add_argument("--device", default=None, help="cpu | cuda | cuda:1 (default: cuda if available)")
    parser.add_argument(
        "--cache-dir",
        default=None,
        help="language-embedding cache (default $MUGIL_CACHE/language, else ~/.cache/mugil_bench/language)",
    )
    parser.add_argument("--log-every", type=int, default=None)
    parser.add_argument("--save-every", type=int, default=None, help="steps between checkpoints (default: an epoch)")
    parser.add_argument(
        "--save-seconds",
        type=float,
        default=SAVE_SECONDS,
        help="also save once this much wall time has passed since the last save (0: never)",
    )
    parser.add_argument("--threads", type=int, default=None, help="torch intra-op threads (default on a CPU: 1)")
    parser.add_argument("--no-progress", action="store_true", help="no tqdm bar")
    add_debug_option(parser)
    args = parser.parse_args(argv)
    train(
        args.agent,
        args.data,
        args.out,
        preset=args.preset,
        overrides=parse_overrides(args.set),
        resume=args.resume,
        device=args.device,
        cache_dir=args.cache_dir,
        log_every=args.log_every,
        save_every=args.save_every,
        progress=not args.no_progress,
        threads=args.threads,
        save_seconds=args.save_seconds or None,
    )
    return 0


if __name__ == "__main__":
    sys.exit(run_main(main, "python -m agents.train"))
