"""``python -m mugil_envs.demos generate ...``."""

from mugil_envs.demos.generate import main

main()
