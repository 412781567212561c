"""Decimated copies of visual meshes for ``render_quality="fast"``, cached on disk.

A mesh is read from its source file (``.obj``/``.stl`` through trimesh, MuJoCo's binary
``.msh`` directly), welded on (position, texture coordinate) so that triangle soups can be
simplified, reduced by quadric edge collapse (fast-simplification) to at most ``max_faces``
faces, and written as ``.msh`` with texture coordinates carried over (each kept vertex takes
that of the nearest original vertex that collapsed into it). Normals are left to MuJoCo:
carrying the source normals through the collapse measured worse on LIBERO-10 task 3.

Cache files are keyed by the SHA-256 of the source file, the face budget and
:data:`ALGORITHM_VERSION`; they are written atomically, so concurrent workers are safe.
"""

from __future__ import annotations

import functools
import hashlib
import os
import struct
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from mugil_envs.files import atomic_write

__all__ = [
    "ALGORITHM_VERSION",
    "Mesh",
    "cache_dir",
    "decimate",
    "decimated_file",
    "file_digest",
    "read_mesh",
    "write_msh",
]

ALGORITHM_VERSION = 1
"""Bump when the decimation changes: old cache entries are then ignored."""


@dataclass
class Mesh:
    """A triangle mesh: vertices float32 (V, 3), faces int32 (F, 3), texcoords float32 (V, 2) or None.

    Texture coordinates follow MuJoCo's internal convention (``.msh`` files; OBJ's v is flipped).
    """

    vertices: np.ndarray
    faces: np.ndarray
    texcoords: np.ndarray | None = None


def file_digest(path: str | os.PathLike) -> str:
    """The first 32 hex digits of the SHA-256 of a mesh file (computed once per file version in a process)."""
    stat = Path(path).stat()
    return _digest(str(Path(path).resolve()), stat.st_mtime_ns, stat.st_size)


@functools.lru_cache(maxsize=4096)
def _digest(path: str, mtime_ns: int, size: int) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()[:32]


def cache_dir() -> Path:
    """``<cache root>/meshes`` (:func:`mugil_envs.files.cache_root`)."""
    from mugil_envs.files import cache_root

    return cache_root() / "meshes"


def read_mesh(path: str | os.PathLike) -> Mesh:
    """Read an ``.obj``, ``.stl`` or MuJoCo ``.msh`` file."""
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix == ".msh":
        return _read_msh(path)
    if suffix not in (".obj", ".stl"):
        raise ValueError(f"{path}: expected a .obj, .stl or .msh mesh, got {suffix or 'no extension'}")
    import trimesh

    mesh = trimesh.load(path, force="mesh", process=False)
    uv = getattr(mesh.visual, "uv", None)
    texcoords = None
    if uv is not None and len(uv) == len(mesh.vertices):
        texcoords = np.column_stack([uv[:, 0], 1.0 - uv[:, 1]]).astype(np.float32)
    return Mesh(np.asarray(mesh.vertices, np.float32), np.asarray(mesh.faces, np.int32), texcoords)


def write_msh(mesh: Mesh, path: str | os.PathLike) -> None:
    """Write ``mesh`` as MuJoCo's binary ``.msh`` (without normals: MuJoCo computes them)."""
    texcoords = mesh.texcoords if mesh.texcoords is not None else np.zeros((0, 2), np.float32)
    with open(path, "wb") as f:
        f.write(struct.pack("4i", len(mesh.vertices), 0, len(texcoords), len(mesh.faces)))
        for array, dtype in ((mesh.vertices, np.float32), (texcoords, np.float32), (mesh.faces, np.int32)):
            f.write(np.ascontiguousarray(array, dtype).tobytes())


def decimate(mesh: Mesh, max_faces: int, min_fraction: float = 0.0) -> Mesh:
    """``mesh`` reduced to ``max(max_faces, min_fraction * faces)`` faces (unchanged if it has no more)."""
    if max_faces < 4:
        raise ValueError(f"max_faces must be at least 4, got {max_faces}")
    if not 0.0 <= min_fraction <= 1.0:
        raise ValueError(f"min_fraction must be in [0, 1], got {min_fraction}")
    mesh = _weld(mesh)
    max_faces = max(max_faces, int(min_fraction * len(mesh.faces)))
    if len(mesh.faces) <= max_faces:
        return mesh
    import fast_simplification

    *_, collapses = fast_simplification.simplify(
        mesh.vertices, mesh.faces, target_count=max_faces, return_collapses=True
    )
    vertices, faces, mapping = fast_simplification.replay_simplification(mesh.vertices, mesh.faces, collapses)
    texcoords = None
    if mesh.texcoords is not None:  # from the nearest original vertex that collapsed into each new one
        kept = np.flatnonzero(mapping >= 0)
        distance = np.linalg.norm(mesh.vertices[kept] - vertices[mapping[kept]], axis=1)
        nearest = kept[np.lexsort((-distance, mapping[kept]))]  # per new vertex, the nearest comes last
        texcoords = np.zeros((len(vertices), 2), np.float32)
        texcoords[mapping[nearest]] = mesh.texcoords[nearest]
    return Mesh(np.asarray(vertices, np.float32), np.asarray(faces, np.int32), texcoords)


def decimated_file(
    source: str | os.PathLike, max_faces: int, min_fraction: float = 0.0, texcoords: bool = True
) -> Path:
    """Path of the cached decimated ``.msh`` of ``source`` (see :func:`decimate`), made on first use.

    ``texcoords=False`` drops texture coordinates first (for untextured materials): without
    their seams the mesh welds fully and simplifies far better.
    """
    source = Path(source)
    digest = file_digest(source)
    target = cache_dir() / f"{digest}-f{max_faces}-r{min_fraction:g}-t{int(texcoords)}-v{ALGORITHM_VERSION}.msh"
    if target.exists():
        return target
    target.parent.mkdir(parents=True, exist_ok=True)
    mesh = read_mesh(source)
    if not texcoords:
        mesh.texcoords = None
    mesh = decimate(mesh, max_faces, min_fraction)
    with atomic_write(target) as tmp:  # readers never see a partial file
        write_msh(mesh, tmp)
    return target


def _read_msh(path: Path) -> Mesh:
    data = path.read_bytes()
    if len(data) < 16:
        raise ValueError(f"{path}: a .msh file starts with 4 int32 counts; the file has {len(data)} bytes")
    nv, nn, nt, nf = struct.unpack("4i", data[:16])
    expected = 16 + 4 * (3 * nv + 3 * nn + 2 * nt + 3 * nf)
    if len(data) != expected:
        raise ValueError(f"{path}: counts ({nv}, {nn}, {nt}, {nf}) need {expected} bytes, the file has {len(data)}")
    offset = 16

    def take(count: int, width: int, dtype) -> np.ndarray:
        nonlocal offset
        array = np.frombuffer(data, dtype, count * width, offset).reshape(count, width)
        offset += 4 * count * width
        return array

    if nt not in (0, nv):
        raise ValueError(f"{path}: expected 0 or {nv} (one per vertex) texture coordinates, got {nt}")
    vertices = take(nv, 3, np.float32).copy()
    take(nn, 3, np.float32)  # normals: MuJoCo recomputes them for the decimated mesh
    texcoords = take(nt, 2, np.float32).copy() if nt else None
    faces = take(nf, 3, np.int32).copy()
    return Mesh(vertices, faces, texcoords)


def _weld(mesh: Mesh) -> Mesh:
    """Merge vertices that share position and texture coordinate; drop degenerate faces."""
    keys = mesh.vertices if mesh.texcoords is None else np.hstack([mesh.vertices, mesh.texcoords])
    _, first, inverse = np.unique(np.round(keys, 5), axis=0, return_index=True, return_inverse=True)
    faces = inverse.reshape(-1)[mesh.faces]
    faces = faces[(faces[:, 0] != faces[:, 1]) & (faces[:, 1] != faces[:, 2]) & (faces[:, 0] != faces[:, 2])]
    texcoords = None if mesh.texcoords is None else mesh.texcoords[first]
    return Mesh(mesh.vertices[first], faces.astype(np.int32), texcoords)
