"""Task semantics: what a task is, what its stages are, and when each holds.

* :mod:`~mugil_envs.tasks.suites`: the frozen task table (ids, names, languages, files).
* :mod:`~mugil_envs.tasks.bddl`: a task's BDDL problem (objects, ``:init``, ``:goal``).
* :mod:`~mugil_envs.tasks.stages`: BDDL goal -> ordered subtask stages (templates and rules).
* :mod:`~mugil_envs.tasks.instructions`: fine, both and non-semantic instructions per stage.
* :mod:`~mugil_envs.tasks.tracker`: the stage predicates on the live simulator.
* :mod:`~mugil_envs.tasks.premises`: whether a task's ``:init`` atoms hold after settling.
* :mod:`~mugil_envs.tasks.export`: ``python -m mugil_envs.tasks``, the stage plans as Markdown/JSON.
"""
