"""The leaderboard's data model: result files grouped into measured rows, rates with Wilson intervals.

Runs with the same agent (label, factory arguments other than the checkpoint), preset, env
settings, language, step limits and config (other than :data:`PER_RUN_KEYS`) form one
*measured row*; their episodes are pooled, and :attr:`Row.seeds` keeps them by
training seed for the spread over seeds.
"""

from __future__ import annotations

import json
import math
from collections import defaultdict
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from typing import Any

from benchmarks.results import EpisodeRecord, RunResult
from mugil_envs.tasks.stages import count_stage_reaches
from mugil_envs.tasks.suites import EVAL_SUITES, SUITE_MAX_STEPS

__all__ = [
    "PER_RUN_KEYS",
    "PER_SUITE_ARM_KEYS",
    "Rate",
    "Row",
    "ablation_value",
    "ratios",
    "rows_from",
    "stagewise",
    "wilson_interval",
]

PER_RUN_KEYS = frozenset({"seed", "checkpoint_sha256", "data_digest", "train_samples", "train_seconds"})
"""Config keys that differ between the runs one method pools (its training seeds, their checkpoints,
each suite's training data, what each training cost): not part of a row's identity."""
PER_SUITE_ARM_KEYS = frozenset({"steps_per_epoch"})
"""Config keys a study arm (a run whose config names its ``arm``) resolves from each suite's data: an
arm's epoch can be one pass over the suite's demo frames, so its steps differ by suite while its name
fixes its budget. Not part of such a row's identity; the row shows the value its runs share, or 0 (an
epoch is one pass) where they differ."""
Z95 = 1.959963984540054
"""Two-sided 95% normal quantile."""


def wilson_interval(successes: int, n: int, z: float = Z95) -> tuple[float, float]:
    """Wilson score interval of a binomial proportion, as fractions in [0, 1].

    Args:
        successes: number of successes, ``0 <= successes <= n``.
        n: number of trials, ``> 0``.
        z: normal quantile (default: 95% two-sided).
    """
    if n <= 0 or not 0 <= successes <= n:
        raise ValueError(f"need 0 <= successes <= n and n > 0, got successes={successes}, n={n}")
    p = successes / n
    denom = 1.0 + z * z / n
    centre = (p + z * z / (2 * n)) / denom
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / denom
    return max(0.0, centre - half), min(1.0, centre + half)


@dataclass(frozen=True)
class Rate:
    """A success count out of ``n`` episodes."""

    successes: int
    n: int

    @classmethod
    def of(cls, episodes: Sequence[EpisodeRecord]) -> Rate:
        """The successes among ``episodes`` (at least one)."""
        return cls(sum(e.success for e in episodes), len(episodes))

    @property
    def pct(self) -> float:
        """Success rate in percent."""
        return 100.0 * self.successes / self.n

    @property
    def interval_pct(self) -> tuple[float, float]:
        """95% Wilson interval in percent."""
        lo, hi = wilson_interval(self.successes, self.n)
        return 100.0 * lo, 100.0 * hi

    def cell(self) -> str:
        """``"70.0 [39.7, 89.2] n=10"``."""
        lo, hi = self.interval_pct
        return f"{self.pct:.1f} [{lo:.1f}, {hi:.1f}] n={self.n}"


@dataclass
class Row:
    """One measured leaderboard row: the pooled episodes of runs with the same settings."""

    label: str
    preset: str
    env: str
    language: str
    protocol: str
    config: dict[str, Any]
    run_ids: list[str] = field(default_factory=list)
    episodes: list[EpisodeRecord] = field(default_factory=list)
    seeds: dict[Any, list[EpisodeRecord]] = field(default_factory=dict)
    """Training seed (the config's ``seed``; ``None`` when it has none) -> that seed's episodes."""
    variant: str = ""
    """What sets the row apart from others with the same label and preset (empty if none)."""
    demos: dict[tuple[Any, str], str] = field(default_factory=dict)
    """(training seed, evaluated suite) -> the digest of the demos that seed was trained on, where recorded."""
    training: dict[tuple[Any, str], tuple[int, float, str]] = field(default_factory=dict)
    """(training seed, evaluated suite) -> (samples, training-loop seconds, the evaluating machine's CPU), where
    the result records them (``train_samples``, ``train_seconds``)."""

    @property
    def trained(self) -> bool:
        """Whether the runner trained this row's policy under its preset (an expert or a plug-in is not trained)."""
        return "train_preset" in self.config

    @property
    def name(self) -> str:
        """Label, a trained row's preset, the variant: ``"mugil (quick, fine_kind=non_semantic)"``, ``"scripted"``.

        An untrained row's preset chose only its evaluation protocol, which :meth:`describe` gives: it is not named.
        """
        parts = [self.preset] if self.trained else []
        parts += [self.variant] if self.variant else []
        return f"{self.label} ({', '.join(parts)})" if parts else self.label

    def describe(self) -> str:
        """What was measured: preset (of a trained row), observation mode and image size, language, protocol."""
        text = " · ".join(["measured", *([self.preset] if self.trained else []), self.env, f"{self.language} language"])
        text += f" · {self.protocol}"
        if "train_preset" in self.config and self.config.get("train_initial_states") != ["sampled"]:
            text += " · **trained on demos from the evaluation's fixed init states (before the held-out split)**"
        return text

    def suite_episodes(self, suite: str) -> list[EpisodeRecord]:
        """This row's episodes of ``suite``."""
        return [e for e in self.episodes if e.suite == suite]

    def seeds_on(self, suite: str) -> list[Any]:
        """The training seeds with episodes of ``suite``, in :attr:`seeds` order."""
        return [k for k, eps in self.seeds.items() if any(e.suite == suite for e in eps)]

    def subset_note(self, suite: str, seeds: Iterable[Any]) -> str:
        """`` (seed 0)`` / `` (seeds 0, 1)`` when ``seeds`` are not all of this row's seeds on ``suite``, else ``""``.

        A cell computed on a subset of a row's training seeds says so, so that it is never mistaken
        for the row's rate over all of them, which other tables give.
        """
        chosen = [s for s in seeds if s is not None]
        if not chosen or set(chosen) == {s for s in self.seeds_on(suite) if s is not None}:
            return ""
        return f" (seed{'s' if len(chosen) > 1 else ''} {', '.join(map(str, sorted(chosen)))})"

    def seed_episodes(self, suite: str, seeds: Iterable[Any]) -> list[EpisodeRecord]:
        """This row's episodes of ``suite`` from the training ``seeds`` (in their order)."""
        return [e for k in seeds for e in self.seeds.get(k, ()) if e.suite == suite]

    def rate(self, suite: str) -> Rate | None:
        """Pooled success over the suite's episodes (``None`` if none)."""
        eps = self.suite_episodes(suite)
        return Rate.of(eps) if eps else None

    def demo_sets(self, suites: Iterable[str], seeds: Iterable[Any] | None = None) -> frozenset[str]:
        """The digests of the demos this row's ``seeds`` (default: all) were trained on for ``suites``."""
        seeds = set(self.seeds if seeds is None else seeds)
        suites = set(suites)
        return frozenset(d for (seed, suite), d in self.demos.items() if seed in seeds and suite in suites)

    def seed_rates(self, suite: str) -> list[Rate]:
        """One rate per training seed with episodes of ``suite``, in seed order."""
        out = []
        for seed in sorted(self.seeds, key=lambda s: (s is None, s)):
            eps = [e for e in self.seeds[seed] if e.suite == suite]
            if eps:
                out.append(Rate.of(eps))
        return out

    def average(self) -> tuple[float | None, Rate | None]:
        """Mean of the four evaluation suites' rates, and the pooled rate when their n are equal.

        With equal n the mean equals the pooled rate, so its Wilson interval applies; otherwise
        only the mean is given. ``(None, None)`` unless all four suites were evaluated.
        """
        rates = [self.rate(s) for s in EVAL_SUITES]
        if any(r is None for r in rates):
            return None, None
        mean = sum(r.pct for r in rates) / len(rates)
        pooled = Rate(sum(r.successes for r in rates), sum(r.n for r in rates))
        return mean, pooled if len({r.n for r in rates}) == 1 else None


def _env_label(env: dict[str, Any]) -> str:
    base = f"env v{env['env_version']}"
    physics = env.get("physics", "exact")  # before the mode was recorded, robosuite's loop: bit-identical to exact
    if physics not in ("exact", "robosuite"):  # only bit-identical loops pool; any other mode is its own row
        base += f" · {physics} physics"
    if env.get("cameras"):
        return f"{env['obs_mode']} {'+'.join(env['cameras'])} {env['camera_size']}px {env['render_quality']} · {base}"
    return f"{env['obs_mode']} · {base}"


def _protocol_label(protocol: dict[str, Any]) -> str:
    limits = protocol["step_limits"]
    if all(SUITE_MAX_STEPS.get(s) == n for s, n in limits.items()):
        steps = "suite step limits"
    elif len(set(limits.values())) == 1:
        steps = f"{next(iter(limits.values()))} steps"
    else:
        steps = "step limits " + ", ".join(f"{s} {n}" for s, n in sorted(limits.items()))
    return f"{steps}, settle {protocol['settle_steps']}"


def _per_run(config: dict) -> frozenset[str]:
    """The keys of ``config`` that are not part of its row's identity."""
    return PER_RUN_KEYS | (PER_SUITE_ARM_KEYS if "arm" in config else frozenset())


def rows_from(results: Iterable[RunResult]) -> list[Row]:
    """Group runs into measured rows (pooling their episodes), sorted by label and preset."""
    rows: dict[str, Row] = {}
    per_suite: dict[str, dict[str, set]] = {}  # per row key, the values each PER_SUITE_ARM_KEYS key took
    for run in results:
        row = Row(
            label=run.agent["label"],
            preset=run.preset,
            env=_env_label(run.env),
            language=run.protocol["language"],
            protocol=_protocol_label(run.protocol),
            config={k: v for k, v in run.config.items() if k not in _per_run(run.config)},
        )
        kwargs = {k: v for k, v in (run.agent.get("kwargs") or {}).items() if k != "checkpoint"}
        key = json.dumps(
            [row.label, run.agent.get("target"), kwargs, row.preset, row.env, row.language, row.protocol, row.config],
            sort_keys=True,
        )
        row = rows.setdefault(key, row)
        if "arm" in run.config:
            for k in PER_SUITE_ARM_KEYS & set(run.config):
                per_suite.setdefault(key, {}).setdefault(k, set()).add(json.dumps(run.config[k]))
        row.run_ids.append(run.run_id)
        row.episodes.extend(run.episodes)
        row.seeds.setdefault(run.config.get("seed"), []).extend(run.episodes)
        if digest := run.config.get("data_digest"):
            row.demos.update({(run.config.get("seed"), suite): digest for suite in run.protocol["tasks"]})
        if "train_seconds" in run.config:
            cost = (run.config["train_samples"], run.config["train_seconds"], run.hardware.get("cpu", "?"))
            row.training.update({(run.config.get("seed"), suite): cost for suite in run.protocol["tasks"]})
    for key, seen in per_suite.items():  # one value: shown as it is; several: the arm's epoch is one pass (0)
        rows[key].config.update({k: json.loads(next(iter(v))) if len(v) == 1 else 0 for k, v in seen.items()})
    ordered = sorted(rows.values(), key=lambda r: (r.label, r.preset, r.env, r.language, r.protocol, r.run_ids))
    _name_variants(ordered)
    return ordered


def _name_variants(rows: Sequence[Row]) -> None:
    """Set :attr:`Row.variant` where rows share a name (label, and a trained row's preset): the settings that differ."""
    groups: dict[tuple[str, str], list[Row]] = defaultdict(list)
    for row in rows:
        groups[row.label, row.preset if row.trained else ""].append(row)
    for group in groups.values():
        if len(group) < 2:
            continue
        keys = sorted({k for row in group for k in row.config})
        differing = [k for k in keys if len({json.dumps(row.config.get(k), sort_keys=True) for row in group}) > 1]
        for row in group:
            parts = [
                f"{a}={getattr(row, a)}"
                for a in ("env", "language", "protocol")
                if len({getattr(r, a) for r in group}) > 1
            ]
            parts += [f"{k}={ablation_value(k, row.config) if k in row.config else '—'}" for k in differing]
            row.variant = ", ".join(parts) or f"run {row.run_ids[0]}"


def stagewise(episodes: Sequence[EpisodeRecord]) -> list[tuple[int, int]]:
    """Stage-wise success counts over tasks with different numbers of stages.

    Args:
        episodes: records of one suite (any tasks).

    Returns:
        Per stage k (index k-1), ``(reached, eligible)``: episodes that completed stages 1..k in
        order, out of the episodes whose task has at least k stages.
    """
    by_task: dict[tuple[str, int], list[EpisodeRecord]] = defaultdict(list)
    for e in episodes:
        by_task[e.suite, e.task_id].append(e)
    depth = max((e.num_stages for e in episodes), default=0)
    reached, eligible = [0] * depth, [0] * depth
    for records in by_task.values():
        n = records[0].num_stages
        if any(r.num_stages != n for r in records):
            raise ValueError(f"task {records[0].suite} {records[0].task_id} has records with different num_stages")
        counts = count_stage_reaches([r.to_dict() for r in records], n)["ordered"]
        for k, c in enumerate(counts):
            reached[k] += c
            eligible[k] += len(records)
    return list(zip(reached, eligible, strict=True))


def ratios(value: Any) -> tuple[float, float, float] | None:
    """``language_ratios`` as (coarse, fine, both) floats from a list or a dict, else ``None``."""
    if isinstance(value, dict) and set(value) == {"coarse", "fine", "both"}:
        value = [value["coarse"], value["fine"], value["both"]]
    if isinstance(value, list | tuple) and len(value) == 3 and all(isinstance(v, int | float) for v in value):
        return float(value[0]), float(value[1]), float(value[2])
    return None


def ablation_value(key: str, config: dict[str, Any]) -> str:
    """A config value as an ablation table prints it (``0.6 : 0.1 : 0.3``, ``on (λ=0.2)``)."""
    value = config.get(key)
    if key == "language_ratios" and ratios(value) is not None:
        return " : ".join(f"{v:g}" for v in ratios(value))
    if key == "sal_weight" and isinstance(value, int | float):
        return f"on (λ={value:g})" if value > 0 else "off"
    return str(value)
