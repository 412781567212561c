"""The prose docs: README length, relative links, every docs page reachable, no commit hashes (no simulator)."""

import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
README = ROOT / "README.md"
DOCS = sorted((ROOT / "docs").glob("*.md"))
PROSE = [README, *DOCS, ROOT / "CHANGELOG.md"]
MAX_README_LINES = 250

_LINK = re.compile(r"\[[^\]]*\]\(([^)\s]+)(?:\s+\"[^\"]*\")?\)")
_HASH = re.compile(r"`[0-9a-f]{7,40}`")
_FORBIDDEN_WORD = re.compile(r"\bissues?\b", re.IGNORECASE)
_FENCE = re.compile(r"^(```|~~~)")


def _prose_lines(path: Path) -> list[str]:
    """The lines of ``path`` outside fenced code blocks."""
    lines, fenced = [], False
    for line in path.read_text(encoding="utf-8").splitlines():
        if _FENCE.match(line.strip()):
            fenced = not fenced
            continue
        if not fenced:
            lines.append(line)
    return lines


def _relative_links(path: Path) -> list[str]:
    """Relative link targets of ``path`` (no URLs, mail addresses or pure anchors), anchors dropped."""
    targets = []
    for line in _prose_lines(path):
        for target in _LINK.findall(line):
            if re.match(r"^[a-z][a-z0-9+.-]*:", target, re.IGNORECASE) or target.startswith("#"):
                continue
            targets.append(target.split("#", 1)[0])
    return targets


def _rel(path: Path) -> str:
    return str(path.relative_to(ROOT))


def test_readme_is_short():
    lines = README.read_text(encoding="utf-8").splitlines()
    assert len(lines) <= MAX_README_LINES, f"README.md has {len(lines)} lines; keep it to {MAX_README_LINES}"


@pytest.mark.parametrize("doc", [README, *DOCS], ids=_rel)
def test_relative_links_point_to_existing_files(doc):
    missing = [t for t in _relative_links(doc) if not (doc.parent / t).exists()]
    assert not missing, f"{_rel(doc)} links to missing files: {missing}"


@pytest.mark.parametrize("doc", PROSE, ids=_rel)
def test_no_commit_hashes_in_prose(doc):
    found = _HASH.findall(doc.read_text(encoding="utf-8"))
    assert not found, f"{_rel(doc)} names commits {found}; describe the change instead"


@pytest.mark.parametrize("doc", PROSE, ids=_rel)
def test_no_tracker_vocabulary_in_prose(doc):
    found = [line for line in doc.read_text(encoding="utf-8").splitlines() if _FORBIDDEN_WORD.search(line)]
    assert not found, f"{_rel(doc)} speaks of the tracker's items; talk about the project instead: {found}"


def test_every_docs_page_is_linked_from_the_readme():
    linked = {(README.parent / t).resolve() for t in _relative_links(README)}
    unlinked = [_rel(page) for page in DOCS if page.resolve() not in linked]
    assert DOCS, "docs/ has no pages"
    assert not unlinked, f"README.md does not link {unlinked}"


def test_the_readme_results_are_generated_from_the_committed_result_files():
    """The README's study tables are ``python -m benchmarks.leaderboard``'s output, not typed by hand."""
    from benchmarks.results import load_results
    from benchmarks.rows import rows_from
    from benchmarks.study.report import README_BEGIN, README_END, readme_results

    text = README.read_text(encoding="utf-8")
    block = text[text.index(README_BEGIN) : text.index(README_END) + len(README_END)]
    assert block == readme_results(rows_from(load_results(ROOT / "leaderboard" / "results"))), (
        "the README's study results are stale: run python -m benchmarks.leaderboard"
    )


def test_regenerating_a_readme_without_the_markers_says_what_it_expected(tmp_path):
    from benchmarks.leaderboard import write_readme

    readme = tmp_path / "README.md"
    readme.write_text("# A project\n")
    with pytest.raises(ValueError, match="expected the study block.s markers"):
        write_readme([], readme)


MACHINE_PATH = re.compile(r"(?:^|[^A-Za-z0-9_.:/~-])(/(?:work|root|home|Users|tmp|mnt|opt|srv|scratch|private)/\S*)")
"""An absolute path under a folder that belongs to one machine (a cache, a home, a scratch disk)."""


def test_no_tracked_file_holds_a_machine_path():
    """Records, tables, docs and code name files portably: a checkpoint by its digest and a relative path."""
    import subprocess

    files = subprocess.run(["git", "ls-files", "-z"], cwd=ROOT, capture_output=True, text=True, check=True)
    found = []
    for name in files.stdout.split("\0"):
        path = ROOT / name
        if not name or not path.is_file() or path.suffix in {".png", ".hdf5", ".rrd", ".pt", ".npz", ".gz"}:
            continue
        try:
            text = path.read_text()
        except UnicodeDecodeError:
            continue
        found += [f"{name}: {m.group(1)[:80]}" for m in MACHINE_PATH.finditer(text)]
    assert not found, found[:20]


def test_portable_text_keeps_urls_and_relative_paths():
    from mugil_envs.files import portable_path, portable_text

    cache = "/" + "work"  # spelled apart, so this file holds no machine path itself
    text = (
        f"see https://example.org/a/b and `--data {cache}/x/annotated` or runs/a/b.pt; {cache}/c/train/s0/checkpoint.pt"
    )
    assert portable_text(text) == (
        "see https://example.org/a/b and `--data x/annotated` or runs/a/b.pt; s0/checkpoint.pt"
    )
    assert portable_path(ROOT / "leaderboard" / "README.md") in ("leaderboard/README.md", "README.md")
