"""Benchmark runner, leaderboard and visualisations."""
