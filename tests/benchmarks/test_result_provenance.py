"""What a result file records of the tree that ran it (a real git repository in a temp folder)."""

import subprocess

from benchmarks.results import capture_git


def _git(repo, *args):
    subprocess.run(["git", *args], cwd=repo, check=True, capture_output=True)


def test_dirty_means_a_tracked_source_file_changed_not_a_leaderboard_output(tmp_path):
    (tmp_path / "leaderboard" / "results").mkdir(parents=True)
    (tmp_path / "pkg.py").write_text("x = 1\n")
    (tmp_path / "leaderboard" / "results" / "run.json").write_text("{}\n")
    _git(tmp_path, "init", "-q")
    _git(tmp_path, "add", ".")
    _git(tmp_path, "-c", "user.name=t", "-c", "user.email=t@t", "commit", "-q", "-m", "init")
    head = subprocess.run(["git", "rev-parse", "HEAD"], cwd=tmp_path, capture_output=True, text=True).stdout.strip()
    assert capture_git(tmp_path) == {"commit": head, "dirty": False}

    # A result rerun in place: its old file removed, then rewritten.
    (tmp_path / "leaderboard" / "results" / "run.json").unlink()
    assert capture_git(tmp_path)["dirty"] is False
    (tmp_path / "leaderboard" / "results" / "run.json").write_text('{"new": 1}\n')
    (tmp_path / "untracked.py").write_text("y = 2\n")
    assert capture_git(tmp_path)["dirty"] is False

    (tmp_path / "pkg.py").write_text("x = 2\n")
    assert capture_git(tmp_path) == {"commit": head, "dirty": True}


def test_outside_a_git_tree_the_commit_is_unknown(tmp_path):
    assert capture_git(tmp_path) == {"commit": None, "dirty": None}
