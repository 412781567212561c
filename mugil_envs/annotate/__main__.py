"""``python -m mugil_envs.annotate ...`` (see :mod:`mugil_envs.annotate.cli`)."""

from mugil_envs.annotate.cli import main
from mugil_envs.errors import run_main

raise SystemExit(run_main(main, "python -m mugil_envs.annotate"))
