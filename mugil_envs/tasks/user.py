"""Task suites from folders outside LIBERO's package: a researcher's own tasks, found through ``$MUGIL_TASKS``.

``MUGIL_TASKS`` lists task roots (separated by ``os.pathsep``, like ``PATH``). Every folder of a root
that holds a ``suite.json`` is a suite named after the folder, registered as ``MuGIL/<folder>`` beside
LIBERO's, with no installed package edited::

    $MUGIL_TASKS/My-Object/
        suite.json                         {"max_episode_steps": 280, "tasks": [{"name": ..., ...}]}
        <name>.bddl                        the task's BDDL (LIBERO's problem classes and objects)
        <name>.pruned_init.npz             its fixed init states (LIBERO-PRO's npz layout)

``suite.json``'s ``tasks`` list is the task order: task ``k`` is its ``k``-th entry, and entries are only
ever appended, so a task's id, and with it every seed derived from ``(suite, task id)``, never moves.
Each entry holds ``name`` (the BDDL's file stem), ``language`` (the coarse instruction: the BDDL's
``:language``, as written) and ``num_init_states``. ``python -m mugil_envs.tasks.add`` writes all of it
(:mod:`mugil_envs.tasks.add`); this module only reads it, without importing LIBERO or MuJoCo, so
registration stays cheap.

A suite's name must not be one of LIBERO's or LIBERO-PRO's, nor start with ``LIBERO-`` (that prefix
names LIBERO's suites and their variants).
"""

from __future__ import annotations

import json
import os
import re
from pathlib import Path

__all__ = [
    "INIT_SUFFIX",
    "SUITE_FILE",
    "TASKS_ENV",
    "check_suite_name",
    "read_suite",
    "suite_folders",
    "task_roots",
]

TASKS_ENV = "MUGIL_TASKS"
"""The environment variable listing task roots (``os.pathsep``-separated)."""
SUITE_FILE = "suite.json"
INIT_SUFFIX = ".pruned_init"
"""A task's init-state file is ``<name>.pruned_init.npz``, LIBERO-PRO's name for LIBERO's ``.pruned_init``."""
_NAME = re.compile(r"^[A-Za-z][A-Za-z0-9_.-]*$")
_ENTRY_KEYS = {"name": str, "language": str, "num_init_states": int}


def task_roots() -> tuple[Path, ...]:
    """The roots ``$MUGIL_TASKS`` lists, in order (empty entries skipped)."""
    return tuple(Path(p).expanduser() for p in os.environ.get(TASKS_ENV, "").split(os.pathsep) if p)


def check_suite_name(name: str, taken: tuple[str, ...] = ()) -> str:
    """Return ``name`` if it can name a user suite, else raise a ``ValueError`` saying why."""
    if not _NAME.match(name):
        raise ValueError(
            f"a suite name is a letter followed by letters, digits, '_', '.' or '-' (it is an env id and a folder), "
            f"got {name!r}"
        )
    if name in taken:
        raise ValueError(f"suite {name!r} is already registered; pick another name")
    if name.startswith("LIBERO-"):
        raise ValueError(f"'LIBERO-' names LIBERO's suites and their variants; name your suite otherwise, got {name!r}")
    return name


def suite_folders() -> dict[str, Path]:
    """Every user suite's folder by suite name, the first root winning when two roots hold the same name."""
    folders: dict[str, Path] = {}
    for root in task_roots():
        if not root.is_dir():
            raise NotADirectoryError(f"{TASKS_ENV} names {root}, which is not a folder")
        for folder in sorted(root.iterdir()):
            if (folder / SUITE_FILE).is_file():
                folders.setdefault(folder.name, folder)
    return folders


def read_suite(folder: Path) -> tuple[int, list[dict]]:
    """A suite folder's step limit and its tasks' ``TaskSpec`` fields (without ``max_episode_steps``), in order.

    Raises:
        ValueError: ``suite.json`` is not what :mod:`mugil_envs.tasks.add` writes, naming the file and the field.
    """
    path = folder / SUITE_FILE
    try:
        data = json.loads(path.read_text())
    except json.JSONDecodeError as error:
        raise ValueError(f"{path} is not JSON: {error}") from error
    steps = data.get("max_episode_steps") if isinstance(data, dict) else None
    if not isinstance(steps, int) or isinstance(steps, bool) or steps <= 0:
        raise ValueError(f"{path}: expected a positive int 'max_episode_steps', got {steps!r}")
    tasks = data.get("tasks")
    if not isinstance(tasks, list):
        raise ValueError(f"{path}: expected a list 'tasks', got {tasks!r}")
    rows = []
    for index, entry in enumerate(tasks):
        for key, kind in _ENTRY_KEYS.items():
            value = entry.get(key) if isinstance(entry, dict) else None
            if not isinstance(value, kind) or isinstance(value, bool):
                raise ValueError(f"{path}: task {index} needs a {kind.__name__} {key!r}, got {value!r}")
        if entry["num_init_states"] < 0:
            raise ValueError(f"{path}: task {index} has num_init_states {entry['num_init_states']} < 0")
        rows.append(
            {
                "suite": folder.name,
                "index": index,
                "name": entry["name"],
                "language": entry["language"],
                "bddl_language": entry["language"],
                "bddl_file": f"{folder.name}/{entry['name']}.bddl",
                "init_states_file": f"{folder.name}/{entry['name']}{INIT_SUFFIX}",
                "num_init_states": entry["num_init_states"],
            }
        )
    return steps, rows
