"""Issue 37 (docs/bad_input.md): a careless overwrite, preemption (SIGTERM, SIGHUP), a damaged
handler cache, an edited basis file, a full disk or a read-only folder lose nothing and answer in
one line."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from wfjax.cli.train import train_main

REPO = Path(__file__).resolve().parents[1]
TINY = ["seeds=2", "episodes=5", "chunk=50", "progress=false"]


def one_line(err: str) -> str:
    lines = [line for line in err.splitlines() if line.strip()]
    assert len(lines) == 1 and lines[0].startswith("error: "), err
    assert "Traceback" not in err
    return lines[0]


def train(out: Path, *args) -> int:
    return train_main(TINY + [f"out={out}", *args])


# -- 1. overwrite=true clears only a run folder, never a link's target ---------------------------
def test_overwrite_does_not_follow_a_symlink_out_of_out(tmp_path, capsys):
    victim = tmp_path / "victim"
    victim.mkdir()
    (victim / "config.yaml").write_text("method: {name: wfdcob}\ntask: {name: nav}\n")  # even a run's
    (victim / "thesis.tex").write_text("years of work")
    out = tmp_path / "out"
    out.mkdir()
    (out / "r").symlink_to(victim)
    assert train(out, "name=r", "overwrite=true") == 2
    err = one_line(capsys.readouterr().err)
    assert "symbolic link" in err and str(out / "r") in err, err
    assert sorted(p.name for p in victim.iterdir()) == ["config.yaml", "thesis.tex"]


def test_overwrite_refuses_a_folder_that_is_not_a_run_folder(tmp_path, capsys):
    (tmp_path / "r").mkdir()
    (tmp_path / "r" / "notes.txt").write_text("keep me")
    (tmp_path / "r" / "config.yaml").write_text("not: a run\n")
    assert train(tmp_path, "name=r", "overwrite=true") == 2
    err = one_line(capsys.readouterr().err)
    assert "not a wfjax run folder" in err and str(tmp_path / "r") in err, err
    assert (tmp_path / "r" / "notes.txt").read_text() == "keep me"
