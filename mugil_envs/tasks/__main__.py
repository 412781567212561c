"""``python -m mugil_envs.tasks --suite S --format md|json``: see :mod:`mugil_envs.tasks.export`."""

from mugil_envs.tasks.export import main

main()
