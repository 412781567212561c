"""Training and inference speed of MDT / MuGIL for a preset: samples/s, data-loading share, chunk latency.

``python -m benchmarks.perf.train_speed --data DIR [--agent mugil --preset quick --steps 30 --threads 1]
[--set KEY=VALUE ...]`` prints, after ``--warmup`` steps:

* ``train samples/s``: optimiser steps of ``batch_size`` samples per second (forward, backward, AdamW, EMA);
* ``data share``: the share of a step spent fetching the batch from the preloaded dataset
  (``DemoDataset.__getitems__``: gathers, language and goal draws), and ``preprocess share``:
  the observation's resize / random shift / CLIP normalisation (or state normalisation), which runs
  inside the step on the policy's device (timed again on its own);
* ``inference ms/chunk``: one ``predict_action_chunk`` (encoder once + DDIM steps) of the agent on one
  observation, i.e. per ``chunk`` env steps;
* ``data load s``: preloading the files into memory (once per run).
"""

from __future__ import annotations

import argparse
import platform
import time

import torch

from agents.checkpoint import policy_class
from agents.data import DemoDataset
from agents.language import build_vocabulary
from agents.mdt.config import PRESETS
from agents.mdt.policy import MDTAgent
from agents.optim import EMA
from agents.train import parse_overrides


def measure(agent: str, data: str, preset: str, overrides: dict, steps: int, warmup: int, chunks: int,
            cache_dir: str | None = None) -> dict[str, float]:  # fmt: skip
    """Run ``warmup + steps`` training steps and ``chunks`` inferences; return the timings."""
    cls = policy_class(agent)
    config = cls.config_class.preset(preset, **overrides)
    torch.manual_seed(config.seed)
    dataset = DemoDataset(data, seed=config.seed, **cls.dataset_kwargs(config))
    vocabulary = build_vocabulary(dataset.texts, config.language_encoder, cache_dir)
    dataset.set_vocabulary(vocabulary)
    policy = cls(config, **cls.policy_kwargs(dataset, vocabulary))
    if config.obs_mode == "state":
        policy.normalizer.fit(dataset.low_dim)
    ema = EMA(policy, config.ema_max_decay)
    optimizer = torch.optim.AdamW(policy.parameters(), lr=config.lr, betas=config.betas,
                                  weight_decay=config.weight_decay)  # fmt: skip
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


def main(argv: list[str] | None = None) -> None:
    """Parse the CLI, measure, print one line per number."""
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
    args = parser.parse_args(argv)
    if args.threads:
        torch.set_num_threads(args.threads)
    result = measure(args.agent, args.data, args.preset, parse_overrides(args.set), args.steps, args.warmup,
                     args.chunks, args.cache_dir)  # fmt: skip
    print(f"# {args.agent} {args.preset} {' '.join(args.set)} | torch {torch.__version__}, "
          f"{torch.get_num_threads()} threads, {platform.processor() or platform.machine()}")  # fmt: skip
    for key, value in result.items():
        print(f"{key:24s} {value:10.3f}")


if __name__ == "__main__":
    main()
