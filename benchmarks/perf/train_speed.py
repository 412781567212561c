"""Training and inference speed of MDT / MuGIL: samples/s, data-loading share, chunk latency, against older code.

``python -m benchmarks.perf.train_speed --data DIR [--agent mugil --preset quick --steps 30 --threads 1]
[--set KEY=VALUE ...]`` measures one configuration in this process and prints, after ``--warmup`` steps:

* ``train samples/s``: optimiser steps of ``batch_size`` samples per second (forward, backward, AdamW, EMA);
* ``data share``: the share of a step spent fetching the batch from the preloaded dataset
  (``DemoDataset.__getitems__``: gathers, language and goal draws), and ``preprocess share``:
  the observation's resize / random shift / CLIP normalisation (or state normalisation), which runs
  inside the step on the policy's device (timed again on its own);
* ``inference ms/chunk``: one ``predict_action_chunk`` (encoder once + DDIM steps) of the agent on one
  observation, i.e. per ``chunk`` env steps;
* ``data load s``: preloading the files into memory (once per run).

``--compare REF --row LABEL=KEY=VALUE,KEY=VALUE ...`` instead measures every row with this checkout's
code and the first row also with the code at git ``REF`` (a temporary worktree), each measurement in
its own process, in ``--rounds`` interleaved rounds (so that the machine's load falls on both alike),
and prints a table of the medians with each row's ratio to ``REF``'s first row; ``--write`` saves it
as ``results/train_speed.md``.
"""

from __future__ import annotations

import argparse
import platform
import re
import statistics
import time
from pathlib import Path

import torch

from agents.checkpoint import policy_class
from agents.data import DemoDataset
from agents.language import build_vocabulary
from agents.mdt.config import PRESETS
from agents.mdt.policy import MDTAgent
from agents.optim import EMA, make_optimizer
from agents.train import parse_overrides
from benchmarks.perf.revision import ROOT, run_module_in, worktree_at

_LINE = re.compile(r"^(\w+)\s+(-?[\d.]+)$")


def _setup(agent: str, data: str, preset: str, overrides: dict, cache_dir: str | None):
    """``(config, dataset, vocabulary, policy)`` of one configuration, as ``agents.train`` builds them."""
    cls = policy_class(agent)
    config = cls.config_class.preset(preset, **overrides)
    torch.manual_seed(config.seed)
    dataset = DemoDataset(data, seed=config.seed, **cls.dataset_kwargs(config))
    vocabulary = build_vocabulary(dataset.texts, config.language_encoder, cache_dir)
    dataset.set_vocabulary(vocabulary)
    policy = cls(config, **cls.policy_kwargs(dataset, vocabulary))
    if config.obs_mode == "state":
        policy.normalizer.fit(dataset.low_dim)
    return config, dataset, vocabulary, policy


def measure(
    agent: str,
    data: str,
    preset: str,
    overrides: dict,
    steps: int,
    warmup: int,
    chunks: int,
    cache_dir: str | None = None,
) -> dict[str, float]:
    """Run ``warmup + steps`` training steps and ``chunks`` inferences; return the timings."""
    config, dataset, vocabulary, policy = _setup(agent, data, preset, overrides, cache_dir)
    ema = EMA(policy, config.ema_max_decay)
    optimizer = make_optimizer(policy, config)
    generator = torch.Generator().manual_seed(0)
    fetch = total = preprocess = 0.0
    policy.train()
    for step in range(warmup + steps):
        if step == warmup:
            fetch = total = preprocess = 0.0
        t0 = time.perf_counter()
        indices = torch.randint(len(dataset), (config.batch_size,), generator=generator).tolist()
        batch = dataset.__getitems__(indices)
        t1 = time.perf_counter()
        loss, _ = policy.compute_loss(batch)
        optimizer.zero_grad(set_to_none=True)
        loss.backward()
        optimizer.step()
        ema.update(policy, step)
        fetch += t1 - t0
        total += time.perf_counter() - t0
        t2 = time.perf_counter()  # the step's observation preprocessing again, timed alone (outside ``total``)
        with torch.no_grad():
            policy.observation_inputs(batch, augment=True)
        preprocess += time.perf_counter() - t2
    actor = MDTAgent(ema.module, vocabulary, {}, seed=0)
    sample = dataset[0]
    obs = {k: v.numpy() for k, v in sample.items() if k in ("agentview_rgb", "eye_in_hand_rgb", "proprio", "state")}
    actor.predict_action_chunk(obs, dataset.texts[0])
    start = time.perf_counter()
    for _ in range(chunks):
        actor.predict_action_chunk(obs, dataset.texts[0])
    return {
        "parameters_M": policy.num_parameters() / 1e6,
        "samples": len(dataset),
        "train_samples_per_s": steps * config.batch_size / total,
        "step_ms": 1e3 * total / steps,
        "data_share": fetch / total,
        "preprocess_share": preprocess / total,
        "inference_ms_per_chunk": 1e3 * (time.perf_counter() - start) / chunks,
        "data_load_s": dataset.load_seconds,
    }


# --- where a step's time goes ----------------------------------------------------------------------

_CATEGORIES = (
    ("matmuls (mm, addmm, bmm)", ("aten::mm", "aten::addmm", "aten::bmm")),
    ("convolutions (forward, backward)", ("aten::mkldnn_convolution", "aten::convolution_backward")),
    ("casts and copies", ("aten::copy_", "aten::_to_copy")),
)


def profile(agent: str, data: str, preset: str, overrides: dict, steps: int = 5, cache_dir: str | None = None) -> str:
    """Markdown: one training step's FLOPs, the compute bound at this CPU's GEMM rate, and its time by kind of op."""
    from torch.profiler import ProfilerActivity
    from torch.profiler import profile as torch_profile
    from torch.utils.flop_counter import FlopCounterMode

    config, dataset, _, policy = _setup(agent, data, preset, overrides, cache_dir)
    policy.train()
    optimizer = make_optimizer(policy, config)
    ema = EMA(policy, config.ema_max_decay)
    batch = dataset.__getitems__(list(range(config.batch_size)))

    def step(i: int) -> None:
        loss, _ = policy.compute_loss(batch)
        optimizer.zero_grad(set_to_none=True)
        loss.backward()
        optimizer.step()
        ema.update(policy, i)

    for i in range(3):
        step(i)
    counter = FlopCounterMode(display=False)
    with counter:
        step(3)
    flops = counter.get_total_flops()
    dtype = torch.bfloat16 if config.precision == "bf16" else torch.float32
    a, b = torch.randn(4096, 1024, dtype=dtype), torch.randn(1024, 1024, dtype=dtype)
    a @ b
    start = time.perf_counter()
    for _ in range(10):
        a @ b
    gemm = 10 * 2 * 4096 * 1024 * 1024 / (time.perf_counter() - start)
    with torch_profile(activities=[ProfilerActivity.CPU]) as prof:
        start = time.perf_counter()
        for i in range(steps):
            step(i)
        wall = (time.perf_counter() - start) / steps
    self_ms: dict[str, float] = {}
    for event in prof.key_averages():
        self_ms[event.key] = self_ms.get(event.key, 0.0) + event.self_cpu_time_total / 1e3 / steps
    total = sum(self_ms.values())
    rows = []
    for label, names in _CATEGORIES:
        ms = sum(self_ms.pop(n, 0.0) for n in names)
        rows.append((label, ms))
    top = sorted(self_ms.items(), key=lambda kv: -kv[1])[:4]
    rows.append((f"the other ops (top: {', '.join(f'`{k}`' for k, _ in top)})", sum(self_ms.values())))
    lines = [
        f"One step of `{agent}` (`{' '.join(f'{k}={v}' for k, v in overrides.items())}`, batch "
        f"{config.batch_size}): {flops / 1e9:.1f} GFLOP of matmuls and convolutions (forward and backward, "
        f"PyTorch's FLOP counter). This CPU core multiplies {dtype} 4096x1024 by 1024x1024 at "
        f"{gemm / 1e9:.0f} GFLOP/s, so those FLOPs alone need {1e3 * flops / gemm:.0f} ms; the step takes "
        f"{1e3 * wall:.0f} ms under the profiler ({total:.0f} ms of it in ops' own time):",
        "",
        "| ops | ms per step | share of the ops' time |",
        "|---|---|---|",
    ]
    lines += [f"| {label} | {ms:.0f} | {ms / total:.0%} |" for label, ms in rows]
    return "\n".join(lines)


# --- comparison against older code ----------------------------------------------------------------


def _measure_in(tree: Path, args: argparse.Namespace, overrides: list[str]) -> dict[str, float]:
    """One measurement by the ``train_speed`` of the checkout ``tree``, in a fresh process; its printed numbers."""
    cmd = [
        "--data",
        args.data,
        "--agent",
        args.agent,
        "--preset",
        args.preset,
        "--steps",
        str(args.steps),
        "--warmup",
        str(args.warmup),
        "--chunks",
        str(args.chunks),
        "--threads",
        str(args.threads or 1),
        *(["--cache-dir", args.cache_dir] if args.cache_dir else []),
        *(x for item in overrides for x in ("--set", item)),
    ]
    out = run_module_in(tree, "benchmarks.perf.train_speed", cmd, threads=args.threads or 1)
    return {m[1]: float(m[2]) for m in map(_LINE.match, out.splitlines()) if m}


def _parse_row(text: str) -> tuple[str, list[str]]:
    label, sep, settings = text.partition("=")
    if not sep or not label:
        raise ValueError(f"--row expects LABEL=KEY=VALUE,KEY=VALUE (or LABEL= for the preset), got {text!r}")
    return label, [s for s in settings.split(",") if s]


def compare(args: argparse.Namespace) -> str:
    """Every ``--row`` with this code, the first also with the code at ``--compare``; the Markdown table."""
    from mugil_envs.progress import progress_bar

    rows = [_parse_row(r) for r in args.row]
    with worktree_at(args.compare) as base:
        plan = [("base", *rows[0])] + [("this", label, sets) for label, sets in rows]
        runs: dict[tuple[str, str], list[dict[str, float]]] = {}
        with progress_bar(total=args.rounds * len(plan), desc="train_speed", unit="run") as bar:
            for _ in range(args.rounds):
                for code, label, sets in plan:
                    tree = base if code == "base" else ROOT
                    runs.setdefault((code, label), []).append(_measure_in(tree, args, sets))
                    bar.update(1)
    reference = statistics.median(r["train_samples_per_s"] for r in runs[("base", rows[0][0])])
    lines = [
        "| config | code | train samples/s (median; min-max) | x the old code | step ms | data share | "
        "inference ms / chunk |",
        "|---|---|---|---|---|---|---|",
    ]
    for (code, label), results in runs.items():
        sps = [r["train_samples_per_s"] for r in results]
        sets = dict(rows)[label]
        name = f"{label} (`{' '.join(sets)}`)" if sets else label
        lines.append(
            f"| {name} | {args.compare if code == 'base' else 'this'} | {statistics.median(sps):.0f}; "
            f"{min(sps):.0f}-{max(sps):.0f} | {statistics.median(sps) / reference:.2f} | "
            f"{statistics.median(r['step_ms'] for r in results):.0f} | "
            f"{statistics.median(r['data_share'] for r in results):.1%} | "
            f"{statistics.median(r['inference_ms_per_chunk'] for r in results):.1f} |"
        )
    from agents.attention import cpu_has_bf16

    bf16 = cpu_has_bf16()
    return "\n".join(
        [
            f"`{args.agent}` on `{args.data}` (preset `{args.preset}`), {args.steps} steps after {args.warmup} of "
            f"warm-up, {args.threads or 1} thread(s), {args.rounds} interleaved rounds, each measurement in its own "
            f"process; torch {torch.__version__}; the CPU {'has' if bf16 else 'lacks'} native bf16 (`avx512_bf16` or "
            "`amx_bf16`).",
            "",
            *lines,
        ]
    )


def main(argv: list[str] | None = None) -> None:
    """Parse the CLI, measure, print one line per number (or, with ``--compare``, the table)."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--data", required=True, help="folder of *_demo.hdf5 files")
    parser.add_argument("--agent", default="mugil", choices=("mdt", "mugil"))
    parser.add_argument("--preset", default="quick", choices=sorted(PRESETS))
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    parser.add_argument("--steps", type=int, default=30)
    parser.add_argument("--warmup", type=int, default=5)
    parser.add_argument("--chunks", type=int, default=10)
    parser.add_argument("--threads", type=int, default=None)
    parser.add_argument("--cache-dir", default=None)
    parser.add_argument("--compare", default=None, metavar="REF", help="git ref of the code to measure against")
    parser.add_argument(
        "--row",
        action="append",
        default=[],
        metavar="LABEL=KEY=VALUE,...",
        help="a configuration of the --compare table (repeatable; the first is also run at REF)",
    )
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--write", action="store_true", help="with --compare: save results/train_speed.md")
    parser.add_argument("--note", default="", help="with --write: a sentence on the conditions (e.g. the load)")
    parser.add_argument(
        "--profile",
        action="store_true",
        help="with --compare: add where the last row's step spends its time (FLOPs and ops)",
    )
    args = parser.parse_args(argv)
    if args.threads:
        torch.set_num_threads(args.threads)
    if args.compare:
        if not args.row:
            parser.error("--compare needs at least one --row")
        from benchmarks.perf.report import emit

        body = compare(args)
        if args.profile:
            torch.set_num_threads(args.threads or 1)
            last = parse_overrides(_parse_row(args.row[-1])[1])
            body += "\n\n" + profile(args.agent, args.data, args.preset, last, cache_dir=args.cache_dir)
        emit("train_speed", "Training and inference speed of MDT / MuGIL", body, args.write, args.note)
        return
    result = measure(
        args.agent,
        args.data,
        args.preset,
        parse_overrides(args.set),
        args.steps,
        args.warmup,
        args.chunks,
        args.cache_dir,
    )
    print(
        f"# {args.agent} {args.preset} {' '.join(args.set)} | torch {torch.__version__}, "
        f"{torch.get_num_threads()} threads, {platform.processor() or platform.machine()}"
    )
    for key, value in result.items():
        print(f"{key:24s} {value:10.3f}")


if __name__ == "__main__":
    main()
