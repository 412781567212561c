"""The paper's study, MDT vs MuGIL under one protocol: its arms, its jobs and its leaderboard section.

* :mod:`benchmarks.study.arms`: every trained configuration, the titles and the pairs the report
  compares, defined once;
* :mod:`benchmarks.study.runner`: running a job (train, then evaluate) and ``python -m benchmarks.study``;
* :mod:`benchmarks.study.report`: the leaderboard's study section and the README's results block,
  plugged into the generic leaderboard (:mod:`benchmarks.leaderboard`) as a section, which the
  leaderboard finds through its entry point and never imports.
"""

from benchmarks.study.arms import ARMS, DEMOS_PER_TASK, EVAL_SEED, PRESET, ROLLOUTS, TRAIN_PRESET, Arm, Job, jobs
from benchmarks.study.runner import main, robustness_variants, run_job

__all__ = [
    "ARMS",
    "DEMOS_PER_TASK",
    "EVAL_SEED",
    "PRESET",
    "ROLLOUTS",
    "TRAIN_PRESET",
    "Arm",
    "Job",
    "jobs",
    "main",
    "robustness_variants",
    "run_job",
]
