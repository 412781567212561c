"""The frozen task table: the single source of every suite, task id and language.

The table lives in ``data/tasks.json`` and is generated from the installed LIBERO package
(``python -m mugil_envs.tasks.suites --regenerate``); a test checks it still matches. Loading it
imports neither LIBERO nor MuJoCo, so registration and the fast tests stay cheap.
"""

from __future__ import annotations

import argparse
import json
import operator
import os
from dataclasses import asdict, dataclass
from functools import cache
from pathlib import Path

from mugil_envs.files import write_json_atomic

__all__ = [
    "EVAL_SUITES",
    "SUITES",
    "SUITE_MAX_STEPS",
    "LIBERO_SUITE_NAMES",
    "TaskSpec",
    "all_tasks",
    "get_task",
    "suite_tasks",
]

TABLE_PATH = Path(__file__).with_name("data") / "tasks.json"

LIBERO_SUITE_NAMES: dict[str, str] = {
    "LIBERO-Goal": "libero_goal",
    "LIBERO-Object": "libero_object",
    "LIBERO-Spatial": "libero_spatial",
    "LIBERO-10": "libero_10",
    "LIBERO-90": "libero_90",
}
"""Our suite names (as in the env ids) -> LIBERO's benchmark names."""

SUITES: tuple[str, ...] = tuple(LIBERO_SUITE_NAMES)
EVAL_SUITES: tuple[str, ...] = ("LIBERO-Goal", "LIBERO-Object", "LIBERO-Spatial", "LIBERO-10")
"""The four suites of the paper's Table II."""

SUITE_MAX_STEPS: dict[str, int] = {
    # OpenVLA / OpenVLA-OFT / openpi budgets: "longest training demo + margin"
    # (193/254/270/505/373 steps in the no-op-filtered official demos).
    "LIBERO-Spatial": 220,
    "LIBERO-Object": 280,
    "LIBERO-Goal": 300,
    "LIBERO-10": 520,
    "LIBERO-90": 400,
}
"""Policy steps per episode (settle steps excluded), the common LIBERO evaluation budget."""


@dataclass(frozen=True)
class TaskSpec:
    """One LIBERO task.

    Attributes:
        suite: our suite name, e.g. ``"LIBERO-10"``.
        index: task id inside the suite (LIBERO's default task order).
        name: LIBERO's task name (file stem of the BDDL and of the official demo file).
        language: the coarse instruction, LIBERO's ``task.language`` (what OpenVLA, lerobot
            and MDT's LIBERO loader condition on).
        bddl_language: the BDDL ``(:language ...)`` string (stored in official HDF5 files).
        bddl_file: BDDL path relative to LIBERO's ``bddl_files`` folder.
        init_states_file: init-state path relative to LIBERO's ``init_files`` folder.
        num_init_states: number of fixed initial states shipped for the task.
        max_episode_steps: the suite's policy-step budget.
    """

    suite: str
    index: int
    name: str
    language: str
    bddl_language: str
    bddl_file: str
    init_states_file: str
    num_init_states: int
    max_episode_steps: int

    @property
    def libero_suite(self) -> str:
        """LIBERO's benchmark name, e.g. ``"libero_10"``."""
        return LIBERO_SUITE_NAMES[self.suite]

    @property
    def demo_file(self) -> str:
        """Official demo path relative to LIBERO's datasets folder."""
        return f"{self.libero_suite}/{self.name}_demo.hdf5"


@cache
def _table() -> dict[str, tuple[TaskSpec, ...]]:
    rows = json.loads(TABLE_PATH.read_text())
    table: dict[str, list[TaskSpec]] = {suite: [] for suite in SUITES}
    for row in rows:
        table[row["suite"]].append(TaskSpec(**row))
    return {suite: tuple(sorted(tasks, key=lambda t: t.index)) for suite, tasks in table.items()}


def check_suite(suite: str) -> str:
    """Return ``suite`` if known, else raise a ``ValueError`` listing the known suites."""
    if suite not in LIBERO_SUITE_NAMES:
        raise ValueError(f"unknown suite {suite!r}; expected one of {list(SUITES)}")
    return suite


def suite_tasks(suite: str) -> tuple[TaskSpec, ...]:
    """All tasks of ``suite`` in LIBERO's default order."""
    return _table()[check_suite(suite)]


def get_task(suite: str, task_id: int) -> TaskSpec:
    """The task ``task_id`` of ``suite``; a clear ``ValueError`` when either is unknown."""
    tasks = suite_tasks(suite)
    return tasks[check_index("task_id", task_id, len(tasks), suite)]


def resolve_suites(suite: str) -> tuple[str, ...]:
    """A suite name, or ``"all"`` for the four evaluation suites (:data:`EVAL_SUITES`)."""
    return EVAL_SUITES if suite == "all" else (check_suite(suite),)


def select_tasks(suites: tuple[str, ...], task_ids=None) -> list[TaskSpec]:
    """Tasks ``task_ids`` (default: all) of every suite in ``suites``, suite by suite."""
    tasks = []
    for suite in suites:
        table = suite_tasks(suite)
        tasks += [
            table[check_index("task_id", i, len(table), suite)]
            for i in (task_ids if task_ids is not None else range(len(table)))
        ]
    return tasks


def all_tasks() -> tuple[TaskSpec, ...]:
    """Every task of every suite."""
    return tuple(t for suite in SUITES for t in suite_tasks(suite))


def check_index(what: str, value: object, size: int, where: str) -> int:
    """Return ``value`` as an int in ``[0, size)`` or raise a ``ValueError`` saying so."""
    try:
        index = operator.index(value)  # accepts int and numpy integers, rejects floats
    except TypeError:
        index = None
    if index is None or isinstance(value, bool) or not 0 <= index < size:
        raise ValueError(f"{what} must be an int in [0, {size}) for {where}, got {value!r}")
    return index


def build_table_from_libero() -> list[dict]:
    """Read every suite's tasks from the installed LIBERO package (no simulator needed)."""
    import numpy as np
    from libero.libero import benchmark, get_libero_path
    from libero.libero.envs.bddl_utils import get_problem_info

    rows = []
    for suite, libero_name in LIBERO_SUITE_NAMES.items():
        bench = benchmark.get_benchmark_dict()[libero_name]()
        for index in range(bench.n_tasks):
            task = bench.get_task(index)
            bddl = os.path.join(task.problem_folder, task.bddl_file)
            info = get_problem_info(os.path.join(get_libero_path("bddl_files"), bddl))
            init_states = np.asarray(bench.get_task_init_states(index))
            rows.append(
                asdict(
                    TaskSpec(
                        suite=suite,
                        index=index,
                        name=task.name,
                        language=task.language,
                        bddl_language=info["language_instruction"],
                        bddl_file=bddl,
                        init_states_file=os.path.join(task.problem_folder, task.init_states_file),
                        num_init_states=int(init_states.shape[0]),
                        max_episode_steps=SUITE_MAX_STEPS[suite],
                    )
                )
            )
    return rows


def main(argv: list[str] | None = None) -> None:
    """CLI: print the table, or regenerate ``data/tasks.json`` from LIBERO."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--regenerate", action="store_true", help="rewrite data/tasks.json")
    args = parser.parse_args(argv)
    if args.regenerate:
        rows = build_table_from_libero()
        write_json_atomic(TABLE_PATH, rows)
        print(f"wrote {len(rows)} tasks to {TABLE_PATH}")
        return
    for task in all_tasks():
        print(f"{task.suite:15s} {task.index:3d}  {task.language}")


if __name__ == "__main__":
    main()
