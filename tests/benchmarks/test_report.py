"""Generated measurement files state their command, machine and date once, then the table."""

from benchmarks.perf import report


def test_write_report_names_the_command_machine_and_date(tmp_path, monkeypatch):
    monkeypatch.setattr(report, "RESULTS", tmp_path)
    path = report.write_report(
        "probe", "A probe", "| a | b |\n|---|---|\n| 1 | 2 |", note="Idle machine.", argv=["--suite", "LIBERO-10"]
    )
    lines = path.read_text().splitlines()
    assert path == tmp_path / "probe.md" and lines[0] == "# A probe"
    assert lines[2].startswith("Command: `python -m ") and lines[2].endswith(" --suite LIBERO-10`.")
    assert lines[3].startswith("Machine: ") and " CPUs, " in lines[3] and "mujoco " in lines[3]
    assert lines[4].startswith("Date: 20") and lines[4].endswith("Idle machine.")
    assert lines[-1] == "| 1 | 2 |"
