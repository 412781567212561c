"""The resumable record of a run: an append-only JSONL journal of finished episodes."""

from __future__ import annotations

import fcntl
import json
import os
from pathlib import Path
from typing import Any

from benchmarks.results import (
    EpisodeRecord,
    ResultFileError,
)

__all__ = ["EpisodeJournal"]


class EpisodeJournal:
    """Append-only JSONL of finished episodes: a header line, then one record per line.

    Each append is flushed and fsynced. On open, a truncated last line (a kill mid-write) is cut
    off; a malformed line elsewhere, or a header of another run, is a :class:`ResultFileError`.
    An exclusive lock refuses a second process on the same run.
    """

    def __init__(self, path: str | os.PathLike, header: dict[str, Any]):
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._file = open(self.path, "a+b")  # noqa: SIM115 - held open for appends, closed in close()
        try:
            fcntl.flock(self._file.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError as e:
            self._file.close()
            raise RuntimeError(f"another evaluation of this run holds {self.path}; wait for it or stop it") from e
        self.header, self.records = self._load(header)

    def _load(self, header: dict[str, Any]) -> tuple[dict[str, Any], dict[tuple[str, int, int], EpisodeRecord]]:
        self._file.seek(0)
        lines = self._file.read().split(b"\n")
        good = 0  # byte offset after the last complete, valid line
        parsed: list[Any] = []
        for i, line in enumerate(lines):
            last = i == len(lines) - 1  # text after the final newline: empty, or a torn write
            try:
                value = json.loads(line) if line else None
            except json.JSONDecodeError as e:
                if last:
                    break
                raise ResultFileError(f"{self.path}: line {i + 1} is not valid JSON ({e})") from e
            if last:
                break
            parsed.append(value)
            good += len(line) + 1
        self._file.truncate(good)
        if not parsed:
            self._write(header)
            return header, {}
        stored = parsed[0]
        if not isinstance(stored, dict) or stored.get("identity") != header["identity"]:
            raise ResultFileError(
                f"{self.path}: journal of another run (identity {stored!r}); expected {header['identity']}"
            )
        records: dict[tuple[str, int, int], EpisodeRecord] = {}
        for i, value in enumerate(parsed[1:], start=2):
            record = EpisodeRecord.from_dict(value, f"{self.path}: line {i}")
            records.setdefault(record.key, record)
        return stored, records

    def _write(self, data: dict[str, Any]) -> None:
        self._file.seek(0, os.SEEK_END)
        self._file.write(json.dumps(data).encode() + b"\n")
        self._file.flush()
        os.fsync(self._file.fileno())

    def append(self, record: EpisodeRecord) -> None:
        """Durably add a finished episode (ignored if its key is already there)."""
        if record.key not in self.records:
            self._write(record.to_dict())
            self.records[record.key] = record

    def close(self, remove: bool = False) -> None:
        """Release the lock; ``remove`` deletes the file (its records are in the final JSON)."""
        if remove:
            self.path.unlink(missing_ok=True)
        self._file.close()
