"""The code's shape: layers, no import circles, no reaches into other objects' private attributes, one atomic writer.

Read from the source with ``ast`` (nothing is imported), so these run in the fast tier.
"""

from __future__ import annotations

import ast
import io
from collections import defaultdict
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("mugil_envs", "agents", "benchmarks")
LAYERS = {"mugil_envs": 0, "agents": 1, "benchmarks": 2}
"""A package may import only packages of a lower or equal layer: benchmarks -> agents -> mugil_envs."""
THIRD_PARTY_WRAPPER = {"mugil_envs/sim/scene.py", "mugil_envs/sim/control.py", "mugil_envs/sim/mjv_arrays.py"}
"""The modules that touch robosuite's and LIBERO's private attributes, so that nothing else has to: the scene
(``sim.model._model``, ``_eval_predicate``, ``_check_grasp``, ``_get_observations``), the exact control loop,
which replays robosuite's step and so keeps its controller's, gripper's and observables' state, and the
mujoco#1808 guard, which wraps robosuite's ``_reset_internal`` (its geom-group write)."""
MAX_LINES = 500


def _sources(*roots: str) -> dict[str, Path]:
    """Module name -> file, for every ``.py`` under ``roots``."""
    out = {}
    for root in roots:
        for path in sorted((ROOT / root).rglob("*.py")):
            parts = path.relative_to(ROOT).with_suffix("").parts
            out[".".join(parts[:-1] if parts[-1] == "__init__" else parts)] = path
    return out


MODULES = _sources(*PACKAGES)


def _imports(module: str, path: Path) -> set[str]:
    """The project modules ``module`` imports anywhere in its file (function-level imports included)."""
    found = set()
    package = module if path.name == "__init__.py" else module.rpartition(".")[0]
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:  # relative: ``from .x import y`` inside ``package``
                parts = package.split(".")
                base = ".".join(parts[: len(parts) - node.level + 1] + ([base] if base else []))
            names = [f"{base}.{a.name}" if f"{base}.{a.name}" in MODULES else base for a in node.names]
        else:
            continue
        for name in names:
            while name and name not in MODULES:  # ``a.b.func`` -> module ``a.b``
                name = name.rpartition(".")[0]
            if name and name != module:
                found.add(name)
    return found


GRAPH = {module: _imports(module, path) for module, path in MODULES.items()}


def test_layers_import_only_downwards():
    wrong = [
        f"{m} imports {d}"
        for m, deps in GRAPH.items()
        for d in deps
        if LAYERS[d.split(".")[0]] > LAYERS[m.split(".")[0]]
    ]
    assert not wrong, wrong


def _cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """Strongly connected components with more than one module (Tarjan)."""
    index, low, stack, on, out, counter = {}, {}, [], set(), [], [0]

    def visit(v: str) -> None:
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on.add(v)
        for w in graph.get(v, ()):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while True:
                w = stack.pop()
                on.discard(w)
                component.append(w)
                if w == v:
                    break
            if len(component) > 1:
                out.append(sorted(component))

    for v in graph:
        if v not in index:
            visit(v)
    return out


def _parent_packages(module: str) -> set[str]:
    parts = module.split(".")
    return {".".join(parts[:k]) for k in range(1, len(parts))}


def test_no_import_circles():
    # a package's __init__ importing its own submodules is how packages re-export; a submodule
    # importing its parent package's __init__ re-exports is not a circle worth failing on
    graph = {m: {d for d in deps if d not in _parent_packages(m)} for m, deps in GRAPH.items()}
    assert not _cycles(graph), _cycles(graph)


def test_cycle_finder_finds_a_circle():
    assert _cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]


def _private_reaches(path: Path) -> list[str]:
    """``expr._name`` where ``expr`` is not ``self``/``cls``: reaching into another object's internals."""
    out = []
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Attribute) and node.attr.startswith("_") and not node.attr.startswith("__"):
            if isinstance(node.value, ast.Name) and node.value.id in ("self", "cls"):
                continue
            name = path.relative_to(ROOT) if path.is_relative_to(ROOT) else path
            out.append(f"{name}:{node.lineno}: {ast.unparse(node)}")
    return out


@pytest.mark.parametrize("root", [*PACKAGES, "tests"])
def test_no_private_reaches_across_objects(root):
    reaches = [
        r
        for path in sorted((ROOT / root).rglob("*.py"))
        if str(path.relative_to(ROOT)) not in THIRD_PARTY_WRAPPER
        for r in _private_reaches(path)
    ]
    assert not reaches, "\n".join(reaches)


def test_private_reach_finder_sees_one(tmp_path):
    probe = tmp_path / "probe_reach.py"
    probe.write_text("def f(env):\n    return env._scene.sim, self_like._x, self._own\n")
    assert len(_private_reaches(probe)) == 2


def _nodes_outside(owner: str, matches) -> list[str]:
    """``file:line`` of every AST node that ``matches`` in the package modules but ``owner``."""
    return [
        f"{path.relative_to(ROOT)}:{node.lineno}"
        for path in MODULES.values()
        if path.relative_to(ROOT).as_posix() != owner
        for node in ast.walk(ast.parse(path.read_text()))
        if matches(node)
    ]


def test_one_atomic_writer():
    """Only :mod:`mugil_envs.files` moves temporary files into place."""
    writers = _nodes_outside(
        "mugil_envs/files.py",
        lambda node: (
            isinstance(node, ast.Attribute)
            and node.attr in ("replace", "mkstemp", "rename")
            and isinstance(node.value, ast.Name)
            and node.value.id in ("os", "tempfile")
        ),
    )
    assert not writers, writers


def test_one_progress_bar():
    """Only :mod:`mugil_envs.progress` builds tqdm bars, so every long loop suits a log file too."""
    users = _nodes_outside(
        "mugil_envs/progress.py",
        lambda node: (
            isinstance(node, ast.ImportFrom | ast.Import)
            and any(a.name.split(".")[0] == "tqdm" for a in node.names)
            or getattr(node, "module", None) == "tqdm"
        ),
    )
    assert not users, users


def test_a_bar_in_a_log_file_updates_every_half_minute():
    from mugil_envs.progress import LOG_INTERVAL, progress_bar

    with progress_bar(total=3) as bar:  # pytest captures stderr: not a terminal
        assert bar.mininterval == LOG_INTERVAL
        bar.update(3)
    # a postfix on every step (as the runner and training set one) redraws no more often than the bar
    log = io.StringIO()
    with progress_bar(total=500, file=log, desc="evaluate") as bar:
        for i in range(500):
            bar.set_postfix(success=str(i % 2 == 0))
            bar.update(1)
    assert 1 <= log.getvalue().count("evaluate:") <= 3, log.getvalue()[:500]


def test_package_files_stay_short():
    long = {str(p.relative_to(ROOT)): n for p in MODULES.values() if (n := len(p.read_text().splitlines())) > MAX_LINES}
    assert not long, f"files over {MAX_LINES} lines: {long}"


def test_the_layer_map_covers_every_package():
    assert set(LAYERS) == set(PACKAGES) and all(m.split(".")[0] in LAYERS for m in GRAPH)
    assert any(GRAPH.values()), "the import scan found no imports at all"
    deps = defaultdict(set)
    for m, ds in GRAPH.items():
        deps[m.split(".")[0]] |= {d.split(".")[0] for d in ds}
    assert "mugil_envs" in deps["agents"] and "agents" in deps["benchmarks"], dict(deps)


def test_the_generic_tooling_does_not_import_the_study():
    """The paper's study plugs into the leaderboard as a section; nothing outside ``benchmarks/study/`` imports it."""
    users = [
        m
        for m, deps in GRAPH.items()
        if not m.startswith("benchmarks.study")
        and any(d == "benchmarks.study" or d.startswith("benchmarks.study.") for d in deps)
    ]
    assert not users, users
