"""Baseline agents: MDT, MuGIL and reference agents."""
