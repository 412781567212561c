"""Baseline agents: MDT, MuGIL and reference agents, behind one interface (:class:`agents.base.Agent`).

``agents.make_agent(spec, checkpoint=None, **kw)`` builds any of them (``mdt | mugil | scripted |
random | sb3:PATH``); ``python -m agents.train`` trains MDT and MuGIL.
"""

from agents.base import Agent, ChunkedAgent
from agents.registry import make_agent

__all__ = ["Agent", "ChunkedAgent", "make_agent"]
