"""Fixtures of the agent tests: a language cache, one torch thread."""

from __future__ import annotations

from pathlib import Path

import pytest


@pytest.fixture(autouse=True, scope="session")
def one_torch_thread():
    """One intra-op thread: several times faster than two on a shared 2-core CI machine."""
    import torch

    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(threads)


@pytest.fixture(scope="session")
def language_cache(tmp_path_factory) -> Path:
    """A language-embedding cache shared by the tests (and the training subprocesses)."""
    return tmp_path_factory.mktemp("language_cache")
