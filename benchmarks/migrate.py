"""``python -m benchmarks.migrate FILE...``: bring result files to the current record format.

A result file used to name its checkpoint by an absolute path, and that path was part of the run's
identity. Now a checkpoint counts by its digest (:func:`benchmarks.evaluate.spec.identity_of`) and
is recorded by :func:`mugil_envs.files.portable_path`. For each file this tool

1. rebuilds the run's :class:`benchmarks.evaluate.EvalSpec` from the file: the settings a result
   records, with the few the file cannot tell apart (the row label given or derived, all tasks
   listed or none, the env settings the caller set) searched until the *old* identity matches the
   file's;
2. gives the file its new identity and run id (same label and preset, new digest) and the portable
   checkpoint path, and leaves every episode as it is;
3. with ``--write``, writes it under its new name, removes the old one, and rewrites the old run id
   in the given ``--references`` files (tables and docs that cite it).

With ``--checkpoints DIR``, a learned agent's file that lacks the training cost gets it (``train_samples``,
``train_seconds``: :func:`benchmarks.pipeline.training_cost`) from the checkpoint under ``DIR`` whose
digest the file records. Those keys are not part of the identity, so the run id stays.

A file whose old identity cannot be rebuilt (written by a version of the runner whose settings
differ from today's) keeps its identity and run id: a rerun could not resume it anyway. Its
checkpoint path is still made portable.
"""

from __future__ import annotations

import argparse
import itertools
import json
import re
from pathlib import Path
from typing import Any

from benchmarks.evaluate.spec import ENV_KWARGS, identity_of, settings_digest
from benchmarks.results import load_result
from mugil_envs.errors import add_debug_option, run_main
from mugil_envs.files import portable_path, write_json_atomic

__all__ = ["add_training_cost", "migrate_file", "old_spec"]


def old_spec(data: dict[str, Any]) -> dict[str, Any] | None:
    """The ``asdict(EvalSpec)`` whose identity by the old rule (paths, not digests) is the file's, or ``None``."""
    agent, protocol, env = data["agent"], data["protocol"], data.get("env") or {}
    suites = list(protocol["tasks"])
    task_lists = {json.dumps(v) for v in protocol["tasks"].values()}
    limits = set(protocol["step_limits"].values())
    env_keys = sorted(k for k in ENV_KWARGS if k in env)
    for label, tasks, max_steps, n in itertools.product(
        (None, agent["label"]),
        (None, json.loads(next(iter(task_lists)))) if len(task_lists) == 1 else (None,),
        (None, *limits) if len(limits) == 1 else (None,),
        range(len(env_keys) + 1),
    ):
        for keys in itertools.combinations(env_keys, n):
            spec = {
                "agent": {"target": agent["target"], "kwargs": agent["kwargs"], "label": label},
                "suites": suites,
                "task_ids": tasks,
                "rollouts": protocol["rollouts_per_task"],
                "seed": data["seeds"]["seed"],
                "language": protocol["language"],
                "max_steps": max_steps,
                "settle_steps": protocol["settle_steps"],
                "env_kwargs": {k: env[k] for k in keys},
                "preset": data["preset"],
                "config": data["config"],
            }
            if settings_digest(spec) == data["identity"]:  # the old rule: the path itself in the hash
                return spec
    return None


def migrate_file(path: str | Path) -> tuple[dict[str, Any], str]:
    """The migrated content of result file ``path``, and how: ``"identity"`` (a new id), ``"path"`` or ``"none"``."""
    data = json.loads(Path(path).read_text())
    load_result(path)  # a valid result file, or a clear error
    checkpoint = data["agent"].get("kwargs", {}).get("checkpoint")
    if not isinstance(checkpoint, str) or not Path(checkpoint).is_absolute():
        return data, "none"
    spec = old_spec(data)
    kwargs = {**data["agent"]["kwargs"], "checkpoint": portable_path(checkpoint)}
    out = {**data, "agent": {**data["agent"], "kwargs": kwargs}}
    if spec is None or "checkpoint_sha256" not in data["config"]:
        return out, "path"
    identity = identity_of(spec)
    prefix = data["run_id"][: -len(data["identity"][:10])]
    out.update(identity=identity, run_id=f"{prefix}{identity[:10]}")
    return out, "identity"


def add_training_cost(data: dict[str, Any], checkpoints: dict[str, Path]) -> bool:
    """Add the derived training keys to ``data``'s config from its checkpoint in ``checkpoints`` (digest -> path).

    Returns whether ``data`` changed: False when it already has them or its checkpoint is not among ``checkpoints``.
    """
    from agents.checkpoint import load_checkpoint
    from benchmarks.evaluate.spec import DERIVED_CONFIG_KEYS
    from benchmarks.pipeline import training_cost

    config = data["config"]
    path = checkpoints.get(config.get("checkpoint_sha256", ""))
    if path is None or DERIVED_CONFIG_KEYS <= config.keys():
        return False
    derived = training_cost(load_checkpoint(path))  # the digest is known: the file is not hashed again
    data["config"] = {**config, **derived}
    return bool(derived)


def _checkpoints(folder: Path) -> dict[str, Path]:
    """Every ``checkpoint.pt`` under ``folder`` by its sha256."""
    from mugil_envs.files import file_sha256

    return {file_sha256(p): p for p in sorted(folder.rglob("checkpoint.pt"))}


def main(argv: list[str] | None = None) -> None:
    """CLI entry point."""
    p = argparse.ArgumentParser(prog="python -m benchmarks.migrate", description=__doc__.split("\n\n")[0])
    p.add_argument("files", nargs="+", type=Path, help="result files (<run_id>.json)")
    p.add_argument("--write", action="store_true", help="write the migrated files (default: only say what changes)")
    p.add_argument(
        "--references",
        nargs="*",
        type=Path,
        default=[],
        help="text files in which to replace each old run id by its new one (with --write)",
    )
    p.add_argument(
        "--checkpoints",
        type=Path,
        default=None,
        help="a folder of training runs: add each file's training cost from its checkpoint (found by digest)",
    )
    add_debug_option(p)
    args = p.parse_args(argv)
    if args.checkpoints is not None and not args.checkpoints.is_dir():
        p.error(f"--checkpoints expects a folder of training runs, got {args.checkpoints}")
    checkpoints = _checkpoints(args.checkpoints) if args.checkpoints is not None else {}
    renames: dict[str, str] = {}
    for path in args.files:
        if path.name.endswith(".episodes.jsonl") or not path.name.endswith(".json"):
            p.error(f"expected result files <run_id>.json, got {path}")
        data, how = migrate_file(path)
        if add_training_cost(data, checkpoints):
            how = "training cost" if how == "none" else f"{how}, training cost"
        print(f"{path.name}: {how}" + (f" -> {data['run_id']}.json" if how.startswith("identity") else ""))
        if args.write and how != "none":
            target = path.with_name(f"{data['run_id']}.json")
            write_json_atomic(target, data)
            if target != path:
                path.unlink()
                renames[path.stem] = data["run_id"]
    if args.write and renames:
        pattern = re.compile("|".join(map(re.escape, sorted(renames, key=len, reverse=True))))
        for ref in args.references:
            text = ref.read_text()
            new = pattern.sub(lambda m: renames[m.group(0)], text)
            if new != text:
                ref.write_text(new)
                print(f"references: {ref}")
    print(f"{len(renames)} run ids changed")


if __name__ == "__main__":
    raise SystemExit(run_main(main, "python -m benchmarks.migrate"))
