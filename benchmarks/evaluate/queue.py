"""Which episode a free worker runs next: one of its own task's, so that it keeps the scene it has built.

A worker's env builds a task's scene (the MuJoCo model, from LIBERO's XML) the first time it runs one of
the task's episodes: 0.5–3 s, as much as 100–600 env steps. Handing out episodes in order, as a shared
queue does, makes every worker build every task it meets: with 4 workers on 10 tasks of 20 rollouts,
about 40 builds. :class:`TaskAffineQueue` gives a worker its own task's next episode while any remain;
else the first episode of a task no worker holds; else of the task with the most left (where builds
are then shared). That is about ``tasks + workers`` builds, and the episodes and seeds are the same:
only the order in which they run changes.
"""

from __future__ import annotations

from collections import deque

from benchmarks.evaluate.spec import EpisodeSpec

__all__ = ["TaskAffineQueue"]


class TaskAffineQueue:
    """Episodes grouped by ``(suite, task_id)`` in their given order; :meth:`take` hands them out."""

    def __init__(self, episodes: list[EpisodeSpec]):
        self._groups: dict[tuple[str, int], deque[EpisodeSpec]] = {}
        for episode in episodes:
            self._groups.setdefault((episode.suite, episode.task_id), deque()).append(episode)
        self._holders: dict[tuple[str, int], int] = dict.fromkeys(self._groups, 0)

    def __len__(self) -> int:
        return sum(len(group) for group in self._groups.values())

    def take(self, after: EpisodeSpec | None = None) -> EpisodeSpec | None:
        """The next episode for a worker whose last episode was ``after`` (``None``: a new worker; none left)."""
        mine = None if after is None else (after.suite, after.task_id)
        if mine is not None:
            self._holders[mine] -= 1
        if mine is None or not self._groups.get(mine):
            left = [key for key, group in self._groups.items() if group]
            if not left:
                return None
            # a task nobody holds first (no shared build), then the one with the most left; ties: the given order
            mine = min(left, key=lambda key: (self._holders[key] > 0, -len(self._groups[key])))
        self._holders[mine] += 1
        return self._groups[mine].popleft()
