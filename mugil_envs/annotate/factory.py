"""The instruction generators by name: ``make_generator("template" | "openai", ...)``.

Kept apart from the interface (:mod:`mugil_envs.annotate.generator`), which the implementations import.
"""

from __future__ import annotations

from mugil_envs.annotate.chat import ChatGenerator
from mugil_envs.annotate.generator import InstructionGenerator
from mugil_envs.annotate.template import TemplateGenerator

__all__ = ["GENERATORS", "make_generator"]

GENERATORS = ("template", "openai")


def make_generator(name: str, url: str | None = None, model: str | None = None, **kwargs) -> InstructionGenerator:
    """A generator by name: ``"template"``, or ``"openai"`` (needs ``url`` and ``model``)."""
    if name == "template":
        return TemplateGenerator(**kwargs)
    if name == "openai":
        if not url or not model:
            raise ValueError(f"the openai generator needs an endpoint url and a model name, got {url!r}, {model!r}")
        return ChatGenerator(url, model, **kwargs)
    raise ValueError(f"generator must be one of {GENERATORS}, got {name!r}")
