"""The command line (``scripts/train.py``, wfjax.cli.train): hydra composition and precedence, one-line
errors that name the problem and the allowed values and stop before anything is compiled (no run
folder), and one successful run."""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from wfjax.cli.train import compose, run_dir_for, train_main
from wfjax.cli.run import Run
from _shared import shared_root  # noqa: E402

REPO = Path(__file__).resolve().parents[1]
TRAIN = REPO / "scripts" / "train.py"

BAD_DAT = textwrap.dedent("""\
    TGaussianUnit 0
      mu
        dim1 2
        val 0 0.1
        val 1 oops
      end
      invSigma
        rows 2
        cols 2
        row 0 100 0
        row 1 0 100
      end
    end
""")


def cli(args, out: Path, env_extra=None, timeout=120):
    env = dict(os.environ, JAX_PLATFORMS="cpu", **(env_extra or {}))
    return subprocess.run([sys.executable, str(TRAIN), *args, f"out={out}", "progress=false"], capture_output=True,
                          text=True, env=env, cwd=REPO, timeout=timeout)


# Each case: the overrides and the words the error must contain (the problem and the allowed values).
# These run the real script in a fresh process (nothing but the one line reaches stderr, e.g. no import
# warnings); the other config errors are checked in-process below (a process start costs ~3 s).
ERRORS = {
    "unknown_method": (["method=foo"], ["unknown method 'foo'", "dcob", "wfdcob", "wf"]),
    "malformed_dat": (["bf={dat}"], ["{dat}:5:", "expected a number", "oops"]),
    "not_key_value": (["seeds=2", "wfdcob"], ["key=value", "'wfdcob'"]),
}


@pytest.mark.parametrize("case", list(ERRORS))
def test_cli_error_is_one_line_before_compiling(tmp_path, case):
    dat = tmp_path / "bad.dat"
    dat.write_text(BAD_DAT)
    args, words = ERRORS[case]
    args = [a.format(dat=dat) for a in args] + ["name=x"]
    out = tmp_path / "runs"
    p = cli(args, out)
    assert p.returncode == 2, (p.returncode, p.stderr[-3000:])
    lines = [line for line in p.stderr.splitlines() if line.strip()]
    assert len(lines) == 1, p.stderr
    assert lines[0].startswith("error: "), lines[0]
    for w in words:
        assert w.format(dat=dat) in lines[0], (w, lines[0])
    assert not out.exists(), "a run folder was created before the error"
    assert p.stdout == ""


@pytest.mark.parametrize("args, words", [
    (["task=walk"], ["unknown task 'walk'", "nav", "crawl", "jump"]),
    (["sedes=3"], ["unknown option 'sedes'", "top level", "seeds", "episodes"]),
    (["method=dcob", "method.wires=3"], ["unknown option 'method.wires'", "dcob", "intervals", "trace_max"]),
    (["seeds=0"], ["seeds", ">= 1", "got 0"]),
    (["method=wf", "method.wires=0"], ["method.wires", ">= 1", "got 0"]),
    (["method.interval_ranges=[[0.5,0.1]]"], ["interval_ranges", "start <= end", "0.5"]),
    (["learner.gamma=1.0"], ["gamma", "[0, 1)", "1.0"]),
    (["episodes=0"], ["episodes", ">= 1"]),
    (["chunk=0"], ["chunk", "1 to 2147483647"]),
    (["chunk=2147483648"], ["chunk", "1 to 2147483647", "int32"]),
    (["loop.decide_fraction=0"], ["decide_fraction", "(0, 1]"]),
    (["loop.decide_passes=-1"], ["decide_passes", ">= 0"]),
    (["loop.microbatch=-2"], ["microbatch", ">= 0"]),
    (["loop.microbatch=some"], ["loop.microbatch", "some"]),
    (["method.norm=l3"], ["method.norm", "l2 or max", "l3"]),
    (["method.dn_floor=foo"], ["method.dn_floor", "eig", "std"]),
    (["method.interval_unit_from=wire"], ["interval_unit_from", "centre or target"]),
    (["method.project_norm=l1"], ["method.project_norm", "l2, max or null", "l1"]),
    (["method=dcob", "method.intervals=[0.3,-1]"], ["method.intervals", "positive"]),
    (["learner.lam=1.5"], ["lambda", "[0, 1]"]),
    (["learner.tau0=0"], ["tau0", "> 0"]),
    (["devices=0"], ["devices", ">= 1"]),
    (["bf=/nonexistent/bf.dat"], ["/nonexistent/bf.dat", "not found"]),
    (["checkpoint.keep=0"], ["checkpoint.keep", "positive"]),
    (["=3"], ["key=value"]),
    # what int32 counters and float32 values cannot hold, and the domain of eqs. 2-3
    (["episodes=2147483648"], ["episodes", "at most 2147483647", "int32"]),
    (["seed=4294967296"], ["seed", "0 to 4294967295", "32-bit"]),
    # the shape of the config: sections are mappings, "+" adds no key that nothing reads, no dangling ${...}
    (["learner=3"], ["learner is a section", "learner.<key>=value", "learner=3"]),
    (["task.env=3"], ["task.env is a section"]),
    (["+foo=1"], ["unknown option 'foo'", "top level", "seeds"]),
    (["+learner.foo=3"], ["unknown option 'learner.foo'", "valid keys at learner", "alpha0"]),
    (["task=jump", "task.env.physics=mujoco"], ["unknown option 'task.env.physics' (did you mean physics=?)",
                                                "valid keys at task.env", "gains"]),
    (["task.seeds=3"], ["unknown option 'task.seeds' (did you mean seeds=?)"]),
    (["seeds=${oops}"], ["Interpolation key 'oops' not found"]),
    (["learner.alpha0=1e39"], ["learner.alpha0", "finite float32", "1e+39"]),
    (["sweep.tau0=[0.1,1e-39]"], ["sweep.tau0", "learner.tau0", "finite float32", "1e-39"]),
    (["task.env.step_cost=.inf"], ["task.env.step_cost", "finite float32", "inf"]),
    (["task.env.max_time=1e30"], ["max_time", "control steps", "1e+30"]),
    (["task.env.goal_radius=0"], ["goal_radius", "> 0"]),
    (["task.env.start=[1.5,0]"], ["start must lie in the map", "[1.5, 0.0]"]),
    (["task=crawl", "task.env.iterations=3000000000"], ["task.env.iterations", "int32", "3000000000"]),
    (["task=jump", "task.env.max_time=0.001"], ["max_time", "control steps", "0.001"]),
    (["task=jump", "task.env.physics_dt=0"], ["physics dt 0.0 must divide the control step"]),  # ZeroDivisionError
    (["task=crawl", "task.env.armature=-1"], ["armature must be >= 0"]),
    (["task=crawl", "task.env.iterations=0"], ["iterations must be >= 1", "got 0"]),
    (["task=jump", "task.env.contact_timeconst=0.0005"], ["contact_timeconst must be >= 2 × physics_dt = 0.002 s",
                                                           "got 0.0005"]),  # MuJoCo ran 0.002 s instead
    (["method=wf", "method.C=-1"], ["method.C", ">= 0", "eq. 3"]),
    (["method=wf", "method.eps=0"], ["method.eps", "> 0", "eq. 2"]),
])
@pytest.mark.slow
def test_more_config_errors_in_process(tmp_path, capsys, args, words):
    assert train_main(args + [f"out={tmp_path / 'runs'}", "name=x", "progress=false"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("error: ") and len(err.splitlines()) == 1, err
    for w in words:
        assert w in err, (w, err)
    assert not (tmp_path / "runs").exists()


def test_a_null_section_takes_its_defaults():
    """``learner=null`` / ``checkpoint=null``: every key of the section at its default (checkpoint=null
    used to turn checkpoints off; checkpoint.enabled=false does that)."""
    from wfjax.cli.train import configure
    from wfjax.core.schema import CheckpointConfig

    base = ["seeds=2", "episodes=3", "progress=false", "out=/tmp/wfjax-never-written", "name=x"]
    run, _, ckpt = configure(base + ["checkpoint=null", "learner=null"])
    assert ckpt == CheckpointConfig() and ckpt.enabled and ckpt.every_episodes == 250
    assert run.lcfg.alpha0 == 0.7 and run.lcfg.tau0 == 0.03
    assert configure(base + ["checkpoint.enabled=false"])[2] is None


def test_numeric_run_name(tmp_path, capsys):
    # seeds=0 makes the run stop with its config error right after the run folder is named
    assert train_main(["name=2024", "seeds=0", f"out={tmp_path}", "progress=false"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("error: ") and "seeds" in err
    assert run_dir_for(compose(["name=1"])) == Path("runs") / "1"


# -- composition and precedence (no compilation) -------------------------------------------------
def resolved(args):
    return Run(compose(args), None).resolved


def test_defaults_and_precedence():
    r = resolved([])
    assert r["method"]["name"] == "wfdcob" and r["task"]["name"] == "nav"
    assert r["seeds"] == 25 and r["episodes"] == 1000 and r["chunk"] == 500
    assert r["learner"]["tau0"] == 0.03 and r["learner"]["alpha0"] == 0.7 and r["learner"]["gamma"] == 0.9
    assert r["method"]["interval_ranges"] == [[0.1, 0.5]]
    assert r["loop"]["sync_actions"] is True and r["loop"]["finish_action"] is False
    # the method file / command line beats the task's per-method default, which beats the task default
    assert resolved(["learner.tau0=0.05"])["learner"]["tau0"] == 0.05
    wf = resolved(["method=wf"])
    assert wf["method"]["wires"] == 20 and wf["learner"]["tau0"] == 0.1
    assert resolved(["method=wf", "method.wires=40"])["method"]["wires"] == 40
    assert resolved(["method=dcob"])["method"]["intervals"] == [0.3]
    assert resolved(["learner.alpha0=0.5"])["learner"]["alpha0"] == 0.5
    assert resolved(["loop.sync_actions=false"])["loop"]["sync_actions"] is False


@pytest.mark.slow
@pytest.mark.parametrize("task, most", [("nav", 6), ("jump", 4)])  # 4 and 2 now: room for a JAX release
def test_configuring_a_run_runs_few_xla_computations(tmp_path, task, most):
    """Start-up: configuring a run (compose, env, basis set, action set, memory check) lowers at most
    ``most`` XLA computations in a fresh interpreter — each eager jnp op would be one more compile or
    cache read (25 and 22 of them before bdf99a5; results/history.md, "Start-up time")."""
    code = textwrap.dedent(f"""
        import collections, jax
        from jax import monitoring
        seen = collections.Counter()
        monitoring.register_event_duration_secs_listener(lambda name, secs, **kw: seen.update([name]))
        import wfjax.cli.train as cli
        cli.configure(["task={task}", "progress=false", "out={tmp_path}", "name=r"])
        print("LOWERED", seen["/jax/core/compile/jaxpr_to_mlir_module_duration"])
        """)
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300,
                       env=dict(os.environ, JAX_PLATFORMS="cpu"))
    lines = [line for line in p.stdout.splitlines() if line.startswith("LOWERED")]
    assert p.returncode == 0 and lines, p.stderr[-2000:]
    assert 0 < int(lines[0].split()[1]) <= most, lines[0]


def test_run_dir_naming():
    cfg = compose(["out=/tmp/somewhere", "name=abc"])
    assert run_dir_for(cfg) == Path("/tmp/somewhere/abc")
    auto = run_dir_for(compose(["method=dcob"]))
    assert auto.parent == Path("runs") and auto.name.startswith("nav-dcob-")


# -- a successful run through the script -----------------------------------------------------------
@pytest.mark.slow
def test_cli_trains_and_writes_the_run_folder(tmp_path, tmp_path_factory):
    cache = shared_root(tmp_path_factory) / "wfjax-xla-cache"  # shared with tests/test_training.py
    env = {"JAX_COMPILATION_CACHE_DIR": str(cache), "JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS": "0",
           "JAX_PERSISTENT_CACHE_MIN_ENTRY_SIZE_BYTES": "0"}
    p = cli(["seeds=2", "episodes=20", "chunk=50", "name=ok"], tmp_path, env, timeout=300)
    assert p.returncode == 0, p.stderr[-3000:]
    run = tmp_path / "ok"
    assert f"run folder: {run}" in p.stdout and "final mean return" in p.stdout
    assert not [line for line in p.stderr.splitlines() if line.startswith("error")], p.stderr
    for f in ("config.yaml", "bf.dat", "learners.csv", "returns.csv", "lengths.csv", "outcomes.csv", "summary.json",
              "curve.png", "map.png"):
        assert (run / f).is_file(), f
    assert (run / "checkpoints").is_dir()  # checkpoints are on by default: the final one
    assert len((run / "returns.csv").read_text().splitlines()) == 21


# -- type and shape validation ---------------------------------------------------------
@pytest.mark.parametrize("args", [["method=dcob", "method.intervals=0.3"], ["learner.tau0=[1,2]"]],
                         ids=["scalar_for_list", "list_for_scalar"])
def test_wrong_shape_is_a_one_line_error(tmp_path, capsys, args):
    assert train_main(args + [f"out={tmp_path}", "name=x", "progress=false"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("error: ") and len(err.splitlines()) == 1


@pytest.mark.parametrize("args, key", [(["seeds=abc"], "seeds"), (["learner.gamma=abc"], "gamma"),
                                       (["method.interval_ranges=[[0.1]]"], "interval_ranges")])
def test_conversion_error_names_the_option(tmp_path, capsys, args, key):
    assert train_main(args + [f"out={tmp_path}", "name=x", "progress=false"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("error: ") and key in err, err


@pytest.mark.parametrize("args", [["loop.sync_actions=maybe"], ["pad=maybe"], ["seeds=2.5"]])
def test_invalid_types_are_rejected(args):
    from wfjax.cli.config import ConfigError

    with pytest.raises(ConfigError):
        Run(compose(args), None)
