"""User task suites (``$MUGIL_TASKS``): discovery, validation, stable seeds, and docs/adding-a-task.md's example.

Each test reads the table in a fresh interpreter, because the table is read once per process, when
``mugil_envs`` is imported, as a user's shell would.
"""

import json
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from mugil_envs.tasks.suites import ROBUSTNESS_SUITES, SUITES

REPO = Path(__file__).resolve().parents[2]
EXAMPLE = (
    REPO / "docs" / "examples" / "pick_up_the_alphabet_soup_and_the_cream_cheese_and_place_them_in_the_basket.bddl"
)


def _python(code: str, tasks: Path | str, **extra) -> subprocess.CompletedProcess:
    env = {**os.environ, "MUGIL_TASKS": str(tasks), **extra}
    return subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, cwd=REPO)


def _suite(root: Path, name: str, tasks: list[dict], steps: int = 123) -> Path:
    folder = root / name
    folder.mkdir(parents=True)
    (folder / "suite.json").write_text(json.dumps({"max_episode_steps": steps, "tasks": tasks}))
    return folder


def _task(name: str, language: str = "do it", n: int = 0) -> dict:
    return {"name": name, "language": language, "num_init_states": n}


def test_a_user_suite_is_registered_with_its_tasks_and_step_limit(tmp_path):
    _suite(tmp_path, "My-Kitchen", [_task("first", "open it"), _task("second", "close it", 3)])
    code = (
        "import gymnasium, mugil_envs\n"
        "from mugil_envs.tasks.suites import ALL_SUITES, USER_SUITES, suite_tasks, base_suite\n"
        "spec = gymnasium.spec('MuGIL/My-Kitchen')\n"
        "tasks = suite_tasks('My-Kitchen')\n"
        "print(USER_SUITES, ALL_SUITES[-1], spec.max_episode_steps, spec.kwargs, base_suite('My-Kitchen'))\n"
        "print([(t.index, t.name, t.language, t.num_init_states, t.max_episode_steps) for t in tasks])\n"
        "print(tasks[1].bddl_file, tasks[1].init_states_file)\n"
    )
    out = _python(code, tmp_path)
    assert out.returncode == 0, out.stderr
    lines = out.stdout.splitlines()
    assert lines[0] == "('My-Kitchen',) My-Kitchen 123 {'suite': 'My-Kitchen'} My-Kitchen"
    assert lines[1] == "[(0, 'first', 'open it', 0, 123), (1, 'second', 'close it', 3, 123)]"
    assert lines[2] == "My-Kitchen/second.bddl My-Kitchen/second.pruned_init"


def test_without_mugil_tasks_nothing_is_added(tmp_path):
    out = _python(
        "from mugil_envs.tasks.suites import USER_SUITES, ALL_SUITES; print(USER_SUITES, len(ALL_SUITES))", ""
    )
    assert out.returncode == 0, out.stderr
    assert out.stdout.split() == ["()", str(len(SUITES + ROBUSTNESS_SUITES))]


def test_a_missing_task_file_names_the_command_that_writes_it(tmp_path):
    _suite(tmp_path, "Mine", [_task("lost")])
    out = _python(
        "from mugil_envs.tasks.suites import get_task, task_file\ntask_file(get_task('Mine', 0), 'bddl')", tmp_path
    )
    assert "Mine/lost.bddl" in out.stderr and "python -m mugil_envs.tasks.add" in out.stderr


@pytest.mark.parametrize(
    ("name", "suite_json", "error"),
    [
        ("LIBERO-Goal", {"max_episode_steps": 10, "tasks": []}, "already registered"),
        ("LIBERO-Mine", {"max_episode_steps": 10, "tasks": []}, "'LIBERO-' names LIBERO's suites"),
        ("Mine", {"max_episode_steps": 0, "tasks": []}, "expected a positive int 'max_episode_steps', got 0"),
        ("Mine", {"max_episode_steps": 10, "tasks": {}}, "expected a list 'tasks'"),
        ("Mine", {"max_episode_steps": 10, "tasks": [{"name": "x", "language": "y"}]}, "task 0 needs a int"),
    ],
)
def test_a_malformed_suite_folder_is_refused_saying_what_is_wrong(tmp_path, name, suite_json, error):
    folder = tmp_path / name
    folder.mkdir()
    (folder / "suite.json").write_text(json.dumps(suite_json))
    out = _python("import mugil_envs", tmp_path)
    assert out.returncode != 0 and error in out.stderr, out.stderr


def test_mugil_tasks_naming_no_folder_is_an_error(tmp_path):
    out = _python("import mugil_envs", tmp_path / "absent")
    assert out.returncode != 0 and "MUGIL_TASKS names" in out.stderr and "not a folder" in out.stderr


def test_adding_a_suite_moves_no_other_suites_seeds(tmp_path):
    """Episode and demo seeds of every registered suite are the same with and without a user suite."""
    code = (
        "from mugil_envs.tasks.suites import ALL_SUITES, suite_number, suite_tasks\n"
        "from mugil_envs.demos.generate import demo_seed\n"
        "from benchmarks.evaluate.spec import episode_seed\n"
        "for s in ALL_SUITES:\n"
        "    t = suite_tasks(s)[-1] if suite_tasks(s) else None\n"
        "    print(s, suite_number(s), episode_seed(0, s, 0, 3), demo_seed(t, 2) if t else '-')\n"
    )
    before = _python(code, "")
    _suite(tmp_path, "Aaa-First", [_task("a")])  # sorts before every LIBERO suite
    _suite(tmp_path, "Zzz-Last", [_task("z")])
    after = _python(code, tmp_path)
    assert before.returncode == 0 and after.returncode == 0, before.stderr + after.stderr
    old, new = before.stdout.splitlines(), after.stdout.splitlines()
    assert new[: len(old)] == old  # LIBERO's and LIBERO-PRO's suites: the same numbers and seeds
    added = {line.split()[0]: int(line.split()[1]) for line in new[len(old) :]}
    assert set(added) == {"Aaa-First", "Zzz-Last"}
    assert all(n >= 2**32 for n in added.values())  # never a frozen number


def test_add_refuses_bad_input_in_one_line(tmp_path):
    bad = tmp_path / "broken.bddl"
    bad.write_text("(define (problem X) (:domain robosuite) (:language do it))")
    cases = [
        (["--suite", "LIBERO-Goal", "--bddl", str(EXAMPLE)], "already registered"),
        (["--suite", "Mine", "--bddl", str(tmp_path / "nope.bddl")], "no such file"),
        (["--suite", "Mine", "--bddl", str(bad)], "has no :goal, :init section"),
        (["--suite", "Mine", "--bddl", str(EXAMPLE), "--init-states", "-1"], "--init-states must be >= 0"),
    ]
    for argv, message in cases:
        out = subprocess.run(
            [sys.executable, "-m", "mugil_envs.tasks.add", "--root", str(tmp_path / "root"), *argv],
            capture_output=True,
            text=True,
            cwd=REPO,
        )
        assert out.returncode == 2 and message in out.stderr and "Traceback" not in out.stderr, (argv, out.stderr)
        errors = [ln for ln in out.stderr.splitlines() if not ln.startswith(("usage:", " "))]  # argparse's usage
        assert errors == [out.stderr.strip().splitlines()[-1]] and errors[0].startswith(
            "python -m mugil_envs.tasks.add: error: "
        )
    assert not (tmp_path / "root" / "Mine").exists()  # nothing written for a refused task


def test_add_without_a_root_says_how_to_name_one(tmp_path):
    env = {k: v for k, v in os.environ.items() if k != "MUGIL_TASKS"}
    out = subprocess.run(
        [sys.executable, "-m", "mugil_envs.tasks.add", "--suite", "Mine", "--bddl", str(EXAMPLE)],
        capture_output=True,
        text=True,
        cwd=REPO,
        env=env,
    )
    assert out.returncode == 2 and "set MUGIL_TASKS" in out.stderr and "--root" in out.stderr


def _worked_example() -> str:
    """The first bash block of the page's worked example."""
    page = (REPO / "docs" / "adding-a-task.md").read_text()
    section = page[page.index("## A worked example") :]
    return re.search(r"```bash\n(.*?)```", section, re.S).group(1)


SCALED = {
    "--init-states 50": "--init-states 2",
    "--rollouts 10": "--rollouts 1",
    "--demos-per-task 20": "--demos-per-task 1",
    "--rollouts 2": "--rollouts 1",
    "--workers 2": "--workers 1",
}
"""What the test scales down in the page's commands (and nothing else): counts, not steps."""


@pytest.mark.sim
def test_the_worked_example_runs_as_the_page_writes_it(tmp_path):
    """docs/adding-a-task.md's commands, run in order on a fresh task root, with fewer init states and episodes."""
    from mugil_envs.files import cache_root

    script = _worked_example()
    for long, short in SCALED.items():
        assert long in script, f"the page no longer has {long!r}: update SCALED"
        script = script.replace(long, short)
    (tmp_path / "docs").symlink_to(REPO / "docs")  # the page's paths are relative to a checkout
    env = {
        **os.environ,
        "HOME": str(tmp_path),  # the page's ~/mugil-tasks
        "MUGIL_CACHE": str(cache_root()),  # keep the real caches (meshes, text embeddings)
        "PATH": f"{Path(sys.executable).parent}{os.pathsep}{os.environ['PATH']}",
    }
    env.pop("MUGIL_TASKS", None)
    out = subprocess.run(
        ["bash", "-euo", "pipefail", "-c", script], env=env, cwd=tmp_path, capture_output=True, text=True
    )
    assert out.returncode == 0, out.stdout[-3000:] + out.stderr[-3000:]

    suite = json.loads((tmp_path / "mugil-tasks" / "My-Object" / "suite.json").read_text())
    assert [t["num_init_states"] for t in suite["tasks"]] == [2]
    assert "stage 7: place_in cream_cheese_1" in out.stdout  # the add command prints the 8 stages
    assert "| My-Object | 0 |" in out.stdout  # the stage export's and the runs' tables
    results = sorted((tmp_path / "runs" / "results").glob("*.json"))
    assert {p.name.split("-")[0] for p in results} == {"scripted", "mugil"}
    for path in results:
        episodes = json.loads(path.read_text())["episodes"]
        assert [(e["suite"], e["num_stages"]) for e in episodes] == [("My-Object", 8)]
    demos = list((tmp_path / "runs" / "my-object-demos" / "My-Object").glob("*_demo.hdf5"))
    assert [d.name for d in demos] == [EXAMPLE.stem + "_demo.hdf5"]
    assert (tmp_path / "runs" / "leaderboard" / "My-Object.md").is_file()
    shutil.rmtree(tmp_path / "runs")
