"""MuGIL Bench environments: LIBERO suites with multi-granularity instructions.

``import mugil_envs`` registers ``MuGIL/LIBERO-Goal``, ``-Object``, ``-Spatial``, ``-10`` and
``-90`` with gymnasium, the 34 robustness variants (``MuGIL/LIBERO-Goal-swap``, ...; see
:mod:`mugil_envs.tasks.suites`) and the user suites of ``$MUGIL_TASKS`` (:mod:`mugil_envs.tasks.user`),
with string entry points; nothing heavy is imported here.
"""

from gymnasium.envs.registration import register, registry

from mugil_envs.quiet import silence_macro_warning
from mugil_envs.sim.gl import configure_headless_gl
from mugil_envs.tasks.suites import ALL_SUITES, ROBUSTNESS_SUITES, SUITE_MAX_STEPS, SUITES

__all__ = ["ENV_IDS", "ROBUSTNESS_ENV_IDS", "env_id"]
__version__ = "0.1.0"

configure_headless_gl()
silence_macro_warning()


def env_id(suite: str) -> str:
    """The gymnasium id of ``suite``, e.g. ``"MuGIL/LIBERO-10"``."""
    return f"MuGIL/{suite}"


ENV_IDS = tuple(env_id(suite) for suite in SUITES)
"""LIBERO's five suites."""
ROBUSTNESS_ENV_IDS = tuple(env_id(suite) for suite in ROBUSTNESS_SUITES)
"""LIBERO-PRO's perturbed variants of the four evaluation suites, e.g. ``MuGIL/LIBERO-Goal-swap``."""

for _suite in ALL_SUITES:
    if env_id(_suite) not in registry:
        register(
            id=env_id(_suite),
            entry_point="mugil_envs.env:LiberoEnv",
            max_episode_steps=SUITE_MAX_STEPS[_suite],
            kwargs={"suite": _suite},
        )
