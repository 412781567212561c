"""``python -m benchmarks.study``."""

from benchmarks.study.runner import main
from mugil_envs.errors import run_main

raise SystemExit(run_main(main, "python -m benchmarks.study"))
