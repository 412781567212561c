"""``python -m mugil_envs.tasks --suite S --format md|json``: see :mod:`mugil_envs.tasks.export`."""

from mugil_envs.errors import run_main
from mugil_envs.tasks.export import main

raise SystemExit(run_main(main, "python -m mugil_envs.tasks"))
