"""``python -m mugil_envs.demos generate|export ...`` (:mod:`mugil_envs.demos.cli`)."""

from mugil_envs.demos.cli import main

main()
