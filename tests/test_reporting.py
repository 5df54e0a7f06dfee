"""The Fig. 5 summary table computed from run folders (against hand-computed values)."""

import json

from wfjax.reporting import quarters_table


def _write(path, rows):
    path.write_text("episode,learner0,learner1\n" + "\n".join(f"{i + 1},{a},{b}" for i, (a, b) in enumerate(rows)) + "\n")


def test_quarters_table_from_a_run_folder(tmp_path):
    run = tmp_path / "r"
    run.mkdir()
    (run / "config.yaml").write_text("method: {name: dcob}\n")
    (run / "summary.json").write_text(json.dumps({"final_return_per_learner": [-1.5, 0.25], "env_steps_per_s": 812.0}))
    _write(run / "returns.csv", [(-2, -4), (-1, -1), (0, 1), (3, 5)])  # 4 episodes: quarters of 1
    _write(run / "outcomes.csv", [(3, 3), (3, 1), (1, 3), (1, 3)])  # last episode: one timeout (1) of two
    row = quarters_table(tmp_path, ["r:DCOB"]).splitlines()[2]
    assert row == "| DCOB | 4 | -3.000 → 4.000 | -1.50 / 0.25 | 50 % | 812 |"
