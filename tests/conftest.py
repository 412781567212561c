"""Shared fixtures."""

import os

os.environ.setdefault("MUJOCO_GL", "egl")

from collections import defaultdict  # noqa: E402

import pytest  # noqa: E402


@pytest.fixture(scope="session")
def expert_demos(tmp_path_factory):
    """A tiny generated dataset shared by the demo, annotation, agent and runner tests.

    Two expert demos of LIBERO-Object task 0 at 32x32 (``mugil_envs.demos.generate`` layout);
    returns ``(out_dir, task)``. Treat it as read-only: copy it before changing anything.
    """
    from mugil_envs.demos.generate import generate_task
    from mugil_envs.tasks.suites import get_task

    task = get_task("LIBERO-Object", 0)
    out = tmp_path_factory.mktemp("expert_demos")
    generate_task(task, out, num_demos=2, size=32)
    return out, task


@pytest.fixture(scope="session")
def annotated_demos(expert_demos, tmp_path_factory):
    """The shared expert demos (LIBERO-Object task 0, 2 demos, 32 px) through ``mugil_envs.annotate`` (S = 4)."""
    from mugil_envs.annotate.pipeline import annotate_dir
    from mugil_envs.annotate.template import TemplateGenerator

    out = tmp_path_factory.mktemp("annotated")
    annotate_dir(expert_demos[0], out, TemplateGenerator())
    return out


SIM_FIXTURES = frozenset({"expert_demos", "annotated_demos"})
"""Fixtures that run the simulator (the expert generating demos): a test that uses one, directly or through another
fixture, is a ``sim`` test wherever it lives."""


def pytest_collection_modifyitems(items):
    """Mark ``sim`` by fixture, not by module: ``-m "not sim"`` is then the fast, GL-free tier it says it is."""
    for item in items:
        if SIM_FIXTURES & set(getattr(item, "fixturenames", ())):
            item.add_marker(pytest.mark.sim)


@pytest.fixture
def read_rrd():
    """Read an .rrd file back with the rerun SDK: entity path -> column name -> values in row order."""
    import rerun.chunk

    def read(path) -> dict[str, dict[str, list]]:
        out: dict[str, dict[str, list]] = defaultdict(lambda: defaultdict(list))
        for chunk in rerun.chunk.RrdReader(path).store().stream():
            if chunk.entity_path.startswith("/__"):  # recording properties
                continue
            batch = chunk.to_record_batch()
            for name in batch.schema.names:
                if name != "log_time" and not name.startswith("rerun.controls"):  # wall clock, row ids
                    out[chunk.entity_path][name] += batch.column(name).to_pylist()
        return out

    return read
