"""``python -m mugil_envs.demos generate|export ...`` (:mod:`mugil_envs.demos.cli`)."""

from mugil_envs.demos.cli import main
from mugil_envs.errors import run_main

raise SystemExit(run_main(main, "python -m mugil_envs.demos"))
