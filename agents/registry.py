"""``make_agent(spec)``: every agent the runner can evaluate, by name.

Specs: ``random``, ``scripted``, ``mdt`` / ``mugil`` (need ``checkpoint``), ``sb3:PATH`` (a saved
stable-baselines3 model), ``openpi:HOST:PORT`` (a policy behind an openpi policy server, :mod:`agents.remote`).
"""

from __future__ import annotations

from collections.abc import Callable

from agents.base import Agent
from agents.names import LEARNED

__all__ = ["AGENTS", "make_agent", "register"]

AGENTS: dict[str, Callable[..., Agent]] = {}
"""Agent name -> factory ``(checkpoint, **kw) -> Agent``."""


def register(name: str) -> Callable[[Callable[..., Agent]], Callable[..., Agent]]:
    """Decorator adding a factory to :data:`AGENTS`."""

    def wrap(factory: Callable[..., Agent]) -> Callable[..., Agent]:
        AGENTS[name] = factory
        return factory

    return wrap


@register("random")
def _random(checkpoint: str | None = None, **kw) -> Agent:
    from agents.reference import RandomAgent

    return RandomAgent(**kw)


@register("scripted")
def _scripted(checkpoint: str | None = None, **kw) -> Agent:
    from agents.reference import ScriptedAgent

    return ScriptedAgent(**kw)


def _learned(name: str) -> Callable[..., Agent]:
    def factory(checkpoint: str | None = None, **kw) -> Agent:
        from agents.checkpoint import load_agent

        if checkpoint is None:
            raise ValueError(
                f"agent {name!r} needs a checkpoint: train one with "
                f"`python -m agents.train --agent {name} --data DIR --out DIR`"
            )
        return load_agent(checkpoint, expect=name, **kw)

    return factory


for _name in LEARNED:
    register(_name)(_learned(_name))


def make_agent(spec: str, checkpoint: str | None = None, **kw) -> Agent:
    """The agent ``spec`` names (``mdt | mugil | scripted | random | sb3:PATH | openpi:HOST:PORT``).

    ``kw`` go to its constructor.
    """
    if spec.startswith("sb3:"):
        from agents.sb3 import SB3Agent

        return SB3Agent(spec[len("sb3:") :], **kw)
    if spec.startswith("openpi:"):
        from agents.remote import OpenpiAgent, parse_spec

        host, port = parse_spec(spec)
        return OpenpiAgent(host, port, **kw)
    if spec not in AGENTS:
        raise ValueError(
            f"unknown agent {spec!r}; expected one of {sorted(AGENTS)}, sb3:PATH, openpi:HOST:PORT, "
            "or a plug-in's package.module:factory"
        )
    return AGENTS[spec](checkpoint, **kw)
