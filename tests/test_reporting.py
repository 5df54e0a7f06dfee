"""The Fig. 5 summary table computed from run folders (against hand-computed values)."""

import json

import numpy as np
import pytest

from wfjax.io.reporting import quarters_table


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


def test_ci_band_is_the_t_interval_of_the_smoothed_mean():
    """Against a float64 hand computation: trailing means over 3 episodes, then mean ± t(0.975, 9)·s/√10."""
    from wfjax.io.reporting import ci_band, smooth_returns

    rng = np.random.default_rng(0)
    r = rng.normal(size=(10, 8))
    s = smooth_returns(r, 3)
    np.testing.assert_allclose(s[:, 0], r[:, 0])
    np.testing.assert_allclose(s[:, 1], r[:, :2].mean(1))
    np.testing.assert_allclose(s[:, 5], r[:, 3:6].mean(1))
    mean, lo, hi = ci_band(r, 3)
    ref = np.array([[r[i, max(0, t - 2):t + 1].mean() for t in range(8)] for i in range(10)])
    half = 2.262 * ref.std(axis=0, ddof=1) / np.sqrt(10)
    np.testing.assert_allclose(mean, ref.mean(0))
    np.testing.assert_allclose(hi - mean, half, rtol=1e-3)
    np.testing.assert_allclose(mean - lo, half, rtol=1e-3)


def test_welch_interval_against_a_hand_computation():
    from wfjax.io.reporting import welch

    a = np.array([1.0, 2.0, 3.0, 4.0])
    b = np.array([0.0, 0.5, 1.0, 1.5, 2.0, 2.5])
    va, vb = a.var(ddof=1) / 4, b.var(ddof=1) / 6
    dof = (va + vb) ** 2 / (va**2 / 3 + vb**2 / 5)  # 5.09
    d, lo, hi = welch(a, b)
    assert d == pytest.approx(1.25) and 5 < dof < 6
    t = 2.571 + (dof - 5) * (2.447 - 2.571)
    assert hi - d == pytest.approx(t * np.sqrt(va + vb), rel=1e-6) and d - lo == pytest.approx(hi - d)


def _run(root, name, rows):
    d = root / name
    d.mkdir()
    (d / "config.yaml").write_text("method: {name: dcob}\n")
    (d / "summary.json").write_text("{}")
    _write(d / "returns.csv", rows)


def test_claims_cli_compares_with_the_named_reference(tmp_path, capsys):
    """10 episodes: the final window is episode 10 alone; B − A per learner = (2 − 1, 5 − 3)."""
    from wfjax.io.reporting import main

    _run(tmp_path, "a", [(0, 0)] * 9 + [(1, 3)])
    _run(tmp_path, "b", [(0, 0)] * 9 + [(2, 5)])
    main(["--claims", "--reference", "A", str(tmp_path), "a:A", "b:B"])
    out = capsys.readouterr().out
    assert "Final window: episodes 10–10" in out and "difference from A" in out
    row = [line for line in out.splitlines() if line.startswith("| B |")][0]
    assert row.split("|")[3].strip().startswith("+1.500")
    with pytest.raises(SystemExit):
        main(["--claims", "--reference", "C", str(tmp_path), "a:A", "b:B"])  # no run labelled C
    with pytest.raises(SystemExit):
        main(["--quarters", "--reference", "A", str(tmp_path), "a:A"])  # --reference needs --claims


def test_two_panel_overlay_puts_the_title_above_both_panels(monkeypatch, tmp_path):
    from wfjax.io import plotting

    seen = {}
    monkeypatch.setattr(plotting, "_save", lambda fig, path: seen.update(fig=fig))
    curves = {"A": np.linspace(-1, 0, 20), "B": np.linspace(-2, -1, 20)}
    plotting.overlay(curves, tmp_path / "f.png", title="a long title", zoom_from=0.5, log_x=False)
    fig = seen["fig"]
    assert fig._suptitle.get_text() == "a long title"
    assert [ax.get_title() for ax in fig.axes] == ["", "zoom on the converged part"]


def test_zoom_limits_keep_the_close_curves_or_else_all():
    from wfjax.io import plotting

    flat = lambda v: np.full(10, float(v))
    lo, hi = plotting.zoom_limits([flat(1.0), flat(0.95), flat(0.1)])  # 0.1 is far: left out
    assert 0.9 < lo < 0.95 and 1.0 < hi < 1.01
    lo, hi = plotting.zoom_limits([flat(320.0), flat(190.0), flat(110.0)])  # none close to the best: all
    assert lo < 110.0 and hi > 320.0 and hi - lo < 1.2 * 210.0


def test_plot_warns_about_curves_that_do_not_match_and_says_where_it_wrote(tmp_path, capsys, monkeypatch):
    """A 4-episode 2-learner maze run, a 6-episode 3-learner crawl sweep of 3 settings: the command
    names each difference, says what a sweep's curve is, and prints the absolute path it wrote."""
    from wfjax.cli.commands import plot

    _run(tmp_path, "a", [(0, 1)] * 4)
    (tmp_path / "a" / "config.yaml").write_text("method: {name: dcob}\ntask: {name: nav}\n")
    _run(tmp_path, "b", [(0, 1)] * 6)
    (tmp_path / "b" / "returns.csv").write_text("episode,learner0,learner1,learner2\n" +
                                                "".join(f"{e},0,1,2\n" for e in range(1, 7)))
    (tmp_path / "b" / "config.yaml").write_text("method: {name: wfdcob}\ntask: {name: crawl}\n"
                                                "sweep: {alpha0: [0.1, 0.2, 0.3], tau0: null}\n")
    monkeypatch.chdir(tmp_path)
    assert plot([str(tmp_path / "a"), str(tmp_path / "b") + ":B", "--out", "fig.png", "--zoom-from", "-1"]) == 0
    out, err = capsys.readouterr()
    warnings = err.splitlines()
    assert warnings == ["warning: the runs differ in episodes: dcob 4, B 6",
                        "warning: the runs differ in task: dcob nav, B crawl",
                        "warning: the runs differ in learners: dcob 2, B 3",
                        "warning: B is a sweep of 3 settings (alpha0): its curve is the mean over all of them "
                        "(its curve.png and sweep.md show each setting)"]
    assert out.strip() == f"wrote {(tmp_path / 'fig.png').resolve()}" and (tmp_path / "fig.png").is_file()
    assert plot([str(tmp_path / "a"), str(tmp_path / "a") + ":again", "--out", str(tmp_path / "same.png")]) == 0
    assert capsys.readouterr().err == ""  # matching runs: no warning
