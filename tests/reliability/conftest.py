"""Fixtures of the reliability tests: one short, uninterrupted MDT training run on the shared demos."""

from __future__ import annotations

from pathlib import Path

import pytest
from reliability_jobs import run_quietly, train_command


@pytest.fixture(scope="session")
def reference_training(expert_demos, tmp_path_factory) -> tuple[Path, Path]:
    """``(run folder, language cache)`` of :func:`reliability_jobs.train_command`, run to the end uninterrupted."""
    cache = tmp_path_factory.mktemp("reliability_language_cache")
    out = tmp_path_factory.mktemp("reference_training")
    run_quietly(train_command(expert_demos[0], out, cache))
    return out, cache
