"""The engineering report (results/engineering.md) is the rendering of the committed measurements."""

from pathlib import Path

from benchmarks import report

ROOT = Path(__file__).resolve().parent.parent


def test_committed_report_is_the_rendering_of_the_measurements():
    committed = (ROOT / report.REPORT).read_text()
    assert committed == report.render(ROOT), "results/engineering.md is stale: run python -m benchmarks.report"


def test_formatting_by_hand():
    assert report.num(1234567.4) == "1 234 567"
    assert report.num(44153456.7) == "4.42e7"
    assert report.num(83.5) == "83.5"
    assert report.spread([3.0, 1.0, 2.0], report.secs) == "2.00 (1.00–3.00)"
    assert report.pct_spread([0.1, 0.3, 0.2]) == "+20 % (+10 to +30)"
    assert report.pct(-0.26) == "-26 %"
    assert report.table(["a", "b"], [[1, "x"]]) == "| a | b |\n|---|---|\n| 1 | x |"


def test_throughput_row_from_a_hand_made_file():
    row = {"task": "jump", "method": "dcob", "batch": 40, "trainer_control_steps_per_s": 15375.4,
           "trainer_compile_s": 2.614, "overhead_vs_raw_c": 0.78, "overhead_vs_hold": 0.351}
    assert report.throughput_rows({"rows": [row]}, "mujoco") == [
        ["jump", "dcob", 40, "mujoco", "15 375", "2.61", "+78 %", "", "+35 %"]]


def test_check_flags_a_stale_report(monkeypatch, capsys):
    assert report.main(["--check"]) == 0
    monkeypatch.setattr(report, "render", lambda root: "another rendering\n")
    assert report.main(["--check"]) == 1
    assert "stale" in capsys.readouterr().err
