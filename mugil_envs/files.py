"""Files: atomic writes, content digests, portable names and the cache root.

Atomic writes: a reader sees the old file or the new one, never a partial one.

Every file the project writes that a later run reads (demo files and their parts, annotated copies,
checkpoints, result files, mesh and embedding caches, the task table) goes through :func:`atomic_write`:
a temporary file in the target's folder, flushed to disk, given the usual permissions (``0666`` less
the umask: ``mkstemp`` makes ``0600``), then moved over the target with ``os.replace``. A write that
fails or is killed leaves at most a hidden ``.<name>.*.tmp`` file beside the target, which no
reader looks at.

:func:`file_sha256` names a file by its content, :func:`portable_path` and :func:`portable_text`
name files as a record may on any machine, and :func:`cache_root` is where derived files are kept.
"""

from __future__ import annotations

import json
import os
import re
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

__all__ = [
    "atomic_write",
    "cache_root",
    "file_sha256",
    "portable_path",
    "portable_text",
    "write_bytes_atomic",
    "write_json_atomic",
    "write_text_atomic",
]


@contextmanager
def atomic_write(path: str | os.PathLike, suffix: str = ".tmp") -> Iterator[Path]:
    """Yield a temporary path beside ``path``; when the block ends cleanly, it becomes ``path``.

    Write the file with anything that takes a path (``h5py.File``, ``torch.save``, ``np.savez`` with a
    ``suffix`` ending in ``.npz``). On an exception the temporary file is removed and ``path`` is
    untouched. The parent folder is created.

    Example::

        with atomic_write(out / "task_demo.hdf5") as tmp, h5py.File(tmp, "w") as f:
            f["data"] = ...
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, name = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=suffix)
    os.close(fd)
    tmp = Path(name)
    try:
        yield tmp
        with open(tmp, "rb+") as f:  # the writer may have closed it without an fsync
            os.fsync(f.fileno())
        os.chmod(tmp, 0o666 & ~_umask())
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def write_bytes_atomic(path: str | os.PathLike, data: bytes) -> Path:
    """Write ``data`` to ``path`` atomically; returns ``path``."""
    with atomic_write(path) as tmp:
        tmp.write_bytes(data)
    return Path(path)


def write_text_atomic(path: str | os.PathLike, text: str) -> Path:
    """Write ``text`` (UTF-8) to ``path`` atomically; returns ``path``."""
    return write_bytes_atomic(path, text.encode())


def write_json_atomic(path: str | os.PathLike, data: Any) -> Path:
    """Write ``data`` as indented JSON (with a final newline) to ``path`` atomically; returns ``path``."""
    return write_text_atomic(path, json.dumps(data, indent=1) + "\n")


def cache_root() -> Path:
    """The project's cache of derived files (meshes, text embeddings); never inside a checkout.

    ``$MUGIL_CACHE``, else ``$XDG_CACHE_HOME/mugil_bench``, else ``~/.cache/mugil_bench``.
    """
    root = os.environ.get("MUGIL_CACHE") or os.path.join(
        os.environ.get("XDG_CACHE_HOME") or os.path.expanduser("~/.cache"), "mugil_bench"
    )
    return Path(root)


def file_sha256(path: str | os.PathLike) -> str:
    """The sha256 hex digest of a file's bytes, read in 1 MiB blocks."""
    import hashlib

    digest = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def portable_path(path: str | os.PathLike) -> str:
    """``path`` as a record names it on any machine; never absolute.

    Relative to the working folder when inside it, else its folder's name and its own
    (``LIBERO-Object-mdt-s0/checkpoint.pt``).
    """
    path = Path(path).absolute()
    try:
        return path.relative_to(Path.cwd()).as_posix()
    except ValueError:
        return f"{path.parent.name}/{path.name}" if path.parent.name else path.name


_ABSOLUTE = re.compile(r"(?<![\w.:/~-])/(?:[\w.+-]+/)+[\w.+-]+")


def portable_text(text: str) -> str:
    """``text`` with every absolute path of two or more parts made :func:`portable_path` (URLs are left alone)."""
    return _ABSOLUTE.sub(lambda m: portable_path(m.group(0)), text)


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask
