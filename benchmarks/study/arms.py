"""The study's arms: every trained configuration, its title, and the pairs the report compares, defined once.

An :class:`Arm` is one configuration (agent, config overrides, suites, training seeds, evaluation
languages); a :class:`Job` is one (suite, arm, training seed). The report
(:mod:`benchmarks.study.report`) reads the arms by the names and pairs declared here.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from mugil_envs.tasks.suites import EVAL_SUITES

__all__ = [
    "ARMS",
    "DEMOS_PER_TASK",
    "EVAL_SEED",
    "PRESET",
    "ROBUSTNESS_KINDS",
    "ROBUSTNESS_ROLLOUTS",
    "ROLLOUTS",
    "SEEDS",
    "SMOKE_PRESET",
    "TRAIN_PRESET",
    "Arm",
    "Job",
    "jobs",
    "BASELINE",
    "METHODS",
    "IMAGE_METHODS",
    "PIXEL_METHODS",
    "PIXEL_CHECKS",
    "LONG",
    "LONG_OVERRIDES",
    "LONG_METHODS",
    "SAL_PAIRS",
    "BUDGET_PAIRS",
    "ROBUSTNESS_PAIRS",
    "TITLES",
]

PRESET = "study"
"""The result files' preset name."""
SMOKE_PRESET = "study-smoke"
"""The preset of :func:`run_job`'s toy-scale results (``smoke=True``), which the study never reads."""
TRAIN_PRESET = "quick"
"""The training preset of every arm (``agents.mdt.config.PRESETS``), as ``make run`` trains it."""
DEMOS_PER_TASK = 20
ROLLOUTS = 20
SEEDS = (0, 1, 2)
EVAL_SEED = 0
"""The evaluation run seed: every arm meets the same episodes (init state i mod 50, same reset seeds)."""
ROBUSTNESS_KINDS = ("swap", "object", "lan")
"""With ``--robustness``, each checkpoint is also evaluated on these LIBERO-PRO variants of its suite."""
ROBUSTNESS_ROLLOUTS = 10
"""Rollouts per task on each variant (n = 100 per variant and checkpoint)."""
_ALL = EVAL_SUITES
_GOAL_10 = ("LIBERO-Goal", "LIBERO-10")
_OBJECT_10 = ("LIBERO-Object", "LIBERO-10")
IMAGE = {"obs_mode": "rgb", "mgf_weight": 0.1, "batch_size": 64, "epochs": 6}
"""The image variant: the ``quick`` preset's 64 px agentview ResNet (width 16) with MGF, 3000 steps at batch 64."""


LONG_OVERRIDES = {"epochs": 32}
"""The training-budget probe: the ``quick`` network for 16000 steps instead of 4000."""
PIXELS = {
    "obs_mode": "rgb",
    "mgf_weight": 0.1,
    "batch_size": 64,
    "epochs": 50,
    "steps_per_epoch": 0,
    "precision": "bf16",
}
"""The pixel study: the ``quick`` preset's 64 px agentview ResNet (width 16) with MGF, trained for the paper's budget,
50 passes over the suite's demo frames at batch 64 (``steps_per_epoch = 0``: an epoch is one pass), with bf16
matmuls and convolutions (``mdt-rgb-fp32`` is the same arm in float32, the check that bf16 changes nothing)."""
PIXELS_128 = {**PIXELS, "image_size": 128, "mgf_image_size": 128, "mgf_patch": 16}
"""The resolution check: 128 px frames, MGF's patches twice as wide (the same 8 x 8 patches per image)."""
PIXELS_PAPER_EPOCHS = {**PIXELS, "steps_per_epoch": 1000}
"""The ``paper`` preset's reading of an epoch (MDT's 1000 steps): 50 000 steps at batch 64, 3.2 M samples."""
_PIXEL_SAL_OFF_SEEDS = {"LIBERO-Goal": SEEDS, "LIBERO-10": SEEDS, "LIBERO-Object": (0,), "LIBERO-Spatial": (0,)}


@dataclass(frozen=True)
class Arm:
    """One trained configuration of the study.

    Attributes:
        name: the leaderboard label, e.g. ``"mugil"``.
        agent: ``mdt`` or ``mugil``.
        overrides: config fields on top of the ``study`` preset.
        suites: where it is trained and evaluated.
        seeds: training seeds.
        languages: evaluation languages per suite (default ``coarse`` only).
        about: one line for the docs.
        frames: side of the agentview frames its demos record (0: none, privileged state).
        suite_seeds: training seeds of particular suites, where they differ from ``seeds``.
    """

    name: str
    agent: str
    overrides: dict[str, Any]
    suites: tuple[str, ...]
    seeds: tuple[int, ...]
    about: str
    languages: dict[str, tuple[str, ...]] = field(default_factory=dict)
    frames: int = 0
    suite_seeds: dict[str, tuple[int, ...]] = field(default_factory=dict)

    def seeds_for(self, suite: str) -> tuple[int, ...]:
        """The training seeds of ``suite``."""
        return self.suite_seeds.get(suite, self.seeds)

    def languages_for(self, suite: str) -> tuple[str, ...]:
        """The evaluation languages of ``suite``."""
        return self.languages.get(suite, ("coarse",))


ARMS: tuple[Arm, ...] = (
    Arm("mdt", "mdt", {}, _ALL, SEEDS, "MDT: coarse language only"),
    Arm(
        "mugil",
        "mugil",
        {},
        _ALL,
        SEEDS,
        "MuGIL: mixed language 0.6:0.1:0.3 and SAL (lambda 0.2)",
        {"LIBERO-10": ("coarse", "predicted")},
    ),
    Arm("mugil-nosal", "mugil", {"sal_weight": 0.0}, _ALL, (0,), "MuGIL: mixed language, SAL off"),
    Arm(
        "mugil-nonsemantic",
        "mugil",
        {"fine_kind": "non_semantic"},
        _GOAL_10,
        (0,),
        'ablation: fine language "Task k. Step j"',
    ),
    Arm("mugil-r523", "mugil", {"language_ratios": (0.5, 0.2, 0.3)}, _GOAL_10, (0,), "ablation: ratios 0.5:0.2:0.3"),
    Arm("mugil-r703", "mugil", {"language_ratios": (0.7, 0.0, 0.3)}, _GOAL_10, (0,), "ablation: ratios 0.7:0.0:0.3"),
    Arm("mugil-sal0.05", "mugil", {"sal_weight": 0.05}, _OBJECT_10, (0,), "SAL sensitivity: lambda 0.05"),
    Arm("mugil-sal0.1", "mugil", {"sal_weight": 0.1}, _OBJECT_10, (0,), "SAL sensitivity: lambda 0.1"),
    Arm(
        "mugil-salobs",
        "mugil",
        {"sal_input": "observation"},
        _OBJECT_10,
        (0,),
        "SAL's head reads the observation tokens only (not the language token)",
    ),
    Arm("mdt-16k", "mdt", LONG_OVERRIDES, _ALL, SEEDS, "training budget: MDT, 16000 steps (4x)"),
    Arm(
        "mugil-16k",
        "mugil",
        LONG_OVERRIDES,
        _ALL,
        SEEDS,
        "training budget: MuGIL, 16000 steps (4x)",
        {
            **dict.fromkeys(
                ("LIBERO-Goal", "LIBERO-Object", "LIBERO-Spatial"), ("coarse", "oracle-both", "oracle-fine")
            ),
            "LIBERO-10": ("coarse", "predicted"),
        },
    ),
    Arm(
        "mugil-nosal-16k",
        "mugil",
        {**LONG_OVERRIDES, "sal_weight": 0.0},
        _ALL,
        (0,),
        "training budget: MuGIL with SAL off, 16000 steps",
    ),
    Arm(
        "mugil-sal0.1-16k",
        "mugil",
        {**LONG_OVERRIDES, "sal_weight": 0.1},
        _OBJECT_10,
        (0,),
        "training budget: SAL sensitivity, lambda 0.1, 16000 steps",
    ),
    Arm(
        "mugil-sal0.05-16k",
        "mugil",
        {**LONG_OVERRIDES, "sal_weight": 0.05},
        _OBJECT_10,
        (0,),
        "training budget: SAL sensitivity, lambda 0.05, 16000 steps",
    ),
    Arm(
        "mugil-salobs-16k",
        "mugil",
        {**LONG_OVERRIDES, "sal_input": "observation"},
        _OBJECT_10,
        (0,),
        "training budget: SAL's head on the observation tokens only, 16000 steps",
    ),
    Arm("mdt-rgb64", "mdt", IMAGE, ("LIBERO-Object",), (0,), "image variant: MDT on a 64 px agentview", frames=64),
    Arm(
        "mugil-rgb64", "mugil", IMAGE, ("LIBERO-Object",), (0,), "image variant: MuGIL on a 64 px agentview", frames=64
    ),
    Arm("mdt-rgb", "mdt", PIXELS, _ALL, SEEDS, "from pixels: MDT, 64 px agentview, 50 passes at batch 64", frames=64),
    Arm(
        "mugil-rgb",
        "mugil",
        PIXELS,
        _ALL,
        SEEDS,
        "from pixels: MuGIL (0.6:0.1:0.3, SAL lambda 0.2), 50 passes",
        frames=64,
    ),
    Arm(
        "mugil-nosal-rgb",
        "mugil",
        {**PIXELS, "sal_weight": 0.0},
        _ALL,
        SEEDS,
        "from pixels: MuGIL, SAL off",
        frames=64,
        suite_seeds=_PIXEL_SAL_OFF_SEEDS,
    ),
    Arm(
        "mdt-rgb-fp32",
        "mdt",
        {**PIXELS, "precision": "fp32"},
        ("LIBERO-Object",),
        (0,),
        "from pixels: MDT in float32 (the bf16 check)",
        frames=64,
    ),
    Arm(
        "mdt-rgb128",
        "mdt",
        PIXELS_128,
        ("LIBERO-Object",),
        (0,),
        "from pixels: MDT at 128 px (the resolution check)",
        frames=128,
    ),
    Arm("mugil-rgb128", "mugil", PIXELS_128, ("LIBERO-Object",), (0,), "from pixels: MuGIL at 128 px", frames=128),
    Arm(
        "mdt-rgb-50k",
        "mdt",
        PIXELS_PAPER_EPOCHS,
        ("LIBERO-Object",),
        (0,),
        "from pixels: MDT, 50 epochs of 1000 steps (3.2 M samples)",
        frames=64,
    ),
    Arm(
        "mugil-rgb-50k",
        "mugil",
        PIXELS_PAPER_EPOCHS,
        ("LIBERO-Object",),
        (0,),
        "from pixels: MuGIL, 50 epochs of 1000 steps (3.2 M samples)",
        frames=64,
    ),
)
"""Every arm of the study (the leaderboard's study section reads them by name)."""


@dataclass(frozen=True)
class Job:
    """One (suite, arm, training seed): train, then evaluate in each of the arm's languages."""

    suite: str
    arm: Arm
    seed: int

    @property
    def key(self) -> str:
        """``<suite>-<arm>-s<seed>``, a folder and log name."""
        return f"{self.suite}-{self.arm.name}-s{self.seed}"

    def overrides(self) -> dict[str, Any]:
        """The config overrides of the training run."""
        return {**self.arm.overrides, "seed": self.seed}


def jobs(
    suites: tuple[str, ...] = _ALL, arms: tuple[str, ...] | None = None, seeds: tuple[int, ...] | None = None
) -> list[Job]:
    """The study's jobs, suite by suite; within a suite the first seed of every arm comes first."""
    by_name = {a.name: a for a in ARMS}
    unknown = sorted(set(arms or ()) - set(by_name))
    if unknown:
        raise ValueError(f"unknown study arms {unknown}; known: {list(by_name)}")
    chosen = [by_name[a] for a in arms] if arms else list(ARMS)
    missing = sorted(set(seeds or ()) - {s for a in chosen for suite in suites for s in a.seeds_for(suite)})
    if missing:
        have = {a.name: list(a.seeds) for a in chosen}
        raise ValueError(f"no chosen arm has training seed(s) {missing}; each arm's seeds: {have}")
    out = []
    for suite in suites:
        suite_jobs = [
            Job(suite, arm, s)
            for arm in chosen
            if suite in arm.suites
            for s in arm.seeds_for(suite)
            if seeds is None or s in seeds
        ]
        out += sorted(suite_jobs, key=lambda j: (j.arm.seeds_for(suite).index(j.seed), chosen.index(j.arm)))
    return out


# --- what the report compares -----------------------------------------------------------------

BASELINE = "mdt"
METHODS = ("mdt", "mugil-nosal", "mugil")
"""The study's main arms, in table order; the others are ablations (their own tables)."""
IMAGE_METHODS = ("mdt-rgb64", "mugil-rgb64")
"""The 3000-step image variant's arms (one suite)."""
PIXEL_METHODS = ("mdt-rgb", "mugil-nosal-rgb", "mugil-rgb")
"""The pixel study's main arms: the paper's regime (images, 50 passes over the demos), in table order."""
PIXEL_CHECKS = ("mdt-rgb-fp32", "mdt-rgb128", "mugil-rgb128", "mdt-rgb-50k", "mugil-rgb-50k")
"""The pixel study's checks on LIBERO-Object: float32, 128 px, the ``paper`` preset's epochs."""
LONG = "-16k"
"""The name suffix of an arm trained for 16000 steps instead of 4000: the same arm with :data:`LONG_OVERRIDES`."""
LONG_METHODS = tuple(m + LONG for m in METHODS)
"""The study's main arms trained for 16000 steps (the training-budget probe, becoming the study's budget)."""
SAL_PAIRS = (("mugil", "mugil-nosal"), ("mugil" + LONG, "mugil-nosal" + LONG), ("mugil-rgb", "mugil-nosal-rgb"))
"""(SAL on, SAL off) at each budget: the comparison tables' ``SAL on − off`` column."""
BUDGET_PAIRS = tuple((m, m + LONG) for m in (*METHODS, "mugil-sal0.05", "mugil-sal0.1", "mugil-salobs"))
"""(study arm, the same arm trained 4x longer): the training-budget table."""
ROBUSTNESS_PAIRS = (("mdt", "mugil"), ("mdt" + LONG, "mugil" + LONG))
"""(MDT, MuGIL) at each budget: the perturbation table's MuGIL − MDT on each variant and on its base suite."""
TITLES = {
    "mdt": "MDT",
    "mugil-nosal": "MuGIL (mixed language)",
    "mugil": "MuGIL (mixed language + SAL)",
    "mugil-sal0.05": "MuGIL (mixed language + SAL, λ = 0.05)",
    "mugil-sal0.1": "MuGIL (mixed language + SAL, λ = 0.1)",
    "mugil-salobs": "MuGIL (mixed language + SAL on the observation tokens)",
    "mdt-rgb64": "MDT, 64 px agentview",
    "mugil-rgb64": "MuGIL, 64 px agentview",
    "mdt-rgb": "MDT",
    "mugil-nosal-rgb": "MuGIL (mixed language)",
    "mugil-rgb": "MuGIL (mixed language + SAL)",
    "mdt-rgb-fp32": "MDT, float32",
    "mdt-rgb128": "MDT, 128 px",
    "mugil-rgb128": "MuGIL, 128 px",
    "mdt-rgb-50k": "MDT, 50 x 1000 steps",
    "mugil-rgb-50k": "MuGIL, 50 x 1000 steps",
}
TITLES.update({m + LONG: TITLES[m] for m, _ in BUDGET_PAIRS})
"""Each reported arm's name in the tables."""
