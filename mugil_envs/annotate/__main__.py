"""``python -m mugil_envs.annotate ...`` (see :mod:`mugil_envs.annotate.cli`)."""

from mugil_envs.annotate.cli import main

main()
