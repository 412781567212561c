"""Fixtures of the agent tests: the shared expert demos annotated, a language cache, one torch thread."""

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
def annotated_demos(expert_demos, tmp_path_factory) -> Path:
    """The shared expert demos (LIBERO-Object task 0, 2 demos, 32 px) through ``mugil_envs.annotate`` (S = 4)."""
    from mugil_envs.annotate.pipeline import annotate_dir
    from mugil_envs.annotate.template import TemplateGenerator

    out = tmp_path_factory.mktemp("annotated")
    annotate_dir(expert_demos[0], out, TemplateGenerator())
    return out


@pytest.fixture(scope="session")
def language_cache(tmp_path_factory) -> Path:
    """A language-embedding cache shared by the tests (and the training subprocesses)."""
    return tmp_path_factory.mktemp("language_cache")
